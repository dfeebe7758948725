"""Joint vehicle-and-cable SLAM: heading bias and DVL scale as graph variables (mapper.nav_bias_states)."""

from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest

from auvsim.cable_frame import CableFrame
from auvsim.config import MapperConfig, load_config
from auvsim.mapping import CableMapper
from auvsim.mapping.nav_bias import bias_jacobian, bias_prior_sigmas, extrapolate_error, white_sigma_m
from auvsim.routes import PriorMap
from auvsim.types import CableObservation, NavEstimate

IMPROVED_MAPPER: MapperConfig = load_config(None, ["planner.kind=improved"]).mapper
DRIFT_FRAC = 0.005


def _rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _prior(length_m: float, offset_m: float, bearing_rad: float = 0.0) -> PriorMap:
    """A straight prior `offset_m` to the left of a straight true cable along `bearing_rad`, good in shape."""
    a = np.arange(0.0, length_m + 1e-9, 1.0)
    pts = np.column_stack([a, np.full_like(a, offset_m)]) @ _rot(bearing_rad).T
    return PriorMap(
        pts, np.full(len(a), 2.0), CableFrame.from_points(pts), "high", offset_m, 6.0, 2.0, np.full(len(a), 0.1), 50.0
    )


def _zigzag_truth(length_m: float, amp_m: float = 5.0, leg_angle_deg: float = 45.0, step_m: float = 0.25):
    """True vehicle positions zig-zagging across the cable y = 0 (cable frame) from x = 0 to `length_m`."""
    t = np.tan(np.radians(leg_angle_deg))
    period = 4.0 * amp_m / t  # along travel of one full zig-zag
    x = np.arange(0.0, length_m, step_m * np.cos(np.radians(leg_angle_deg)))
    ph = (x / period) % 1.0
    y = amp_m * np.where(ph < 0.25, 4 * ph, np.where(ph < 0.75, 2 - 4 * ph, 4 * ph - 4))
    return np.column_stack([x, y])


def _stream(
    cfg: MapperConfig,
    heading_bias_rad: float,
    scale_error: float,
    *,
    length_m: float = 400.0,
    bearing_rad: float = 0.3,
    observe: bool = True,
    seed: int = 0,
    path_cable: np.ndarray | None = None,
):
    """Fly the zig-zag with a dead-reckoned estimate rotated by the bias and scaled; returns (mapper, errors)."""
    rng = np.random.default_rng(seed)
    rot = _rot(bearing_rad)
    truth_c = _zigzag_truth(length_m) if path_cable is None else path_cable
    truth = truth_c @ rot.T
    start_err = np.array([0.3, -0.2])
    est = truth[0] + start_err + (1.0 + scale_error) * (truth - truth[0]) @ _rot(heading_bias_rad).T
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(est, axis=0), axis=1))])
    m = CableMapper(_prior(length_m + 20.0, 1.5, bearing_rad), cfg)
    along_dir = rot[:, 0]
    dr_err, fixed_err = [], []
    for k in range(len(truth)):
        var = 0.5**2 + (DRIFT_FRAC * dist[k]) ** 2
        nav = NavEstimate(
            float(k), np.array([*est[k], -50.0]), np.zeros(3), np.zeros(3), 1.5, 48.5, var * np.eye(2), float(dist[k])
        )
        y_c = truth_c[k, 1]
        if observe and abs(y_c) < 0.6 and k % 4 == 0:
            pts_true = truth[k] - y_c * rot[:, 1] + np.outer([-0.3, 0.0, 0.3], along_dir)
            rel = (pts_true - truth[k]) @ _rot(heading_bias_rad).T  # the camera sees through the biased heading
            pts = est[k] + rel + rng.normal(0.0, 0.05, rel.shape)
            obs = CableObservation(
                float(k), pts, np.repeat((0.05**2 * np.eye(2))[None], 3, axis=0), nav.position_cov_m2
            )
            m.add_observation(obs, nav)
        if k % 4 == 0 or k == len(truth) - 1:
            m.update(nav)
            dr_err.append(np.linalg.norm(est[k] - truth[k]))
            fixed_err.append(np.linalg.norm(m.vehicle_position_enu(nav) - truth[k]))
    return m, np.array(dr_err), np.array(fixed_err)


