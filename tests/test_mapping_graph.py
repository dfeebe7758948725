"""GraphSLAM cable mapper: paper Figs. 3-4 behaviour, consistency, robustness and the catenary envelope."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from auvsim.cable_frame import CableFrame
from auvsim.config import DisplacementConfig, MapperConfig, load_config
from auvsim.errors import ConfigError
from auvsim.mapping import CableMapper, catenary_envelope, envelope_from_config, plot_posterior
from auvsim.routes import PriorMap, make_prior, reference_route
from auvsim.testing.synthetic import tracking_stream, truth_normal_at
from auvsim.types import CableObservation, NavEstimate

# These tests check the mapper with every switch on (the improved planner's mapper); the switches
# themselves are tested at the end.
IMPROVED_MAPPER: MapperConfig = load_config(None, ["planner.kind=improved"]).mapper


def _cfg(**overrides) -> MapperConfig:
    return dataclasses.replace(IMPROVED_MAPPER, **overrides)


def _straight_prior(length_m: float = 60.0, sigma_m: float = 5.0) -> PriorMap:
    x = np.arange(0.0, length_m + 1e-9, 1.0)
    pts = np.column_stack([x, np.zeros_like(x)])
    return PriorMap(pts, np.full(len(x), sigma_m), CableFrame.from_points(pts), "high", 0.0, 3 * sigma_m)


def _nav(x: float, y: float, dist: float = 0.0, sigma: float = 0.05) -> NavEstimate:
    return NavEstimate(
        t_s=dist,
        position_enu_m=np.array([x, y, -100.0]),
        rpy_rad=np.zeros(3),
        velocity_body_mps=np.zeros(3),
        altitude_m=2.0,
        depth_m=98.0,
        position_cov_m2=sigma**2 * np.eye(2),
        distance_travelled_m=dist,
    )


def _obs(points: np.ndarray, nav: NavEstimate, det_sigma: float = 0.05) -> CableObservation:
    pts = np.asarray(points, float).reshape(-1, 2)
    return CableObservation(
        t_s=nav.t_s,
        points_enu_m=pts,
        detection_cov_m2=np.repeat((det_sigma**2 * np.eye(2))[None], len(pts), axis=0),
        nav_cov_m2=nav.position_cov_m2,
    )


def _station_normal(mapper: CableMapper, x: float) -> int:
    return int(np.argmin(np.abs(mapper.along_m - mapper.frame.to_cable(np.array([x, 0.0]))[0])))


def test_fig3_five_observations_move_whole_path_and_nodes_still_shift():
    prior = _straight_prior()
    m = CableMapper(prior, _cfg())
    side = 6.0
    for k, x in enumerate([10.0, 12.0, 14.0, 16.0, 18.0]):
        nav = _nav(x, side, dist=2.0 * k)
        # Observed cable bends slightly: individual node shifts on top of the common offset.
        m.add_observation(_obs([[x, side + 0.1 * k]], nav), nav)
    post = m.update(_nav(18.0, side, 8.0))
    mean = post.world_mean_m
    # The whole path moves to the positive normal, far from the observations too.
    assert np.all(mean > 0.5 * side)
    far = mean[_station_normal(m, 55.0)]
    assert far > 0.8 * side
    # Individual nodes shift: the observed stretch follows the observed bend.
    i10, i18 = _station_normal(m, 10.0), _station_normal(m, 18.0)
    assert mean[i18] - mean[i10] == pytest.approx(0.4, abs=0.1)


def test_fig4_one_observation_pulls_posterior_and_sigma_follows_envelope():
    prior = _straight_prior(length_m=100.0, sigma_m=5.0)
    cfg = _cfg()
    m = CableMapper(prior, cfg)
    truth_y = 4.0
    nav = _nav(50.0, truth_y, dist=0.0)
    m.add_observation(_obs([[50.0, truth_y]], nav), nav)
    post = m.update(nav)
    j = _station_normal(m, 50.0)
    assert post.world_mean_m[j] == pytest.approx(truth_y, abs=0.1)
    assert post.normal_sigma_m[j] < 0.1 * prior.sigma_m[0]
    d = np.abs(post.along_m - post.along_m[j])
    right = post.normal_sigma_m[j:]
    assert np.all(np.diff(right) >= -1e-9), "sigma grows with distance from the observation"
    env = envelope_from_config(d, cfg) / 3.0
    assert np.all(post.normal_sigma_m <= np.sqrt(post.normal_sigma_m[j] ** 2 + env**2) + 1e-9)
    assert np.all(post.normal_sigma_m <= prior.sigma_m[0] + 1e-9)
    # Saturation: far away the sigma stops growing at the prior level (survey offset learnt).
    assert post.normal_sigma_m[-1] == pytest.approx(post.normal_sigma_m[-5], rel=1e-3)
    assert post.normal_sigma_m[-1] > 10 * post.normal_sigma_m[j]


def test_fig4_without_shared_offset_saturates_exactly_at_prior():
    prior = _straight_prior(length_m=100.0, sigma_m=2.0)
    m = CableMapper(prior, _cfg(shared_offset_frac=0.0))
    nav = _nav(50.0, 1.0)
    m.add_observation(_obs([[50.0, 1.0]], nav), nav)
    post = m.update(nav)
    assert post.normal_sigma_m[0] == pytest.approx(2.0, rel=1e-6)
    assert post.normal_sigma_m[50] < 0.2


def test_catenary_envelope_shape_and_parameters():
    d = np.linspace(0.0, 500.0, 501)
    e = catenary_envelope(d, 8.0, 0.6, 2000.0, 15.0, saturation_m=50.0)
    assert e[0] == 0.0 and np.all(np.diff(e) >= 0) and e.max() == pytest.approx(50.0)
    # More tension: a stiffer cable wanders less; more friction lets it hold tighter curves.
    no_psi = catenary_envelope(100.0, 8.0, 0.6, 2000.0, 0.0)
    assert catenary_envelope(100.0, 8.0, 0.6, 8000.0, 0.0) < no_psi < catenary_envelope(100.0, 8.0, 1.2, 2000.0, 0.0)
    a = 2000.0 / (0.6 * 8.0)
    assert no_psi == pytest.approx(a * (np.cosh(100.0 / a) - 1.0))
    assert catenary_envelope(1.0, lay_tension_n=0.0, saturation_m=7.0) == 7.0


def _burst_run(loss: str, burst: bool, gate: float = 0.0) -> np.ndarray:
    prior = _straight_prior(length_m=60.0, sigma_m=5.0)
    m = CableMapper(prior, _cfg(robust_loss=loss, gate_sigma=gate))
    dist = 0.0
    for k, x in enumerate(np.arange(5.0, 40.0, 0.5)):
        nav = _nav(x, 0.3, dist)
        false = 20.0 <= x < 25.0
        if false and burst:  # the detector locks onto something 8 m off the cable for 10 frames
            m.add_observation(_obs([[x - 0.4, 8.3], [x, 8.3], [x + 0.4, 8.3]], nav), nav)
        elif not false:
            m.add_observation(_obs([[x - 0.4, 0.3], [x, 0.3], [x + 0.4, 0.3]], nav), nav)
        if k % 4 == 3:
            m.update(nav)
        dist += 0.5
    return m.update(nav).world_mean_m


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_false_detection_burst_moves_posterior_less_than_tolerance(loss):
    """10 frames of 3 false points 8 m off the tracked cable move no node by more than 0.25 m."""
    moved = np.abs(_burst_run(loss, True, 5.0) - _burst_run(loss, False, 5.0))
    assert np.max(moved) < 0.25
    # Without a robust loss the same burst drags the map by metres: the test can fail.
    assert np.max(np.abs(_burst_run("none", True) - _burst_run("none", False))) > 1.0


def _trial(path: int, seed: int, checkpoints: int = 4, cfg: MapperConfig | None = None):
    route = reference_route(path, seed)
    prior = make_prior(route, DisplacementConfig(level="high", trial=seed), seed)
    m = CableMapper(prior, cfg or _cfg())
    frames = tracking_stream(route, np.random.default_rng(seed), speed_mps=1.0)
    tn = truth_normal_at(route, prior.frame, m.along_m)
    # Stations past the ends of the true cable (the prior is rotated and displaced, so its stations
    # overhang the cable's along extent by metres on deep routes) have no truth to contain.
    t_along = prior.frame.to_cable(route.points_enu_m[:, :2])[:, 0]
    has_truth = (m.along_m >= t_along.min()) & (m.along_m <= t_along.max())
    rms = [float(np.sqrt(np.mean((tn - m.posterior().normal_mean_m)[has_truth] ** 2)))]
    marks = set(np.linspace(0, len(frames) - 1, checkpoints + 1).astype(int)[1:])
    inside, inside_rel = [], []
    for k, f in enumerate(frames):
        if f.observation is not None:
            m.add_observation(f.observation, f.nav)
        if k % 5 == 4 or k in marks:
            post = m.update(f.nav)
        if k in marks:
            e = f.nav_error_enu_m
            seen_frame = CableFrame(
                (prior.frame.origin_xy_m[0] - e[0], prior.frame.origin_xy_m[1] - e[1]), prior.frame.bearing_rad
            )
            seen = truth_normal_at(route, seen_frame, m.along_m)
            rms.append(float(np.sqrt(np.mean((tn - post.world_mean_m)[has_truth] ** 2))))
            inside.append((np.abs(tn - post.world_mean_m) <= 3 * post.normal_sigma_m)[has_truth])
            inside_rel.append((np.abs(seen - post.normal_mean_m) <= 3 * post.relative_sigma_m)[has_truth])
    return np.array(rms), np.concatenate(inside), np.concatenate(inside_rel)


def test_consistency_over_50_seeded_trials_shallow_route():
    rms, ins, ins_rel = zip(*[_trial(4, seed) for seed in range(50)], strict=True)
    rms = np.array(rms)
    assert np.mean(np.concatenate(ins)) >= 0.99
    assert np.mean(np.concatenate(ins_rel)) >= 0.99
    # RMS lateral error falls as observations accumulate (median over trials): the first quarter of
    # the stream removes the survey offset; later the absolute error is floored by navigation drift,
    # which grows with distance, so it may not fall further but must not grow back.
    med = np.median(rms, axis=0)
    assert med[1] < 0.2 * med[0]
    assert np.all(med[2:] <= 1.15 * med[1])


def test_consistency_over_50_seeded_trials_deep_route():
    """Path 1: 77.5 m prior uncertainty, meander slopes up to +-0.5, two buried sections.

    The prior is displaced by 70 m, which at its small rotation also shifts it metres along the
    cable: its local direction then disagrees with the meandering cable by 20-40 deg, and the
    bound between and beyond observed stretches must widen to match (heading_from_data).
    """
    rms, ins, ins_rel = zip(*[_trial(1, seed) for seed in range(50)], strict=True)
    assert np.mean(np.concatenate(ins)) >= 0.99
    assert np.mean(np.concatenate(ins_rel)) >= 0.99
    med = np.median(np.array(rms), axis=0)
    assert med[1] < 0.05 * med[0]  # the 70 m survey offset is gone after the first quarter
    assert np.all(np.diff(med[1:]) < 0)  # and the error keeps falling as the route is mapped


def test_deep_route_without_heading_from_data_is_overconfident():
    """The same trials with the configured 15 deg heading term alone: gaps and ends fall outside."""
    ins = [_trial(1, seed, cfg=_cfg(heading_from_data=False))[1] for seed in range(50)]
    assert np.mean(np.concatenate(ins)) < 0.98


def test_batch_resolve_agrees_with_isam2_and_snapshot_is_json():
    route = reference_route(4, 1)
    prior = make_prior(route, DisplacementConfig(level="high"), 1)
    m = CableMapper(prior, _cfg(robust_loss="none"))
    frames = tracking_stream(route, np.random.default_rng(1), speed_mps=1.0, end_arc_m=60.0)
    for k, f in enumerate(frames):
        if f.observation is not None:
            m.add_observation(f.observation, f.nav)
        if k % 3 == 2:
            m.update(f.nav)
    post = m.update(frames[-1].nav)
    batch, _ = m.batch_solve()
    assert np.max(np.abs(batch - post.world_mean_m)) < 0.02
    snap = json.loads(json.dumps(m.snapshot()))
    assert len(snap["normal_sigma_m"]) == m.n_nodes and snap["n_observations"] == len(m.observations)


def test_frames_sharing_a_pose_give_the_same_map_as_a_pose_per_frame():
    """One graph pose per metre of travel (frames in between share it) changes the map by millimetres."""
    route = reference_route(1, 4)
    prior = make_prior(route, DisplacementConfig(level="high", trial=4), 4)
    frames = tracking_stream(route, np.random.default_rng(4), speed_mps=0.25, end_arc_m=40.0)
    posts, poses = [], []
    for spacing in (0.0, 1.0):
        m = CableMapper(prior, _cfg(pose_spacing_m=spacing))
        for f in frames:
            if f.observation is not None:
                m.add_observation(f.observation, f.nav)
            post = m.update(f.nav)
        posts.append(post)
        poses.append(m.n_poses)
    assert poses[1] < poses[0] / 3
    seen = posts[0].normal_sigma_m < 1.0
    assert np.max(np.abs(posts[0].normal_mean_m - posts[1].normal_mean_m)[seen]) < 0.03
    assert np.allclose(posts[0].relative_sigma_m[seen], posts[1].relative_sigma_m[seen], rtol=0.1)


def test_update_without_observations_only_grows_the_relative_bound():
    prior = _straight_prior(length_m=60.0, sigma_m=5.0)
    m = CableMapper(prior, _cfg())
    for k, x in enumerate(np.arange(10.0, 20.0, 1.0)):
        nav = _nav(x, 0.5, float(k))
        m.add_observation(_obs([[x, 0.5]], nav), nav)
    first = m.update(_nav(20.0, 0.5, 10.0))
    n_factors = m.isam.getFactorsUnsafe().size()
    later = m.update(_nav(60.0, 0.5, 50.0, sigma=0.3))
    assert m.last_info.new_factors == 0 and m.isam.getFactorsUnsafe().size() == n_factors
    assert np.array_equal(later.world_mean_m, first.world_mean_m)
    assert np.array_equal(later.normal_sigma_m, first.normal_sigma_m)
    j = _station_normal(m, 15.0)
    assert later.relative_sigma_m[j] > first.relative_sigma_m[j]


def test_relative_bound_is_drift_since_observation_not_absolute():
    """Freshly observed cable is bounded by the drift since, far tighter than the dive's absolute covariance."""
    prior = _straight_prior(length_m=60.0, sigma_m=10.0)
    m = CableMapper(prior, _cfg())
    big = 3.0  # absolute navigation 1-sigma after a long dive
    for k, x in enumerate(np.arange(10.0, 30.0, 1.0)):
        nav = _nav(x, 0.0, 600.0 + k, sigma=big)
        m.add_observation(_obs([[x, 0.0]], nav), nav)
    now = _nav(30.0, 0.0, 620.0, sigma=big)
    post = m.update(now)
    j = _station_normal(m, 29.0)
    assert post.relative_sigma_m[j] < 0.2 * big
    assert post.normal_sigma_m[j] > 0.5 * big
    later = m.update(_nav(30.0, 0.0, 820.0, sigma=big))
    assert later.relative_sigma_m[j] > post.relative_sigma_m[j]


