"""GraphSLAM mapper in closed form: robust weights, gating, node spacing, bound growth, floors, the lazy chain."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import auvsim.mapping.graph_slam as graph_slam
from auvsim.cable_frame import CableFrame
from auvsim.config import MapperConfig, load_config
from auvsim.mapping import CableMapper
from auvsim.routes import PriorMap
from auvsim.types import CableObservation, NavEstimate

IMPROVED_MAPPER: MapperConfig = load_config(None, ["planner.kind=improved"]).mapper


def _cfg(**overrides) -> MapperConfig:
    return dataclasses.replace(IMPROVED_MAPPER, **overrides)


def _prior(length_m: float, sigma_m, slope: float = 0.0) -> PriorMap:
    """A straight prior along the frame's x axis at `slope` (cable frame = ENU), a point per metre."""
    x = np.arange(0.0, length_m + 1e-9, 1.0)
    sigma = np.broadcast_to(np.asarray(sigma_m, float), x.shape).copy()
    pts = np.column_stack([x, slope * x])
    return PriorMap(pts, sigma, CableFrame((0.0, 0.0), 0.0), "high", 0.0, 3.0 * float(sigma.max()))


def _nav(x: float, y: float, dist: float = 0.0, sigma: float = 0.05, cov: np.ndarray | None = None) -> NavEstimate:
    return NavEstimate(
        t_s=dist,
        position_enu_m=np.array([x, y, -100.0]),
        rpy_rad=np.zeros(3),
        velocity_body_mps=np.zeros(3),
        altitude_m=2.0,
        depth_m=98.0,
        position_cov_m2=sigma**2 * np.eye(2) if cov is None else np.asarray(cov, float),
        distance_travelled_m=dist,
    )


def _obs(points, nav: NavEstimate, det_sigma: float = 0.05, source: str = "camera") -> CableObservation:
    pts = np.asarray(points, float).reshape(-1, 2)
    return CableObservation(
        t_s=nav.t_s,
        points_enu_m=pts,
        detection_cov_m2=np.repeat((det_sigma**2 * np.eye(2))[None], len(pts), axis=0),
        nav_cov_m2=nav.position_cov_m2,
        source=source,
    )


def _see(m: CableMapper, x: float, y: float, dist: float = 0.0, nav_sigma: float = 0.05, det_sigma: float = 0.05):
    nav = _nav(x, y, dist, nav_sigma)
    m.add_observation(_obs([[x, y]], nav, det_sigma), nav)
    return m.update(nav)


# --- robust weights and the gate ------------------------------------------------------------------------------

SIGMA_P, SIGMA_D, SIGMA_N, FAR_Y = 50.0, 0.5, 0.01, 200.0
Z = FAR_Y / np.hypot(SIGMA_P, SIGMA_D)  # the point's innovation in sigmas of map (the prior) + detection


@pytest.mark.parametrize(
    ("loss", "source", "weight"),
    [
        ("none", "camera", 1.0),
        ("huber", "camera", 2.0 / Z),  # robust_k = 2
        ("cauchy", "camera", 1.0 / (1.0 + (Z / 2.0) ** 2)),
        ("huber", "tracker", 1.0 / (1.0 + Z**2)),  # a tracker point: tracker_robust_loss cauchy, k = 1
        ("cauchy", "tracker", 1.0 / (1.0 + Z**2)),
    ],
)
def test_one_points_information_is_its_detection_scaled_by_its_sources_robust_weight(loss, source, weight):
    """One point 4 map sigmas off a 50 m prior: the station's posterior sigma is sigma_d / sqrt(w) (the prior's
    1/2500 m^-2 and the 1 cm navigation change it by < 1e-3), w the IRLS weight of the point's loss."""
    m = CableMapper(
        _prior(200.0, SIGMA_P),
        _cfg(robust_loss=loss, robust_k=2.0, tracker_robust_loss="cauchy", tracker_robust_k=1.0, gate_sigma=0.0),
    )
    nav = _nav(100.0, FAR_Y, sigma=SIGMA_N)
    m.add_observation(_obs([[100.0, FAR_Y]], nav, SIGMA_D, source), nav)
    post = m.update(nav)
    assert post.normal_sigma_m[100] == pytest.approx(np.sqrt(SIGMA_D**2 / weight + SIGMA_N**2), rel=1e-3)
    assert post.world_mean_m[100] == pytest.approx(FAR_Y, abs=0.1)  # the prior is too weak to hold it back