def _cfg(mode: str, **kw) -> MapperConfig:
    return dataclasses.replace(IMPROVED_MAPPER, nav_bias_states=mode, nav_drift_frac=DRIFT_FRAC, **kw)


def test_jacobian_is_the_first_order_rotation_and_scale_of_the_displacement():
    dx = np.array([3.0, -4.0])
    b, s = 0.01, -0.004
    exact = (1.0 + s) * _rot(b) @ dx - dx  # the error a rotated, scaled dead-reckoned displacement adds
    lin = bias_jacobian(dx, "heading_dvl") @ np.array([b, s])
    assert lin == pytest.approx(exact, abs=(b * b + s * s) * 5.0 + 1e-12)
    assert np.all(bias_jacobian(dx, "heading")[:, 1] == 0.0)
    assert np.all(bias_jacobian(dx, "off") == 0.0)
    assert extrapolate_error(np.array([1.0, 2.0]), dx, np.array([b, s]), "heading") == pytest.approx(
        np.array([1.0, 2.0]) + b * np.array([4.0, 3.0])
    )
    sig = bias_prior_sigmas(0.005, 0.5)
    assert np.hypot(*sig) == pytest.approx(0.005) and sig[0] == pytest.approx(sig[1])
    assert bias_prior_sigmas(0.005, 1.0)[0] == pytest.approx(0.005)
    # A share outside [0, 1] is clamped (all heading), never a NaN sigma; the floor keeps the noise model regular.
    assert bias_prior_sigmas(0.005, 1.5) == pytest.approx([0.005, 1e-9])
    # No drift stated: the floor of 1e-6 per distance keeps both priors proper (split as the share says).
    assert bias_prior_sigmas(0.0, 0.5) == pytest.approx([1e-6 * np.sqrt(0.5)] * 2, rel=1e-9)
    assert white_sigma_m(0.005, 100.0) == pytest.approx(0.05)
    # A random walk below one metre too (poses closer than 1 m), and nothing for travel backwards.
    assert white_sigma_m(0.005, 0.25) == pytest.approx(0.0025)
    assert white_sigma_m(0.005, -1.0) == 0.0


def test_repeated_crossings_make_the_heading_bias_converge_to_the_injected_one():
    b_true = 0.008  # 2.3 prior sigma
    m, dr, fixed = _stream(_cfg("heading"), b_true, 0.0)
    beta, sigma = m.nav_bias
    prior_sigma = bias_prior_sigmas(DRIFT_FRAC, 0.5)[0]
    assert beta[0] == pytest.approx(b_true, abs=0.2 * b_true)
    assert sigma[0] < 0.3 * prior_sigma
    # The scale has no column in heading mode: it stays at its prior (to the solver's rounding).
    assert beta[1] == pytest.approx(0.0, abs=1e-12) and sigma[1] == pytest.approx(bias_prior_sigmas(DRIFT_FRAC, 0.5)[1])
    # Navigation corrected: the end error far below dead reckoning's (about b * 400 m = 3 m).
    assert dr[-1] > 2.5
    assert fixed[-1] < 0.3 * dr[-1]


def test_the_bias_estimate_follows_the_sign_and_size_of_the_injected_bias():
    est = [_stream(_cfg("heading"), b, 0.0, length_m=300.0)[0].nav_bias[0][0] for b in (-0.006, 0.0, 0.006)]
    assert est[0] < -0.004 and abs(est[1]) < 0.0015 and est[2] > 0.004


def test_without_cable_observations_the_biases_stay_at_their_prior():
    m, dr, fixed = _stream(_cfg("heading_dvl"), 0.008, 0.004, observe=False)
    beta, sigma = m.nav_bias
    assert np.all(beta == 0.0)
    assert sigma == pytest.approx(bias_prior_sigmas(DRIFT_FRAC, 0.5))
    assert m.n_poses == 0
    assert fixed == pytest.approx(dr)  # nothing seen, nothing corrected