def test_bad_spacing_is_a_config_error_and_plot_is_written(tmp_path):
    prior = _straight_prior(length_m=10.0)
    with pytest.raises(ConfigError, match="node_spacing_m"):
        CableMapper(prior, _cfg(node_spacing_m=8.0))
    m = CableMapper(prior, _cfg())
    nav = _nav(5.0, 1.0)
    o = _obs([[5.0, 1.0]], nav)
    m.add_observation(o, nav)
    out = plot_posterior(tmp_path / "post.png", prior, m.update(nav), [o], truth_xy_enu=prior.points_enu_m)
    assert out.stat().st_size > 5000


# --- the switches (behaviours the paper does not state): paper defaults off, each changes behaviour ---


def test_paper_mapper_defaults_are_off_and_improved_turns_them_on():
    paper = MapperConfig()
    assert paper.shared_offset_frac == 0.0 and paper.gate_sigma == 0.0
    assert not (paper.heading_from_data or paper.vehicle_relative_map)
    assert not paper.drift_rate_variable and paper.correlated_prior  # the reading Figs. 3-4 need
    assert IMPROVED_MAPPER.shared_offset_frac > 0 and IMPROVED_MAPPER.gate_sigma > 0
    assert IMPROVED_MAPPER.heading_from_data and IMPROVED_MAPPER.vehicle_relative_map
    assert IMPROVED_MAPPER.drift_rate_variable and IMPROVED_MAPPER.correlated_prior
    assert paper.prior_error_model == IMPROVED_MAPPER.prior_error_model == "prior_map"


