"""BatchedVectorEnv: the same results as Gymnasium's vector envs and single envs, autoreset, errors, worker life."""

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

from auvsim.envs import ENV_ID, BatchedVectorEnv, CableSearchEnv, make_vec  # noqa: E402
from auvsim.envs.vector import merge_infos  # noqa: E402
from auvsim.procs import pid_alive  # noqa: E402


@pytest.fixture(scope="module")
def sets(short_route_sets):
    # 6 s episodes: a 12-step run crosses an autoreset in every environment.
    return [*short_route_sets, "displacement.level=high", "run.time_limit_s=6"]


def _fns(sets, n, **kw):
    return [lambda: CableSearchEnv(sets=sets, **kw) for _ in range(n)]


def _assert_same_infos(a, b, path="info"):
    assert a.keys() == b.keys(), (path, sorted(a), sorted(b))
    for key in a:
        if isinstance(a[key], dict):
            _assert_same_infos(a[key], b[key], f"{path}.{key}")
        elif key == "final_obs":
            for x, y in zip(a[key], b[key], strict=True):
                assert (x is None and y is None) or np.array_equal(x, y), path
        else:
            assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, (path, key)
            assert np.array_equal(a[key], b[key]), (path, key, a[key], b[key])


def _roll(venv, seed, steps, actions):
    obs, info = venv.reset(seed=seed)
    out = [(obs, info)]
    for k in range(steps):
        out.append(venv.step(actions[k]))
    return out


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_same_results_as_sync_vector_env_across_autoresets(sets, mode):
    """3 envs in 2 workers (groups of 2 and 1): every array and info equals SyncVectorEnv's, autoresets included."""
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (14, 3, 1)).astype(np.float32)
    ref = SyncVectorEnv(_fns(sets, 3), autoreset_mode=mode)
    want = _roll(ref, 40, 14, actions)
    ref.close()
    venv = BatchedVectorEnv(_fns(sets, 3), n_workers=2, autoreset_mode=mode)
    assert [list(g) for g in venv._groups] == [[0, 1], [2]]
    got = _roll(venv, 40, 14, actions)
    assert venv.metadata["autoreset_mode"] == mode
    venv.close()
    ends = 0
    for w, g in zip(want, got, strict=True):
        assert len(w) == len(g)
        for x, y in zip(w[:-1], g[:-1], strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        _assert_same_infos(w[-1], g[-1])
        if len(w) == 5:
            ends += int(np.sum(w[2] | w[3]))
    assert ends >= 3  # every environment ended at least once inside the run
    if mode == AutoresetMode.SAME_STEP:
        assert any("final_obs" in w[-1] for w in want)


def test_each_env_replays_the_single_env_of_its_seed(sets):
    """Environment k of a batched run equals a lone CableSearchEnv reset with seed k's value (planner-driven)."""
    venv = make_vec(3, n_workers=2, sets=sets)
    obs, info = venv.reset(seed=[7, 8, 9])
    traj = [obs]
    for _ in range(5):
        obs, _, _, _, info = venv.step(info["planner_action"])
        traj.append(obs)
    venv.close()
    for k, seed in enumerate([7, 8, 9]):
        env = CableSearchEnv(sets=sets)
        o, inf = env.reset(seed=seed)
        assert np.array_equal(o, traj[0][k])
        for t in range(5):
            o, *_, inf = env.step(inf["planner_action"])
            assert np.array_equal(o, traj[t + 1][k]), (k, t)
        env.close()
    assert not np.array_equal(traj[-1][0], traj[-1][1])  # different seeds, different missions


def test_make_vec_of_the_registered_id_is_the_batched_env(sets):
    venv = gym.make_vec(ENV_ID, num_envs=2, sets=sets)
    assert isinstance(venv, BatchedVectorEnv)
    assert venv.n_workers == min(2, len(os.sched_getaffinity(0)))
    assert venv.observation_space.shape == (2, 41) and venv.action_space.shape == (2, 1)
    assert venv.single_observation_space == CableSearchEnv(sets=sets).observation_space
    obs, info = venv.reset(seed=3)  # an int seeds env i with 3 + i
    assert list(info["mission_seed"]) == [3, 4] and obs.dtype == np.float32
    assert venv.np_random_seed == (3, 4)
    venv.set_attr("time_cost_m_per_s", [0.0, 1.0])
    assert venv.get_attr("time_cost_m_per_s") == (0.0, 1.0)
    _, rew, *_, info = venv.step(np.zeros((2, 1), np.float32))
    assert list(info["reward_terms"]["time_cost_m"]) == [0.0, -1.0]
    assert np.array_equal(rew, info["reward_terms"]["observed_m"] + info["reward_terms"]["time_cost_m"])
    async_venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async", sets=sets)
    assert type(async_venv).__name__ == "AsyncVectorEnv"  # Gymnasium's stays one argument away
    async_venv.close()
    venv.close()
    assert all(not p.is_alive() for p in venv.processes)
    with pytest.raises(gym.error.ClosedEnvironmentError):
        venv.step(np.zeros((2, 1), np.float32))


def test_disabled_autoreset_with_a_reset_mask(sets):
    """AutoresetMode.DISABLED: only the masked environments restart; the others carry on untouched."""
    fns = _fns(sets, 2)
    ref = SyncVectorEnv(fns, autoreset_mode="Disabled")
    venv = BatchedVectorEnv(fns, n_workers=2, autoreset_mode="Disabled")
    results = []
    for v in (ref, venv):
        v.reset(seed=[1, 2])
        for _ in range(6):
            out = v.step(np.zeros((2, 1), np.float32))
        assert out[3].all()  # both truncated at 6 s
        mask = np.array([True, False])
        results.append((out, v.reset(options={"reset_mask": mask})))
        v.close()
    (_, (o_ref, i_ref)), (_, (o_got, i_got)) = results
    assert np.array_equal(o_ref, o_got)
    _assert_same_infos(i_ref, i_got)
    assert list(i_got["_mission_seed"]) == [True, False]
    with pytest.raises(ValueError, match="reset_mask"):
        with make_vec(1, sets=sets) as v:  # one environment is a vector env too
            assert v.n_workers == 1
            v.reset(options={"reset_mask": np.zeros(1, bool)})


def test_worker_errors_reach_the_caller_and_the_env_stays_usable(sets):
    venv = make_vec(2, n_workers=2, sets=sets)
    with pytest.raises(RuntimeError, match="before reset") as err:
        venv.step(np.zeros((2, 1), np.float32))
    assert any("worker 0" in note for note in err.value.__notes__)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 41)
    venv.close()