def test_off_leaves_the_mapper_as_it_was_and_the_drift_rate_model_corrects_less():
    b_true = 0.008
    m_off, _, fixed_off = _stream(_cfg("off"), b_true, 0.0)
    m_ref, _, fixed_ref = _stream(IMPROVED_MAPPER, b_true, 0.0)
    assert m_off.nav_bias[0].tolist() == [0.0, 0.0]
    u_key = gtsam.symbol("u", 0)
    assert not m_off.isam.getLinearizationPoint().exists(u_key)  # off: no bias variable in the graph at all
    assert np.array_equal(m_off.posterior().normal_mean_m, m_ref.posterior().normal_mean_m)
    assert np.array_equal(fixed_off, fixed_ref)
    m_on, _, fixed_on = _stream(_cfg("heading"), b_true, 0.0)
    assert m_on.isam.getLinearizationPoint().exists(u_key)
    # Zig-zag legs: the drift per metre travelled points the wrong way on every other leg.
    assert fixed_on[-1] < fixed_off[-1]


def test_dvl_scale_is_observable_only_where_the_track_turns_across_the_cable_frame():
    # A cable with a 90-degree bend (an L): along-track travel on the first leg becomes cross-track on the second.
    a = np.arange(0.0, 200.0, 1.0)
    leg1 = np.column_stack([a, 0.3 * np.sin(a / 7.0)])
    leg2 = np.column_stack([np.full_like(a, 200.0) + 0.3 * np.sin(a / 7.0), a + 1.0])
    path = np.vstack([leg1, leg2])
    # The prior is the L itself (good in shape), offset 1.5 m to the left of its first leg.
    s_true = 0.01
    rng_est = []
    for mode in ("heading", "heading_dvl"):
        cfg = _cfg(mode)
        m = CableMapper(_l_prior(path), cfg)
        _fly_along(m, path, 0.0, s_true)
        rng_est.append(m.nav_bias)
    (beta_h, _), (beta_hd, sig_hd) = rng_est
    assert beta_h[1] == pytest.approx(0.0, abs=1e-12)  # no scale column in heading mode: rounding only
    assert beta_hd[1] == pytest.approx(s_true, abs=0.4 * s_true)
    assert sig_hd[1] < 0.5 * bias_prior_sigmas(DRIFT_FRAC, 0.5)[1]


def _l_prior(path: np.ndarray) -> PriorMap:
    pts = path + np.array([0.0, 1.5])
    n = len(pts)
    return PriorMap(pts, np.full(n, 2.0), CableFrame.from_points(pts), "high", 1.5, 6.0, 2.0, np.full(n, 0.1), 50.0)


def _fly_along(m: CableMapper, path: np.ndarray, b: float, s: float, seed: int = 1) -> None:
    """Track the cable `path` exactly, observing the point under the vehicle every metre."""
    rng = np.random.default_rng(seed)
    est = path[0] + (1.0 + s) * (path - path[0]) @ _rot(b).T
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(est, axis=0), axis=1))])
    for k in range(len(path)):
        var = 0.5**2 + (DRIFT_FRAC * dist[k]) ** 2
        nav = NavEstimate(
            float(k), np.array([*est[k], -50.0]), np.zeros(3), np.zeros(3), 1.5, 48.5, var * np.eye(2), float(dist[k])
        )
        pts = est[k][None] + rng.normal(0.0, 0.05, (1, 2))
        m.add_observation(CableObservation(float(k), pts, (0.05**2 * np.eye(2))[None], nav.position_cov_m2), nav)
        m.update(nav)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("mapper.nav_bias_states=yaw", "mapper.nav_bias_states = 'yaw': expected one of off, heading, heading_dvl"),
        ("mapper.nav_heading_share=1.5", "mapper.nav_heading_share = 1.5: accepted range is [0, 1]"),
        (
            "mapper.prior_registration=loose",
            "mapper.prior_registration = 'loose': expected one of auto, pinned, rigid",
        ),
        ("mapper.prior_along_sigma_frac=0", "mapper.prior_along_sigma_frac = 0"),
        ("mapper.prior_rotation_sigma_frac=-1", "mapper.prior_rotation_sigma_frac = -1"),
    ],
)
def test_bad_nav_bias_knobs_exit_2_with_one_line_naming_the_field(auvsim_cli, override, fragment):
    rc, err = auvsim_cli(["routes", "--set", override])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in err


def test_defaults_keep_the_bias_states_off_for_both_planners():
    assert MapperConfig().nav_bias_states == "off"
    assert IMPROVED_MAPPER.nav_bias_states == "off"