@pytest.mark.parametrize(("y", "accepted"), [(240.0, True), (260.0, False)])
def test_the_gate_rejects_a_point_beyond_gate_sigma_innovation_sigmas(y, accepted):
    """gate_sigma 5 on a 50 m prior: 240 m off is 4.8 sigma (kept), 260 m is 5.2 sigma (rejected, map unchanged)."""
    m = CableMapper(_prior(200.0, SIGMA_P), _cfg(gate_sigma=5.0))
    before = m.posterior()
    nav = _nav(100.0, y, sigma=SIGMA_N)
    m.add_observation(_obs([[100.0, y]], nav, SIGMA_D), nav)
    post = m.update(nav)
    assert m.last_info.rejected_points == int(not accepted)
    assert m.last_info.new_factors == (2 if accepted else 0)  # a wholly gated frame adds no factor at all
    assert m.n_poses == int(accepted) and bool(m.observed[100]) is accepted
    if accepted:
        assert post.world_mean_m[100] == pytest.approx(y, abs=0.1)
    else:
        np.testing.assert_array_equal(post.world_mean_m, before.world_mean_m)
        np.testing.assert_array_equal(post.normal_sigma_m, before.normal_sigma_m)


def test_a_gate_below_one_sigma_still_gates():
    """gate_sigma = 0.5 (accepted range starts above 0): a point 0.8 sigma off is rejected, one 0.3 sigma off kept."""
    for z, accepted in ((0.8, False), (0.3, True)):
        m = CableMapper(_prior(200.0, SIGMA_P), _cfg(gate_sigma=0.5))
        y = z * np.hypot(SIGMA_P, SIGMA_D)
        nav = _nav(100.0, y, sigma=SIGMA_N)
        m.add_observation(_obs([[100.0, y]], nav, SIGMA_D), nav)
        m.update(nav)
        assert (m.last_info.rejected_points, bool(m.observed[100])) == (int(not accepted), accepted)


def test_points_beyond_the_mapped_stretch_are_rejected_and_the_rest_of_the_frame_is_kept():
    m = CableMapper(_prior(60.0, 5.0), _cfg())
    nav = _nav(30.0, 1.0)
    m.add_observation(_obs([[-3.0, 1.0], [30.0, 1.0], [64.0, 1.0]], nav), nav)
    post = m.update(nav)
    assert m.last_info.rejected_points == 2 and m.last_info.new_factors == 2  # one point factor, one pose
    assert m.last_info.new_poses == 1 and m.last_info.new_frames == 1
    m.update(_nav(31.0, 1.0, 1.0))
    assert (m.last_info.new_frames, m.last_info.new_factors, m.last_info.new_poses) == (0, 0, 0)
    assert np.flatnonzero(m.observed).tolist() == [30]
    assert post.world_mean_m[30] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("spacing_m", [0.5, 2.0])
def test_an_observation_lands_on_its_own_station_at_any_node_spacing(spacing_m):
    m = CableMapper(_prior(60.0, 5.0), _cfg(node_spacing_m=spacing_m))
    post = _see(m, 40.0, 3.0)
    j = int(np.argmin(np.abs(m.along_m - 40.0)))
    assert m.along_m[j] == pytest.approx(40.0)
    assert np.flatnonzero(m.observed).tolist() == [j]
    assert post.world_mean_m[j] == pytest.approx(3.0, abs=0.01)
    assert post.normal_sigma_m[j] < 0.1


def test_where_along_a_straight_cable_a_point_is_seen_does_not_change_the_map():
    """A featureless cable tells nothing about where along itself a point is: on a straight cable at slope 0.5
    (10 m stations, no heading error to widen the snap), a point seen 4 m along from its station, from above it,
    gives the same map as the same cable seen at the station."""
    maps = []
    for x in (100.0, 104.0):
        m = CableMapper(_prior(300.0, 5.0, slope=0.5), _cfg(node_spacing_m=10.0, heading_error_deg=0.0))
        maps.append(_see(m, x, 0.5 * x + 1.0, nav_sigma=1.0))
        assert np.flatnonzero(m.observed).tolist() == [10]
    for field in ("world_mean_m", "normal_mean_m", "normal_sigma_m", "relative_sigma_m"):
        np.testing.assert_allclose(getattr(maps[1], field), getattr(maps[0], field), rtol=0, atol=1e-7)
    assert maps[0].world_mean_m[10] - 50.0 > 0.1  # the sighting moved the map: the comparison has something to see