def _observed_stretch(cfg: MapperConfig, big: float = 3.0):
    prior = _straight_prior(length_m=60.0, sigma_m=10.0)
    m = CableMapper(prior, cfg)
    for k, x in enumerate(np.arange(10.0, 30.0, 1.0)):
        nav = _nav(x, 0.0, 600.0 + k, sigma=big)
        m.add_observation(_obs([[x, 0.0]], nav), nav)
    return m, m.update(_nav(30.0, 0.0, 620.0, sigma=big))


def test_vehicle_relative_map_off_gives_the_maps_absolute_mean_and_bound():
    m_off, off = _observed_stretch(_cfg(vehicle_relative_map=False))
    _, on = _observed_stretch(_cfg(vehicle_relative_map=True))
    j = _station_normal(m_off, 29.0)
    np.testing.assert_array_equal(off.relative_sigma_m, off.normal_sigma_m)
    np.testing.assert_array_equal(off.normal_mean_m, off.world_mean_m)
    # The paper's bound carries the dive's navigation error; the vehicle-relative one does not.
    assert off.bound_3sigma_m[j] > 0.5 * 3 * 3.0
    assert on.bound_3sigma_m[j] < 0.2 * off.bound_3sigma_m[j]


def test_drift_rate_variable_learns_a_drift_only_when_on():
    route = reference_route(4, 0, 1.5, 0.1)
    rng_seed = 3
    means = {}
    for flag in (False, True):
        prior = make_prior(route, DisplacementConfig(level="low", trial=0), seed=0)
        m = CableMapper(prior, _cfg(drift_rate_variable=flag))
        frames = tracking_stream(route, np.random.default_rng(rng_seed), drift_frac=0.02, end_arc_m=60.0)
        for f in frames:
            if f.observation is not None:
                m.add_observation(f.observation, f.nav)
        post = m.update(frames[-1].nav)
        means[flag] = post.normal_mean_m
        rate = np.linalg.norm(m._drift_rate)
        assert (rate > 1e-4) if flag else (rate == 0.0)
    assert np.max(np.abs(means[True] - means[False])) > 1e-3