def test_a_mission_reports_navigation_error_of_dead_reckoning_and_of_the_joint_estimate(short_route_sets):
    from auvsim.mission import Mission

    sets = [*short_route_sets, "planner.kind=improved", "detector.kind=oracle", "run.figures=false"]
    sets += ["mapper.nav_bias_states=heading", "vehicle.nav_drift_frac=0.02", "run.seed=3"]
    mission = Mission(load_config(None, sets))
    res = mission.run()
    last = mission.log.trajectory[-1]
    dr_end = float(np.hypot(last.est_x_m - last.true_x_m, last.est_y_m - last.true_y_m))
    assert res["nav_error_end_m"] == pytest.approx(dr_end, rel=1e-6)
    est = np.array([[r.est_x_m - r.true_x_m, r.est_y_m - r.true_y_m] for r in mission.log.trajectory])
    assert res["nav_error_rms_m"] == pytest.approx(float(np.sqrt(np.mean(np.sum(est**2, axis=1)))), rel=1e-6)
    assert res["nav_heading_bias_rad"] == mission.vehicle.sensors.heading_bias_rad
    assert res["nav_heading_bias_est_rad"] == mission.mapper.nav_bias[0][0] != 0.0  # the cable was seen
    assert 0.0 <= res["nav_error_normal_end_m"] <= res["nav_error_end_m"] + 1e-12
    assert res["nav_error_mapper_end_m"] != res["nav_error_end_m"]  # the graph moved the estimate


def test_synthetic_stream_with_a_heading_bias_rotates_and_scales_the_track_about_its_start():
    from auvsim.routes import reference_route
    from auvsim.testing.synthetic import tracking_stream

    b, s = 0.01, 0.005
    frames = tracking_stream(
        reference_route(4),
        np.random.default_rng(0),
        initial_sigma_m=0.0,
        end_arc_m=60.0,
        heading_bias_rad=b,
        scale_error=s,
    )
    est = np.array([f.nav.position_enu_m[:2] for f in frames])
    truth = est - np.array([f.nav_error_enu_m for f in frames])
    expect = est[0] + (1.0 + s) * (truth - truth[0]) @ _rot(b).T
    assert est == pytest.approx(expect, abs=1e-9)
    assert np.linalg.norm(frames[-1].nav_error_enu_m) > 0.5 * b * 55.0  # a real error, not zero
    seen = [f for f in frames if f.observation is not None]
    assert len(seen) > 0.5 * len(frames)


def test_nav_error_tally_gives_end_rms_and_the_cable_normal_component():
    from auvsim.mission.scoring import NavErrorTally

    tally = NavErrorTally()
    assert tally.results(0.0) == {}
    truth = np.zeros(2)
    tally.add(truth, np.array([3.0, 4.0]), np.array([0.0, 1.0]))
    tally.add(truth, np.array([0.0, 2.0]), np.array([1.0, 0.0]))
    r = tally.results(0.0)  # cable along east: the normal is north
    assert r["nav_error_end_m"] == 2.0 and r["nav_error_mapper_end_m"] == 1.0
    assert r["nav_error_rms_m"] == pytest.approx(np.sqrt((25.0 + 4.0) / 2))
    assert r["nav_error_mapper_rms_m"] == pytest.approx(1.0)
    assert r["nav_error_normal_end_m"] == 2.0 and r["nav_error_mapper_normal_end_m"] == 0.0
    r90 = tally.results(np.pi / 2)  # cable along north: the normal is west
    assert r90["nav_error_normal_end_m"] == pytest.approx(0.0, abs=1e-12)
    assert r90["nav_error_mapper_normal_end_m"] == pytest.approx(1.0)