def test_perfect_navigation_with_zero_covariance_still_maps_the_cable():
    """A navigation estimate that states no error (a ground-truth pose) gives the detection's own sigma."""
    m = CableMapper(_prior(60.0, 5.0), _cfg())
    nav = _nav(30.0, 2.0, cov=np.zeros((2, 2)))
    m.add_observation(_obs([[30.0, 2.0]], nav), nav)
    post = m.update(nav)
    assert np.all(np.isfinite(post.world_mean_m)) and np.all(np.isfinite(post.relative_sigma_m))
    assert post.world_mean_m[30] == pytest.approx(2.0, abs=0.01)
    assert post.normal_sigma_m[30] == pytest.approx(0.05, rel=0.01)


def test_prior_map_error_model_interpolates_the_stated_local_sigma_at_the_stations():
    """A prior stating a 2 m shared offset and a local sigma rising from 1 to 3 m along the route: before any
    sighting the band at each station is sqrt(2^2 + local^2) with the local sigma of that station."""
    x = np.arange(0.0, 100.0 + 1e-9, 1.0)
    pts = np.column_stack([x, np.zeros_like(x)])
    local = 1.0 + 2.0 * x / 100.0
    prior = PriorMap(pts, np.sqrt(4.0 + local**2), CableFrame((0.0, 0.0), 0.0), "high", 0.0, 9.0, 2.0, local, 30.0)
    m = CableMapper(prior, _cfg(node_spacing_m=2.0))
    stations_local = 1.0 + 2.0 * m.along_m / 100.0
    np.testing.assert_allclose(m.posterior().normal_sigma_m, np.sqrt(4.0 + stations_local**2), rtol=1e-9)
    assert m.shared_sigma_m == 2.0 and m.prior_correlation_m == 30.0


@pytest.mark.parametrize(("slope", "widened"), [(0.095, False), (0.1, True)])
def test_heading_from_data_retabulates_the_envelope_only_past_five_percent_of_the_current_angle(slope, widened):
    """21 stations of a cable departing from a straight prior at a constant slope: the band beyond them grows
    with the heading angle 3 x RMS(departure slope), taken only when it differs from the configured 15 deg by
    more than 5 % (slope 0.095: 3 %, kept; 0.1: 8.6 %, taken)."""
    from auvsim.mapping import envelope_from_config

    cfg = _cfg(gate_sigma=0.0)
    m = CableMapper(_prior(100.0, 5.0), cfg)
    for k, x in enumerate(np.arange(20.0, 41.0, 1.0)):
        nav = _nav(x, 1.0 + slope * (x - 20.0), float(k))
        m.add_observation(_obs([[x, 1.0 + slope * (x - 20.0)]], nav), nav)
    post = m.update(nav)
    dev_slope = np.diff(post.world_mean_m - m.prior_normal_m)[20:40]
    t, t_cfg = 3.0 * float(np.sqrt(np.mean(dev_slope**2))), np.tan(np.radians(cfg.heading_error_deg))
    assert bool(abs(t - t_cfg) > 0.05 * t_cfg) is widened and abs(t - t_cfg) > 0.02 * t_cfg  # the case it means
    heading_deg = float(np.degrees(np.arctan(t if widened else t_cfg)))
    env_5m = float(envelope_from_config(np.array([5.0]), cfg, heading_error_deg=heading_deg)[0]) / 3.0
    assert post.normal_sigma_m[45] == pytest.approx(np.hypot(post.normal_sigma_m[40], env_5m), rel=1e-6)


def test_the_shared_offsets_huber_weight_follows_the_learnt_offset_to_within_five_percent():
    """Ten sightings of a cable 20 m off a prior whose 5 m sigma is half shared offset: the offset is learnt at
    about 3 of its sigmas, and the Huber kernel on its prior (applied by IRLS) has the weight sigma / |offset|
    of that estimate, to within the 5 % the swap tolerates."""
    m = CableMapper(_prior(100.0, 5.0), _cfg(gate_sigma=0.0, shared_offset_frac=0.5))
    for k in range(10):
        _see(m, 20.0 + k, 20.0, dist=float(k))
    offset_m = m.isam.calculateEstimate().atPoint2(graph_slam._sym("s", 0))[1]
    assert abs(offset_m) > 2.5 * m.shared_sigma_m
    assert m._s_weight == pytest.approx(m.shared_sigma_m / abs(offset_m), rel=0.05)


