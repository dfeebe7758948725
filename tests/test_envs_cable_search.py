"""CableSearch-v0: Gymnasium's checker, reward terms that add up to eq. (3)'s numerator, policies, determinism."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from auvsim.envs import ENV_ID, CableSearchEnv  # noqa: E402
from auvsim.geometry.intervals import intersect_intervals, total_length, union_intervals  # noqa: E402


@pytest.fixture(scope="module")
def sets(short_route_sets):
    return [*short_route_sets, "displacement.level=high", "run.time_limit_s=400"]


def _episode(env, seed, policy, max_steps=10_000):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    steps = []
    for _ in range(max_steps):
        a = info["planner_action"] if policy == "planner" else env.action_space.sample()
        obs, r, term, trunc, info = env.step(a)
        steps.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return steps


def test_passes_gymnasium_env_checker(sets):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, sets=sets + ["run.time_limit_s=30"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # Only the unbounded-Box notes: offsets in metres have no natural bound.
    assert all("infinity" in str(w.message) for w in caught), [str(w.message) for w in caught]
    assert env.observation_space.shape == (2 * 16 + 9,) and env.action_space.shape == (1,)
    env.close()


def test_planner_episode_rewards_add_up_to_eq3_numerator(sets):
    env = CableSearchEnv(sets=sets)
    steps = _episode(env, 3, "planner")
    _, _, term, trunc, info = steps[-1]
    assert term and not trunc and info["end_status"] == "reached_end"
    for _, r, *_, inf in steps:
        assert r == pytest.approx(sum(inf["reward_terms"].values()), abs=1e-12)
        assert inf["reward_terms"]["time_cost_m"] == pytest.approx(-0.1 * 0.25 * 1.0)  # 0.1 x speed, 1 Hz frames
        assert inf["reward_terms"]["observed_m"] >= 0.0
    observed = sum(s[4]["reward_terms"]["observed_m"] for s in steps)
    # The same numerator from the mission's own log (not the env's running union).
    m = env.mission
    seen = union_intervals(np.vstack(m.log.observed_m))
    remaining = intersect_intervals(m.route.exposed_intervals_m, [[m.log.first_observation_m, m.route.length_m]])
    assert observed == pytest.approx(total_length(intersect_intervals(seen, remaining)), abs=1e-9)
    # Planner-driven, the env observes nearly all the exposed cable after the first find (as the mission does).
    assert observed > 0.9 * total_length(remaining)
    rand = _episode(env, 3, "random", max_steps=150)
    assert sum(s[4]["reward_terms"]["observed_m"] for s in rand) < 0.5 * observed
    env.close()


def test_same_seed_same_episode_in_two_envs(sets):
    short = sets + ["run.time_limit_s=40"]
    a, b = CableSearchEnv(sets=short), CableSearchEnv(sets=short)
    ea, eb = _episode(a, 11, "random"), _episode(b, 11, "random")
    assert len(ea) == len(eb) == 40 and ea[-1][3]  # truncated at the time limit
    for (oa, ra, *_), (ob, rb, *_) in zip(ea, eb, strict=True):
        assert np.array_equal(oa, ob) and ra == rb
    other = _episode(b, 12, "random")
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(ea, other, strict=True))
    a.close()
    b.close()


def test_runs_under_async_vector_env(sets):
    from gymnasium.vector import AsyncVectorEnv

    short = sets + ["run.time_limit_s=40"]
    venv = AsyncVectorEnv([lambda: CableSearchEnv(sets=short) for _ in range(2)])
    obs, info = venv.reset(seed=[21, 22])
    got = [obs]
    for _ in range(5):
        obs, *_, info = venv.step(info["planner_action"])
        got.append(obs)
    venv.close()
    assert got[-1].shape == (2, 41) and got[-1].dtype == np.float32
    # Worker 0 replays what a single env with the same seed and actions gives.
    env = CableSearchEnv(sets=short)
    o, inf = env.reset(seed=21)
    assert np.array_equal(o, got[0][0])
    for k in range(5):
        o, *_, inf = env.step(inf["planner_action"])
        assert np.array_equal(o, got[k + 1][0])
    env.close()


def test_observation_describes_the_band_around_the_vehicle(sets):
    env = CableSearchEnv(sets=sets, band_stations=4, band_behind_m=0.0, band_ahead_m=3.0, time_cost_m_per_s=0.0)
    obs, _ = env.reset(seed=1)
    m = env.mission
    an = m.prior.frame.to_cable(m.vehicle.nav().position_enu_m[:2])
    post = m.posterior
    np.testing.assert_allclose(
        obs[:4], np.interp(an[0] + np.arange(4.0), post.along_m, post.normal_mean_m) - an[1], atol=1e-5
    )
    np.testing.assert_allclose(
        obs[4:8], np.interp(an[0] + np.arange(4.0), post.along_m, post.bound_3sigma_m), atol=1e-5
    )
    assert obs[8] == pytest.approx(0.0, abs=0.05) and obs[10] == pytest.approx(1.0, abs=1e-3)  # start, along the axis
    cov = m.vehicle.nav().position_cov_m2
    assert obs[8 + 6] == pytest.approx(np.sqrt(np.trace(cov)), rel=1e-5)  # 1-sigma horizontal position [m]
    _, r, *_, info = env.step(np.array([0.0], np.float32))
    assert r == info["reward_terms"]["observed_m"]  # no time cost when it is set to 0
    env.close()


def test_actions_outside_the_box_are_clipped_and_time_cost_scales_with_the_frame_period(sets):
    env = CableSearchEnv(sets=[*sets, "camera.rate_hz=2"])
    runs = []
    for a in (3.0, 1.0, -3.0, -1.0):
        env.reset(seed=2)
        runs.append([env.step(np.array([a], np.float32)) for _ in range(3)])
    for far, edge in ((runs[0], runs[1]), (runs[2], runs[3])):
        for (o_far, r_far, *_), (o_edge, r_edge, *_) in zip(far, edge, strict=True):
            assert np.array_equal(o_far, o_edge) and r_far == r_edge
    assert runs[0][0][4]["reward_terms"]["time_cost_m"] == pytest.approx(-0.1 * 0.25 * 0.5)  # 2 Hz frames
    env.close()


def test_bad_arguments_are_refused(sets):
    with pytest.raises(ValueError, match="leg_length_m"):
        CableSearchEnv(sets=sets, leg_length_m=0.0)
    with pytest.raises(ValueError, match="band_stations"):
        CableSearchEnv(sets=sets, band_stations=1)
    with pytest.raises(ValueError, match="time_cost"):
        CableSearchEnv(sets=sets, time_cost_m_per_s=-1.0)
    for bad in (0, True, 2.5):  # a bool or a fraction of a frame is no frame count
        with pytest.raises(ValueError, match="action_repeat"):
            CableSearchEnv(sets=sets, action_repeat=bad)
    assert CableSearchEnv(sets=sets, band_stations=2).observation_space.shape == (2 * 2 + 9,)  # the fewest accepted
    from auvsim.config import load_config

    with pytest.raises(ValueError, match="not both"):
        CableSearchEnv(load_config(None, sets), sets=sets)


def test_planner_action_is_the_planners_leg(sets):
    """info['planner_action'] lies in the action space and points the vehicle at the planner's own leg end."""
    env = CableSearchEnv(sets=sets + ["run.time_limit_s=60"])
    _, info = env.reset(seed=4)
    checked = 0
    for _ in range(60):
        obs_before = env._last
        a = info["planner_action"]
        assert env.action_space.contains(a)
        cmd = obs_before.planner_command
        if cmd is not None:
            back = env.action_to_command(float(a[0]), obs_before)
            want = cmd.end_xy_enu_m - back.start_xy_enu_m
            got = back.end_xy_enu_m - back.start_xy_enu_m
            assert np.linalg.norm(got) == pytest.approx(env.leg_length_m)
            cross = want[0] * got[1] - want[1] * got[0]
            assert abs(cross) < 1e-5 * np.linalg.norm(want) * np.linalg.norm(got) and want @ got > 0  # same ray
            checked += 1
        *_, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert checked > 10
    env.close()


def test_return_pass_earns_nothing(sets):
    """Eq. (3) counts the main pass: frames of the return pass add no observed metres."""
    env = CableSearchEnv(sets=[*sets, "planner.return_pass=true", "run.time_limit_s=700"])
    steps = _episode(env, 3, "planner")
    back = [s[4]["reward_terms"]["observed_m"] for s in steps if s[4]["mode"] == "return_pass"]
    assert len(back) > 20 and env.mission.log.observed_return_m  # it did fly back over the cable
    # the frame that switches to the return pass is still scored as main pass; the ones after it are not
    assert all(v == 0.0 for v in back[1:])
    env.close()