def test_a_station_seen_from_a_later_pose_is_as_uncertain_as_the_random_walk_travelled_to_it():
    # The white part of the pose chain is a random walk: nav_drift_frac * sqrt(d) over d metres between poses.
    # A bias prior of ~5e-6 rad (heading share 1e-6) keeps the bias terms out (2 mm over 400 m); a prior bad in
    # shape (2 m local sigma, 5 m correlation) keeps the two sightings, 300 m apart, from informing each other;
    # the navigation reports only its start fix's covariance, so the floor it puts on a station stays below.
    var0_m2, det_sigma_m = 0.02**2, 0.05
    a = np.arange(0.0, 501.0, 1.0)
    pts = np.column_stack([a, np.full_like(a, 1.5)])
    prior = PriorMap(
        pts, np.full(len(a), 2.0), CableFrame.from_points(pts), "high", 1.5, 6.0, 1.0, np.full(len(a), 2.0), 5.0
    )
    m = CableMapper(prior, _cfg("heading", nav_heading_share=1e-6))

    def nav(d_m: float) -> NavEstimate:
        pos = np.array([d_m, 0.0, -50.0])
        return NavEstimate(d_m, pos, np.zeros(3), np.zeros(3), 1.5, 48.5, var0_m2 * np.eye(2), d_m)

    m.update(nav(0.0))  # the chain's first pose: the start, with the start fix's covariance
    sight_m = np.array([100.0, 400.0])
    for d in sight_m:
        n = nav(float(d))
        obs = CableObservation(d, np.array([[d, 0.0]]), (det_sigma_m**2 * np.eye(2))[None], n.position_cov_m2)
        m.add_observation(obs, n)
        m.update(n)
    along = m.frame.to_cable(np.column_stack([sight_m, np.zeros(2)]))[:, 0]
    idx = np.rint((along - m.along_m[0]) / m.h_m).astype(int)
    assert m.observed[idx].all() and m.observed.sum() == 2
    var_m2 = m.posterior().normal_sigma_m[idx] ** 2
    # Station variance = start fix + detection + f**2 * d (walked from the start), to within 2 %.
    walk_m2 = var_m2 - var0_m2 - det_sigma_m**2
    assert walk_m2 == pytest.approx(DRIFT_FRAC**2 * sight_m, rel=0.02)
    # Between the sightings: it grows by f**2 * 300 m, i.e. a sigma of f * sqrt(300 m) = 8.7 cm.
    assert np.sqrt(var_m2[1] - var_m2[0]) == pytest.approx(DRIFT_FRAC * np.sqrt(300.0), rel=0.02)


def _displaced_prior_trial(
    seed: int, sets: tuple[str, ...] = (), end_arc_m: float | None = None
) -> tuple[float, float, float]:
    """(true, estimated, 1-sigma) heading bias [rad] of one tracking run over a displaced, rotated path-3 prior.

    The prior is the paper model at level high (70 m lateral offset, rotation uniform in +-26 mrad, shape
    error <= 1 m), one trial per seed; the heading bias and DVL scale are drawn from their priors (the
    vehicle model's split of 0.5 % drift), the stream dead-reckons them (track rotated and scaled about
    the start, camera vectors turned by the bias).
    """
    from auvsim.routes import make_prior, reference_route
    from auvsim.testing.synthetic import tracking_stream

    cfg = load_config(
        None,
        ["planner.kind=improved", "displacement.level=high", f"displacement.trial={seed}"]
        + ["mapper.nav_bias_states=heading", *sets],
    )
    route = reference_route(3, 0)
    prior = make_prior(route, cfg.displacement, seed=0)
    rng = np.random.default_rng([seed, 7])
    sigma_b, sigma_s = bias_prior_sigmas(cfg.mapper.nav_drift_frac, cfg.mapper.nav_heading_share)
    b, s = float(rng.normal(0.0, sigma_b)), float(rng.normal(0.0, sigma_s))
    stream = tracking_stream(route, rng, heading_bias_rad=b, scale_error=s, initial_sigma_m=0.5, end_arc_m=end_arc_m)
    m = CableMapper(prior, cfg.mapper)
    for fr in stream:
        if fr.observation is not None:
            m.add_observation(fr.observation, fr.nav)
        m.update(fr.nav)
    beta, sigma = m.nav_bias
    return b, float(beta[0]), float(sigma[0])


@pytest.mark.slow
def test_the_heading_bias_sigma_is_calibrated_over_displaced_rotated_priors():
    # Over 12 trials (each its own prior rotation, offset side and bias draw) the error of the estimate stays
    # within 2 reported sigmas in ~95 % of them; the pinned registration of the code before (prior rotation
    # read as heading bias, camera vectors taken as unbiased) managed 2-4 of 8 on this stream.
    z = []
    for seed in range(12):
        b, est, sig = _displaced_prior_trial(seed)
        z.append((est - b) / sig)
    z = np.abs(np.array(z))
    print("|z| per trial:", z.round(2))
    assert np.mean(z <= 2.0) >= 10 / 12, z.round(2)
    assert np.mean(z <= 1.0) >= 5 / 12, z.round(2)  # not calibrated by a sigma inflated past usefulness