def _refuse_to_build():
    raise OSError("no scene for this worker")


def test_a_worker_that_cannot_build_its_envs_fails_the_constructor(sets):
    """The parent builds env 0 for the spaces; env 1 fails in its worker: the error reaches the caller."""
    before = {p.pid for p in multiprocessing.active_children()}
    with pytest.raises(OSError, match="no scene") as err:
        BatchedVectorEnv([lambda: CableSearchEnv(sets=sets), _refuse_to_build], n_workers=2)
    assert any("worker 1" in note for note in err.value.__notes__)
    assert {p.pid for p in multiprocessing.active_children()} <= before  # none left running


def test_environments_with_different_spaces_are_refused(sets):
    with pytest.raises(RuntimeError, match="spaces differ"):
        BatchedVectorEnv(
            [lambda: CableSearchEnv(sets=sets), lambda: CableSearchEnv(sets=sets, band_stations=4)], n_workers=2
        )
    with pytest.raises(RuntimeError, match="spaces differ"):  # the same observations, another action space
        BatchedVectorEnv([lambda: CableSearchEnv(sets=sets), lambda: _WideActions(sets)], n_workers=2)


class _WideActions(CableSearchEnv):
    def __init__(self, sets):
        super().__init__(sets=sets)
        self.action_space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)