def test_correlated_prior_switch_changes_how_far_one_observation_moves_the_map():
    far = {}
    for flag in (False, True):
        prior = _straight_prior(length_m=200.0, sigma_m=5.0)
        m = CableMapper(prior, _cfg(shared_offset_frac=0.0, correlated_prior=flag, prior_correlation_m=20.0))
        nav = _nav(10.0, 4.0)
        m.add_observation(_obs([[10.0, 4.0]], nav), nav)
        post = m.update(nav)
        assert post.world_mean_m[_station_normal(m, 10.0)] == pytest.approx(4.0, abs=0.2)
        far[flag] = post.world_mean_m[_station_normal(m, 130.0)]
    # Off: independent node priors joined by catenary edges over one spacing carry the shift ~55 m
    # (sqrt of the edge-to-node precision ratio); on: the 20 m correlation length lets it fade sooner.
    assert far[False] > 0.2
    assert abs(far[True]) < 0.1 * far[False]


def _band_fracs(path: int, seed: int, cfg: MapperConfig, prior_model: str = "as_laid") -> list[float]:
    """truth_in_band_frac (metrics.fraction_in_band) at a third, two thirds and the end of a tracking stream."""
    from auvsim.metrics import fraction_in_band

    route = reference_route(path, seed)
    prior = make_prior(route, DisplacementConfig(level="high", trial=seed, prior_model=prior_model), seed)
    m = CableMapper(prior, cfg)
    frames = tracking_stream(route, np.random.default_rng(seed), speed_mps=1.0)
    truth_an = prior.frame.to_cable(route.points_enu_m[:, :2])
    marks = {len(frames) // 3, 2 * len(frames) // 3, len(frames) - 1}
    out = []
    for k, f in enumerate(frames):
        if f.observation is not None:
            m.add_observation(f.observation, f.nav)
        if k % 5 == 4 or k in marks:
            post = m.update(f.nav)
        if k in marks:
            out.append(fraction_in_band(truth_an, post.along_m, post.world_mean_m, post.normal_sigma_m, 3.0))
    return out


@pytest.mark.parametrize("path", [4, 5])
def test_posterior_band_holds_the_true_cable_with_the_as_laid_prior(path):
    """Shallow as-laid priors miss 1-1.3 m RMS of meander; the stated prior error must reach the band.

    With the error split from the config (95 % shared offset, 100 m correlation) the same streams
    leave a quarter to a third of the cable outside the 3-sigma band between and beyond observed
    stretches: the test fails on an over-confident band.
    """
    fracs = np.array([_band_fracs(path, seed, _cfg()) for seed in range(6)])
    assert fracs.mean() >= 0.97
    assert fracs.min() >= 0.9
    old = np.array([_band_fracs(path, seed, _cfg(prior_error_model="config")) for seed in range(6)])
    assert old.mean() < 0.9


def test_prior_map_error_model_takes_the_priors_stated_sigma_and_correlation():
    route = reference_route(4, 0)
    prior = make_prior(route, DisplacementConfig(prior_model="as_laid"), 0)
    m = CableMapper(prior, _cfg())
    assert m.shared_sigma_m == pytest.approx(prior.offset_sigma_m)
    assert np.allclose(np.sqrt(m.local_var_m2), prior.local_sigma_m[0])
    assert m.prior_correlation_m == pytest.approx(prior.correlation_m)
    assert np.allclose(m.prior_sigma_m, prior.sigma_m[0])
    old = CableMapper(prior, _cfg(prior_error_model="config"))
    assert old.prior_correlation_m == IMPROVED_MAPPER.prior_correlation_m
    assert old.shared_sigma_m == pytest.approx(np.sqrt(IMPROVED_MAPPER.shared_offset_frac) * prior.sigma_m[0])
    # A prior that states nothing (older callers, user files) falls back to the config split.
    bare = _straight_prior()
    assert CableMapper(bare, _cfg()).prior_correlation_m == IMPROVED_MAPPER.prior_correlation_m


@pytest.mark.parametrize("value", ["stated", "prior-map"])
def test_bad_prior_error_model_is_one_line_exit_2(auvsim_cli, value):
    rc, err = auvsim_cli(["run", "--set", f"mapper.prior_error_model={value}"])
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1
    assert "mapper.prior_error_model" in lines[0] and "prior_map" in lines[0] and "Traceback" not in err


@pytest.mark.parametrize("model", ["prior_map", "config"])
def test_literal_independent_node_priors_build_and_take_an_observation(model):
    """correlated_prior off (the paper's graph read literally) must not crash GTSAM with a shared offset."""
    from auvsim.config import DisplacementConfig
    from auvsim.routes import make_prior, reference_route

    route = reference_route(1, 0)
    prior = make_prior(route, DisplacementConfig(level="high"), 0)
    cfg = dataclasses.replace(
        IMPROVED_MAPPER, correlated_prior=False, prior_error_model=model, shared_offset_frac=0.95, gate_sigma=0.0
    )
    m = CableMapper(prior, cfg)
    assert m.shared_sigma_m == 0.0
    frames = tracking_stream(route, np.random.default_rng(0), speed_mps=0.25, points_per_frame=4)
    seen = [f for f in frames if f.observation is not None][:40]
    for f in seen:
        m.add_observation(f.observation, f.nav)
        post = m.update(f.nav)
    assert np.all(np.isfinite(post.normal_mean_m)) and m.last_info is not None