def test_one_sightings_pull_along_the_route_does_not_depend_on_the_node_spacing():
    """The prior's correlation length is in metres: a cable seen 3 m off at 40 m pulls the map at 60, 100 and
    140 m by the same amount with 0.5, 1 or 2 m stations (to 1 cm; the pull falls from 2.5 to 1.4 m there)."""
    pulled = []
    for spacing_m in (0.5, 1.0, 2.0):
        m = CableMapper(_prior(200.0, 5.0), _cfg(gate_sigma=0.0, shared_offset_frac=0.0, node_spacing_m=spacing_m))
        post = _see(m, 40.0, 3.0)
        pulled.append(np.interp([60.0, 100.0, 140.0], m.along_m, post.world_mean_m))
    np.testing.assert_allclose(pulled[0], pulled[1], atol=0.01)
    np.testing.assert_allclose(pulled[2], pulled[1], atol=0.01)
    assert pulled[1][0] > 2.0 and 1.0 < pulled[1][2] < 0.6 * pulled[1][0]


# --- the vehicle-relative bound ---------------------------------------------------------------------------------


def test_relative_bound_before_any_observation_adds_the_navigations_major_axis_variance():
    """Navigation covariance with principal variances 4 and 0.25 m^2 at 30 deg: the bound adds 4 m^2, however
    the ellipse is turned, to the 2 m prior (rel = sqrt(4 + 4))."""
    m = CableMapper(_prior(60.0, 2.0), _cfg())
    for deg in (0.0, 30.0, 90.0):
        th = np.radians(deg)
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        post = m.update(_nav(30.0, 0.0, 10.0, cov=rot @ np.diag([4.0, 0.25]) @ rot.T))
        np.testing.assert_allclose(post.relative_sigma_m, np.sqrt(2.0**2 + 4.0), rtol=1e-12)
        np.testing.assert_allclose(post.normal_sigma_m, 2.0, rtol=1e-12)


def test_relative_bound_on_a_sloped_cable_is_the_normal_axis_detection_plus_the_drift_since_the_pose():
    """Cable at slope 0.5: a perpendicular error e is e * sqrt(1 + 0.25) on the normal axis. A frame 4 m after
    its (shared) pose carries the drift since it, (0.05 * 4 m)^2, on top of its 5 cm detection."""
    m = CableMapper(_prior(60.0, 5.0, slope=0.5), _cfg(pose_spacing_m=5.0, nav_drift_frac=0.05, gate_sigma=0.0))
    n1, n2 = _nav(20.0, 10.0, 0.0, 0.2), _nav(30.0, 15.0, 4.0, 0.2)
    m.add_observation(_obs([[20.0, 10.0]], n1), n1)
    m.add_observation(_obs([[30.0, 15.0]], n2), n2)
    post = m.update(n2)
    assert m.n_poses == 1
    drift_m2 = (0.05 * 4.0) ** 2
    # Station 30 was seen now (no drift since) through a pose 4 m back; station 20 at the pose, 4 m of drift ago.
    assert post.relative_sigma_m[30] == pytest.approx(np.sqrt((0.05**2 + drift_m2) * 1.25), rel=1e-9)
    assert post.relative_sigma_m[20] == pytest.approx(np.sqrt(0.05**2 * 1.25 + drift_m2 * 1.25), rel=1e-9)
    # The absolute sigma there carries that drift too: the later frame's station is the less certain.
    assert post.normal_sigma_m[30] ** 2 - post.normal_sigma_m[20] ** 2 > 0.5 * drift_m2 * 1.25