def test_bad_arguments_are_refused_in_one_line(sets):
    for kwargs, match in [
        ({"num_envs": 0}, "num_envs = 0"),
        ({"num_envs": 2, "n_workers": 0}, "n_workers = 0"),
        ({"num_envs": 2, "n_workers": 3}, "n_workers = 3"),
        ({"num_envs": 2, "autoreset_mode": "sometimes"}, "autoreset_mode = 'sometimes'"),
        ({"num_envs": 2, "action_repeat": 0}, "action_repeat = 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            make_vec(sets=sets, **kwargs)
    with pytest.raises(TypeError, match="frobnicate"):  # an unknown option names itself
        make_vec(2, sets=sets, frobnicate=1)
    with pytest.raises(ValueError, match="n_envs = 0"):
        BatchedVectorEnv([])


def test_merge_infos_keeps_the_first_groups_dtype():
    """As `_add_info` over all envs: env 0's int decides the array's dtype; a later group's float is cast."""
    batcher = gym.vector.SyncVectorEnv.__new__(gym.vector.SyncVectorEnv)
    batcher.num_envs = 3
    whole = {}
    for i, info in enumerate([{"a": 1}, {"a": 2.7, "b": {"c": True}}, {"b": {"c": False}, "d": "x"}]):
        whole = batcher._add_info(whole, info, i)
    parts = [batcher._add_info({}, {"a": 1}, 0), {}]
    parts[1] = batcher._add_info(parts[1], {"a": 2.7, "b": {"c": True}}, 1)
    parts[1] = batcher._add_info(parts[1], {"b": {"c": False}, "d": "x"}, 2)
    _assert_same_infos(whole, merge_infos(parts))
    assert merge_infos(parts)["a"].dtype == np.int64 and list(merge_infos(parts)["a"]) == [1, 2, 0]


def test_workers_die_with_a_killed_parent(tmp_path, sets):
    """SIGKILL of the process that owns the vector env: its workers exit too (procs.die_with_parent)."""
    script = textwrap.dedent(
        f"""
        import json, os, signal, sys
        from auvsim.envs import make_vec
        venv = make_vec(2, n_workers=2, sets={sets!r})
        venv.reset(seed=0)
        print(json.dumps([p.pid for p in venv.processes]), flush=True)
        sys.stdin.readline()
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=os.environ
    )
    pids = json.loads(proc.stdout.readline())
    assert len(pids) == 2 and all(pid_alive(p) for p in pids)
    proc.stdin.write("\n")
    proc.stdin.flush()
    assert proc.wait(60) == -signal.SIGKILL
    deadline = time.monotonic() + 60  # a liveness bound, not a speed test: the watchdog polls every 0.5 s
    while any(pid_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(pid_alive(p) for p in pids)


def test_action_repeat_holds_one_leg_for_k_frames(sets):
    """action_repeat=3 equals the mission flown with the step's leg held 3 frames; the last step may be shorter."""
    long_sets = [*sets, "run.time_limit_s=20"]  # 20 frames: 6 steps of 3 and one of 2
    env3 = CableSearchEnv(sets=long_sets, action_repeat=3)
    env1 = CableSearchEnv(sets=long_sets)
    o3, _ = env3.reset(seed=6)
    env1.reset(seed=6)
    rng = np.random.default_rng(1)
    frames, total, ended = [], 0.0, False
    while not ended:
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        o3, r3, term, trunc, info = env3.step(a)
        cmd = env1.action_to_command(float(a[0]), env1._last)
        for _ in range(info["frames"]):
            res = env1.mission.step(cmd)
            env1._last = res.observation
        assert np.array_equal(o3, env1._features(res.observation)) and info["t_s"] == res.observation.t_s
        assert r3 == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
        assert info["reward_terms"]["time_cost_m"] == pytest.approx(-0.1 * 0.25 * info["frames"])
        frames.append(info["frames"])
        total += info["reward_terms"]["observed_m"]
        ended = term or trunc
    assert frames == [3] * 6 + [2] and trunc
    assert total == pytest.approx(info["eq3_numerator_m"], abs=1e-9)
    from gymnasium.utils.env_checker import check_env

    check_env(CableSearchEnv(sets=long_sets, action_repeat=2), skip_render_check=True)
    env1.close()
    env3.close()