def test_relative_bound_grows_with_the_larger_of_bias_like_drift_and_reported_covariance_growth():
    """Station seen with 1 m navigation sigma: 100 m later with the same sigma it is bounded by 0.5 % of the
    travel (0.5 m); 10 m later with sigma 1.5 m by the reported growth (2.25 - 1 m^2); plus the detection."""
    m = CableMapper(_prior(60.0, 10.0), _cfg())
    _see(m, 30.0, 0.0, dist=500.0, nav_sigma=1.0)
    det_m2 = 0.05**2
    assert m.update(_nav(40.0, 0.0, 500.0, 1.0)).relative_sigma_m[30] == pytest.approx(0.05, rel=1e-9)
    biased = m.update(_nav(40.0, 0.0, 600.0, 1.0))
    assert biased.relative_sigma_m[30] == pytest.approx(np.sqrt(det_m2 + (0.005 * 100.0) ** 2), rel=1e-9)
    grown = m.update(_nav(40.0, 0.0, 510.0, 1.5))
    assert grown.relative_sigma_m[30] == pytest.approx(np.sqrt(det_m2 + 1.5**2 - 1.0), rel=1e-9)
    # Away from the station the bound is the envelope's growth on top, never below the station's own.
    assert np.all(biased.relative_sigma_m >= biased.relative_sigma_m[30] - 1e-12)
    # Nothing observed entered the graph: the map and its absolute sigma are those of the observation.
    np.testing.assert_array_equal(grown.world_mean_m, biased.world_mean_m)


def test_observed_sigma_is_floored_by_the_reported_navigation_and_the_prior_together():
    """A station seen 240 m after a well-navigated first sighting, with 2 m reported navigation sigma: the graph
    (0.1 % drift per metre) would claim ~0.35 m; the floor is 1 / sqrt(1 / 2^2 + 1 / 3^2) with the 3 m prior."""
    m = CableMapper(_prior(300.0, 3.0), _cfg(shared_offset_frac=0.0, nav_drift_frac=0.001))
    _see(m, 20.0, 0.0, dist=0.0, nav_sigma=0.05)
    post = _see(m, 260.0, 0.0, dist=240.0, nav_sigma=2.0)
    assert float(m.isam.marginalCovariance(graph_slam._sym("c", 260))[1, 1]) < 0.5**2
    assert post.normal_sigma_m[260] == pytest.approx(1.0 / np.sqrt(1.0 / 2.0**2 + 1.0 / 3.0**2), rel=1e-6)
    assert post.normal_sigma_m[20] < 0.1  # the first sighting, well navigated, is not floored up


def test_navigation_error_learnt_from_a_precise_prior_moves_the_vehicle_relative_mean_not_the_map():
    """A 10 cm prior and 2 m navigation: a cable seen 1 m off means the vehicle is 1 m off. The map stays near
    the prior (< 1 % of the way: it weighs 2 m of navigation against a prior of decimetres); the vehicle-relative
    mean is where the vehicle's navigation will find the cable, everywhere along the route."""
    m = CableMapper(_prior(60.0, 0.1), _cfg(shared_offset_frac=0.0, gate_sigma=0.0))
    post = _see(m, 30.0, 1.0, nav_sigma=2.0)
    assert abs(post.world_mean_m[30]) < 0.01
    assert post.normal_mean_m[30] == pytest.approx(1.0, abs=5e-3)
    shift = post.normal_mean_m - post.world_mean_m  # the estimated navigation error, the same at every station
    np.testing.assert_allclose(shift, post.normal_mean_m[30] - post.world_mean_m[30], atol=1e-3)


# --- the lazily built prior chain ---------------------------------------------------------------------------------


def _stream(prior: PriorMap, cfg: MapperConfig, points, chain_ahead: int, monkeypatch):
    monkeypatch.setattr(graph_slam, "_CHAIN_AHEAD_NODES", chain_ahead)
    m = CableMapper(prior, cfg)
    for k, (x, y) in enumerate(points):
        post = _see(m, x, y, dist=float(k))
    return m, post


@pytest.mark.parametrize(
    ("length_m", "points", "correlation_m"),
    [
        # 201 stations: built to 199, the last one summarised by the tail factor.
        (200.0, [(190.0 + k, 2.0) for k in range(8)], 5.0),
        # 601 stations: the observation at 350 m extends the chain past the first 200 built.
        (600.0, [(100.0, 1.0), (101.0, 1.0), (350.0, 2.0), (351.0, 2.0)], 20.0),
    ],
)
@pytest.mark.parametrize("registration", ["pinned", "rigid"])
def test_the_lazily_built_chain_gives_the_whole_chains_posterior(
    monkeypatch, length_m, points, correlation_m, registration
):
    """The tail beyond the built stations is summarised exactly (one factor and its conditional mean): the same
    mean and bounds as building every station, to rounding. The prior's last point is 3x less certain, so a
    tail summary that took the wrong station's variance would show. Rigid: the tail also carries the prior's
    estimated rotation (a sloped prior, so the along shift acts too)."""
    sigma = np.full(int(length_m) + 1, 3.0)
    sigma[-1] = 9.0
    prior = _prior(length_m, sigma, slope=0.0 if registration == "pinned" else 0.02)
    cfg = _cfg(prior_correlation_m=correlation_m, prior_registration=registration)
    lazy_m, lazy = _stream(prior, cfg, points, 200, monkeypatch)
    whole_m, whole = _stream(prior, cfg, points, 10**6, monkeypatch)
    assert lazy_m.n_built < lazy_m.n_nodes == whole_m.n_built
    np.testing.assert_allclose(lazy.world_mean_m, whole.world_mean_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lazy.normal_sigma_m, whole.normal_sigma_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lazy.relative_sigma_m, whole.relative_sigma_m, rtol=0, atol=1e-9)
    assert abs(whole.world_mean_m[-1]) > 0.5  # the tail moved with the observations: the check has something to see
    # The batch re-solve of the same (lazy) graph, tail summary included, gives the same map.
    np.testing.assert_allclose(lazy_m.batch_solve()[0], lazy.world_mean_m, rtol=0, atol=1e-6)


# --- graphs whose sigmas span more than Cholesky's 2^12 test (QR solves them) --------------------------------------


def _pure_offset_prior(length_m: float, offset_sigma_m: float) -> PriorMap:
    """A straight prior stating a route-common offset only (the paper's literal displacement: local sigma 0)."""
    x = np.arange(0.0, length_m + 1e-9, 1.0)
    pts = np.column_stack([x, np.zeros_like(x)])
    sigma = np.full(len(x), offset_sigma_m)
    frame = CableFrame((0.0, 0.0), 0.0)
    return PriorMap(pts, sigma, frame, "low", 0.0, 3.0 * offset_sigma_m, offset_sigma_m, np.zeros(len(x)), length_m)


@pytest.mark.parametrize("offset_sigma_m", [0.5, 25.8])
def test_a_pure_offset_prior_maps_and_one_sighting_moves_the_whole_route(offset_sigma_m):
    """A prior whose only error is a common lateral offset (local sigma 0, the paper's displacement; GTSAM's
    Cholesky called it indeterminate at s0): the mapper builds, and one sighting 0.8 offset sigmas off the
    prior moves every station by the same amount, with the band there shrunk to about the detection's."""
    m = CableMapper(_pure_offset_prior(100.0, offset_sigma_m), _cfg())
    y = 0.8 * offset_sigma_m
    nav = _nav(50.0, y, 0.0, sigma=0.01)
    m.add_observation(_obs([[50.0, y]], nav, det_sigma=0.01), nav)
    post = m.update(nav)
    np.testing.assert_allclose(post.world_mean_m, y, rtol=0, atol=0.02 * offset_sigma_m)
    assert post.normal_sigma_m[0] < 0.1 * offset_sigma_m
    # The batch re-solve of the same graph (the baseline ISAM2 is compared with) solves it too, to the same map.
    np.testing.assert_allclose(m.batch_solve()[0], post.world_mean_m, rtol=0, atol=1e-3 * offset_sigma_m)


@pytest.mark.parametrize(("path", "level"), [(1, "low"), (4, "high")])
def test_the_paper_models_pure_offset_prior_of_a_reference_route_builds_and_updates(path, level):
    """`displacement.rotation_end_offset_frac=0 shape_error_frac=0` (both accepted) on a reference route: the prior
    is the truth shifted by 30-90 % of U only; it crashed every mission in CableMapper.__init__ before."""
    from auvsim.routes import make_prior, route_from_config

    cfg = load_config(
        None,
        [
            f"route.path={path}",
            f"displacement.level={level}",
            "displacement.rotation_end_offset_frac=0",
            "displacement.shape_error_frac=0",
        ],
    )
    prior = make_prior(route_from_config(cfg.route), cfg.displacement, seed=0)
    assert np.all(prior.local_sigma_m == 0.0)
    m = CableMapper(prior, cfg.mapper)
    a0 = float(m.along_m[len(m.along_m) // 2])
    p = m.frame.to_world(np.array([[a0, float(m.prior_normal_m[len(m.along_m) // 2]) + 1.0]]))[0]
    nav = _nav(float(p[0]), float(p[1]), 0.0, sigma=0.05)
    m.add_observation(_obs([p], nav), nav)
    post = m.update(nav)
    assert np.all(np.isfinite(post.world_mean_m)) and np.all(np.isfinite(post.normal_sigma_m))
    assert np.median(post.world_mean_m - m.prior_normal_m) == pytest.approx(1.0, abs=0.1)


def test_one_pose_per_frame_of_a_vehicle_slowing_to_a_stop_does_not_crash():
    """`pose_spacing_m=0` (one pose per frame): frames 29, 17, 6, 2.4 and 1.4 cm of travel apart (a vehicle
    slowing over a deep-route cable, path 1 medium) join poses by links of ~0.1 mm beside a 2.6 m navigation
    sigma and a 25.8 m offset; GTSAM's Cholesky called a cable node indeterminate there. The map follows the
    sightings and every bound stays finite."""
    x = np.arange(0.0, 100.0 + 1e-9, 1.0)
    pts = np.column_stack([x, np.zeros_like(x)])
    local = np.full(len(x), 1.63)
    prior = PriorMap(pts, np.hypot(25.8, local), CableFrame((0.0, 0.0), 0.0), "medium", 0.0, 77.5, 25.8, local, 19.3)
    m = CableMapper(prior, _cfg(pose_spacing_m=0.0))
    dist, along = 530.0, 40.0
    for step_m in (0.5, 0.29, 0.17, 0.064, 0.024, 0.014, 0.005, 0.0):
        dist += step_m
        along += step_m
        nav = _nav(along, 30.0, dist, sigma=2.65)
        m.add_observation(_obs([[along + d, 31.0] for d in (-0.6, 0.0, 0.6)], nav, det_sigma=0.03), nav)
    post = m.update(nav)
    assert m.n_poses == 8
    assert np.all(np.isfinite(post.relative_sigma_m)) and np.all(np.isfinite(post.normal_sigma_m))
    assert post.world_mean_m[int(along)] == pytest.approx(31.0, abs=3.0)


# --- the prior's rigid registration (prior_registration = rigid) ---------------------------------------------


def _meander_prior(truth_fn, length_m: float, local_sigma_m: float = 0.3, rotation_sigma_rad: float = 0.02) -> PriorMap:
    """A prior whose stated error is a 5 m offset, a rotation and a small local shape error (0.3 m over 10 m)."""
    x = np.arange(0.0, length_m + 1e-9, 1.0)
    pts = np.column_stack([x, truth_fn(x)])
    n = len(x)
    sig = float(np.hypot(5.0, local_sigma_m))
    return PriorMap(
        pts,
        np.full(n, sig),
        CableFrame((0.0, 0.0), 0.0),
        "high",
        0.0,
        3.0 * sig,
        offset_sigma_m=5.0,
        local_sigma_m=np.full(n, local_sigma_m),
        correlation_m=10.0,
        rotation_sigma_rad=rotation_sigma_rad,
        shape_sigma_m=np.full(n, local_sigma_m),
        shape_correlation_m=10.0,
    )


def _map_stretch(prior: PriorMap, truth_fn, registration: str, seen_m: tuple[float, float]) -> CableMapper:
    m = CableMapper(prior, _cfg(prior_registration=registration, heading_from_data=False))
    for k, x in enumerate(np.arange(*seen_m, 0.5)):
        _see(m, float(x), float(truth_fn(x)), dist=float(k) * 0.5, nav_sigma=0.02)
    return m


@pytest.mark.parametrize(
    ("kind", "truth_shift_m", "truth_rotation_rad"),
    [("along", 2.5, 0.0), ("rotation", 0.0, 0.012)],
)
def test_a_rigidly_misregistered_prior_is_registered_and_predicts_the_unseen_cable(
    kind, truth_shift_m, truth_rotation_rad
):
    """A meandering cable (3 m, 40 m wavelength) whose prior is its own shape moved 2.5 m along, or rotated
    12 mrad about the prior's centre: seen over 30-130 m, the rigid model learns the shift (or rotation) and
    its map of the unseen 170-270 m is 2x (shift: 0.38 vs 0.84 m RMS) to 4x (rotation: 0.46 vs 2.13 m) better
    than the pinned one's, which can only offset the prior."""
    length = 300.0

    def prior_fn(x):
        return 3.0 * np.sin(2.0 * np.pi * x / 40.0)

    def truth_fn(x):
        xs = np.asarray(x, float) - truth_shift_m
        return prior_fn(xs) + 4.0 + truth_rotation_rad * (xs - 0.5 * length)

    prior = _meander_prior(prior_fn, length)
    err = {}
    for reg in ("pinned", "rigid"):
        m = _map_stretch(prior, truth_fn, reg, (30.0, 130.0))
        ahead = (m.along_m >= 170.0) & (m.along_m <= 270.0)
        err[reg] = float(np.sqrt(np.mean((m.posterior().world_mean_m[ahead] - truth_fn(m.along_m[ahead])) ** 2)))
        if reg == "rigid":
            shift, rotation = m._rigid_est
            # First order in the shift (p(a - da) ~ p - p' da): 2.5 m is 22 deg of the meander's phase, ~10 % low.
            assert shift == pytest.approx(truth_shift_m, abs=0.35)
            # The vehicle's drift-rate variable explains part of a ramp over the seen 100 m too (0.5 %/m prior).
            assert rotation == pytest.approx(truth_rotation_rad, abs=0.004)
    assert err["rigid"] < 0.5
    assert err["pinned"] > 2.0 * err["rigid"]


def test_pinned_registration_is_the_default_without_bias_states_and_rigid_with_them():
    prior = _prior(50.0, 3.0)
    assert not CableMapper(prior, _cfg())._rigid
    assert CableMapper(prior, _cfg(nav_bias_states="heading"))._rigid
    assert not CableMapper(prior, _cfg(nav_bias_states="heading", prior_registration="pinned"))._rigid
    assert CableMapper(prior, _cfg(prior_registration="rigid"))._rigid


def test_a_prior_stating_no_rotation_gets_the_configured_fraction_of_its_sigma_over_its_half_length():
    prior = _prior(200.0, 3.0)  # 201 stations, 100 m half-length, no rotation stated
    assert CableMapper(prior, _cfg(prior_registration="rigid"))._rotation_sigma_rad == pytest.approx(1e-9)
    m = CableMapper(prior, _cfg(prior_registration="rigid", prior_rotation_sigma_frac=2.0))
    assert m._rotation_sigma_rad == pytest.approx(2.0 * 3.0 / 100.0, rel=1e-12)
    assert m._along_sigma_m == pytest.approx(3.0)  # prior_along_sigma_frac 1: isotropic


def test_auto_factorization_takes_qr_only_for_stiff_graphs_and_cholesky_would_crash_there():
    """`mapper.factorization=auto`: the reference routes' default priors keep Cholesky (2x faster with tracker
    factors; their chain links are >= 1.8 % of the offset sigma), a pure-offset prior or one pose per frame gets
    QR; forcing Cholesky on the pure-offset prior is GTSAM's 'indeterminate' failure the switch exists for."""
    from auvsim.mapping.graph_slam import _use_qr

    base = _cfg()
    assert not _use_qr(base, 0.48, 25.8)  # path 3's default prior: chain link 0.48 m, offset 25.8 m
    assert _use_qr(base, 1e-4, 25.8)  # pure offset: links floored at 0.1 mm
    assert _use_qr(dataclasses.replace(base, pose_spacing_m=0.0), 0.48, 25.8)
    assert _use_qr(dataclasses.replace(base, factorization="qr"), 0.48, 25.8)
    assert not _use_qr(dataclasses.replace(base, factorization="cholesky"), 1e-4, 25.8)
    with pytest.raises(RuntimeError, match=r"[Ii]ndetermina(n)?te?"):
        m = CableMapper(_pure_offset_prior(100.0, 25.8), dataclasses.replace(base, factorization="cholesky"))
        nav = _nav(50.0, 20.0, 0.0, sigma=0.01)
        m.add_observation(_obs([[50.0, 20.0]], nav, det_sigma=0.01), nav)
        m.update(nav)
