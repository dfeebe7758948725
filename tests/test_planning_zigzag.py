"""Planner: eqs. 1-2 bearings, alternating legs to the opposite bound, return waypoint, tracking."""

import numpy as np
import pytest

from auvsim.cable_frame import CableFrame
from auvsim.config import PlannerConfig, load_config
from auvsim.planning.zigzag import (
    BACKTRACK,
    RETURN,
    SEARCH,
    TRACK,
    full_angle_bound_m,
    make_planner,
    search_angle_rad,
)
from auvsim.routes import PriorMap
from auvsim.types import CableObservation, Detection, NavEstimate, Posterior

FRAME = CableFrame((10.0, -5.0), np.radians(30.0))


def _nav(a, n, t=0.0):
    xy = FRAME.to_world(np.array([a, n]))
    return NavEstimate(t, np.array([xy[0], xy[1], 1.5]), np.zeros(3), np.zeros(3), 1.5, 10.0, np.eye(2) * 0.01)


def _prior(offset_m=0.0, u_m=6.0, slope=0.0):
    """A straight prior map over a = -50..50 in FRAME, `offset_m` from the posteriors below."""
    a = np.arange(-50.0, 51.0, 1.0)
    pts = FRAME.to_world(np.column_stack([a, slope * a + offset_m]))
    return PriorMap(pts, np.full(len(a), u_m / 3), FRAME, "high", offset_m, u_m)


def _posterior(slope=0.0, bound=6.0):
    a = np.arange(-50.0, 51.0, 1.0)
    sigma = np.full_like(a, bound / 3)
    return Posterior(a, slope * a, sigma, sigma)


def _heading_cable(cmd):
    an = FRAME.to_cable(np.vstack([cmd.start_xy_enu_m, cmd.end_xy_enu_m]))
    d = an[1] - an[0]
    return np.arctan2(d[1], d[0]), an


def test_delta_alpha_scales_linearly_then_caps():
    cfg = PlannerConfig(max_search_angle_deg=70, min_search_angle_deg=0, full_angle_bound_m=2.0)
    assert np.degrees(search_angle_rad(1.0, cfg, 2.0)) == pytest.approx(35.0)
    assert np.degrees(search_angle_rad(2.0, cfg, 2.0)) == pytest.approx(70.0)
    assert np.degrees(search_angle_rad(50.0, cfg, 2.0)) == pytest.approx(70.0)


def test_paper_default_delta_alpha_is_max_times_bound_over_u_with_no_floor():
    cfg = PlannerConfig()
    assert cfg.kind == "paper" and cfg.min_search_angle_deg == 0.0 and cfg.full_angle_bound_m == 0.0
    assert not cfg.leg_steepening and cfg.leg_reach_factor == 0.0 and cfg.return_target == "nearest_prior"
    assert cfg.reverse_search  # kept on: the paper's method cannot finish some routes without it
    u = 77.5
    scale = full_angle_bound_m(cfg, u)
    assert scale == pytest.approx(u)  # auto = the route's initial uncertainty U
    assert full_angle_bound_m(PlannerConfig(full_angle_u_frac=0.5), u) == pytest.approx(u / 2)
    assert full_angle_bound_m(PlannerConfig(full_angle_bound_m=2.0), u) == pytest.approx(2.0)
    for bound in (0.05, 0.3, 10.0, 40.0, 77.0):
        assert np.degrees(search_angle_rad(bound, cfg, scale)) == pytest.approx(70.0 * bound / u)
    assert np.degrees(search_angle_rad(200.0, cfg, scale)) == pytest.approx(70.0)
    # The floor is a switch: with it, a tiny bound still gives the floor angle.
    assert np.degrees(search_angle_rad(0.05, PlannerConfig(min_search_angle_deg=10.0), scale)) == pytest.approx(10.0)


def test_auto_scale_resolves_to_the_routes_u_in_the_planner():
    post = _posterior(bound=3.0)
    for u_m in (6.0, 12.0):
        planner = make_planner(PlannerConfig(), _prior(u_m=u_m), -50.0, 50.0)
        assert planner.scale_m == pytest.approx(u_m)
        heading, _ = _heading_cable(planner.step(_nav(-40.0, 1.0), post, None))
        assert abs(np.degrees(heading)) == pytest.approx(70.0 * 3.0 / u_m, abs=0.3)


@pytest.mark.parametrize("slope", [0.0, 0.2])
def test_bearings_follow_eqs_1_2_and_alternate(slope):
    cfg = PlannerConfig(max_search_angle_deg=70, full_angle_bound_m=2.0)
    post = _posterior(slope=slope, bound=6.0)
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    # Vehicle above the mean: sign negative, alpha = -70 deg + cable bearing.
    cmd = planner.step(_nav(-40.0, slope * -40.0 + 2.0), post, None)
    heading, an = _heading_cable(cmd)
    assert cmd.mode == SEARCH
    assert np.degrees(heading) == pytest.approx(-70.0 + np.degrees(np.arctan(slope)), abs=0.5)
    # The leg ends on the opposite (lower) 3-sigma boundary.
    end_a, end_n = an[1]
    assert end_n == pytest.approx(slope * end_a - 6.0, abs=0.15)
    # Arriving there, the next leg heads up: sign positive.
    cmd2 = planner.step(_nav(end_a, end_n), post, None)
    heading2, an2 = _heading_cable(cmd2)
    assert np.degrees(heading2) == pytest.approx(70.0 + np.degrees(np.arctan(slope)), abs=0.5)
    assert an2[1][1] == pytest.approx(slope * an2[1][0] + 6.0, abs=0.15)


def test_leg_is_kept_until_boundary_is_reached():
    planner = make_planner(PlannerConfig(), _prior(), -50.0, 50.0)
    post = _posterior()
    cmd = planner.step(_nav(-40.0, 1.0), post, None)
    again = planner.step(_nav(-39.5, -0.5), post, None)
    np.testing.assert_allclose(cmd.end_xy_enu_m, again.end_xy_enu_m)


def test_outside_bounds_is_sent_to_the_nearest_prior_point_then_zigzags_again():
    # The prior lies 15 m above the posterior mean; the vehicle is outside the 6 m bound, above it.
    cfg = PlannerConfig()
    planner = make_planner(cfg, _prior(offset_m=15.0), -50.0, 50.0)
    post = _posterior(bound=6.0)
    cmd = planner.step(_nav(-10.0, 20.0), post, None)
    assert cmd.mode == RETURN
    start, end = FRAME.to_cable(np.vstack([cmd.start_xy_enu_m, cmd.end_xy_enu_m]))
    np.testing.assert_allclose(start, [-10.0, 15.0], atol=1e-9)  # the nearest prior point
    np.testing.assert_allclose(end, [-10.0 + cfg.track_lookahead_m, 15.0], atol=1e-9)  # then on along it
    # Back inside the bound: the zig-zag continues.
    assert planner.step(_nav(-8.0, 2.0), post, None).mode == SEARCH


@pytest.mark.parametrize(
    ("target", "expected"),
    [("nearest_posterior", [-10.0, 0.0]), ("posterior_ahead", [-10.0, 0.0])],
)
def test_return_target_switch_sends_to_the_posterior_instead(target, expected):
    planner = make_planner(PlannerConfig(return_target=target), _prior(offset_m=15.0), -50.0, 50.0)
    cmd = planner.step(_nav(-10.0, 20.0), _posterior(bound=6.0), None)
    assert cmd.mode == RETURN
    an = FRAME.to_cable(np.vstack([cmd.start_xy_enu_m, cmd.end_xy_enu_m]))
    point = an[1] if target == "posterior_ahead" else an[0]
    np.testing.assert_allclose(point, expected, atol=1e-9)


def test_posterior_ahead_never_targets_a_point_behind():
    # A posterior that comes closest to the vehicle behind it: nearest_posterior goes back, ahead does not.
    a = np.arange(-50.0, 51.0, 1.0)
    mean = np.where(a < -10.0, 15.0, 0.0)
    post = Posterior(a, mean, np.full_like(a, 1.0), np.full_like(a, 1.0))
    targets = {}
    for target in ("nearest_posterior", "posterior_ahead"):
        planner = make_planner(PlannerConfig(return_target=target), _prior(), -50.0, 50.0)
        cmd = planner.step(_nav(-9.0, 14.0), post, None)
        an = FRAME.to_cable(np.vstack([cmd.start_xy_enu_m, cmd.end_xy_enu_m]))
        targets[target] = an[1] if target == "posterior_ahead" else an[0]
    assert targets["nearest_posterior"][0] < -9.0
    assert targets["posterior_ahead"][0] >= -9.0


def _detection(a0, n0, bearing=0.0):
    pts = np.array([[a0 - 0.5, n0 - 0.5 * np.tan(bearing)], [a0 + 0.5, n0 + 0.5 * np.tan(bearing)]])
    obs = CableObservation(0.0, FRAME.to_world(pts), np.tile(np.eye(2) * 1e-3, (2, 1, 1)), np.eye(2) * 1e-3)
    return Detection(obs)


def test_tracking_follows_detected_line_ahead_then_hands_over_to_search():
    cfg = PlannerConfig(track_hold_frames=2)
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    post = _posterior()
    cmd = planner.step(_nav(0.0, 0.3), post, _detection(0.2, 0.0, np.radians(10)))
    heading, an = _heading_cable(cmd)
    assert cmd.mode == TRACK
    assert np.degrees(heading) == pytest.approx(10.0, abs=1e-6)
    assert an[1][0] > an[0][0]  # ahead in +along
    for _ in range(2):
        assert planner.step(_nav(0.5, 0.3), post, None).mode == TRACK
    assert planner.step(_nav(0.8, 0.3), post, None).mode == SEARCH


def test_mission_ends_at_far_end():
    planner = make_planner(PlannerConfig(end_margin_m=2.0), _prior(), -50.0, 50.0)
    planner.step(_nav(40.0, 0.0), _posterior(), _detection(40.0, 0.0))
    cmd = planner.step(_nav(52.5, 0.0), _posterior(), None)
    assert cmd.done and cmd.end_status == "reached_end"


def test_never_found_ends_at_far_end_without_reverse_search():
    planner = make_planner(PlannerConfig(end_margin_m=2.0, reverse_search=False), _prior(), -50.0, 50.0)
    cmd = planner.step(_nav(52.5, 1.0), _posterior(bound=6.0), None)
    assert cmd.done and cmd.end_status == "cable_not_found"


def test_reverse_search_does_not_end_a_mission_that_starts_behind_the_start():
    planner = make_planner(PlannerConfig(end_margin_m=2.0, reverse_search=True), _prior(), -50.0, 50.0)
    cmd = planner.step(_nav(-52.5, 1.0), _posterior(bound=6.0), None)
    heading, _ = _heading_cable(cmd)
    assert not cmd.done and cmd.mode == SEARCH and np.cos(heading) > 0


def test_never_found_searches_back_then_gives_up():
    planner = make_planner(PlannerConfig(end_margin_m=2.0, reverse_search=True), _prior(), -50.0, 50.0)
    post = _posterior(bound=6.0)
    cmd = planner.step(_nav(52.5, 1.0), post, None)
    heading, _ = _heading_cable(cmd)
    assert cmd.mode == SEARCH and not cmd.done and np.cos(heading) < 0
    cmd = planner.step(_nav(-52.5, 1.0), post, None)
    assert cmd.done and cmd.end_status == "cable_not_found"


def _widening_posterior():
    a = np.arange(-50.0, 51.0, 1.0)
    bound = 0.3 + 0.3 * np.abs(a + 40.0)  # grows 0.3 m per m away from an observation at a = -40
    return a, bound, Posterior(a, np.zeros_like(a), bound / 3, bound / 3)


def test_leg_steepens_until_it_can_reach_a_widening_bound():
    cfg = PlannerConfig(min_search_angle_deg=10, full_angle_bound_m=20.0, leg_steepening=True, leg_reach_factor=3)
    a, bound, post = _widening_posterior()
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    cmd = planner.step(_nav(-40.0, 0.1), post, None)
    heading, an = _heading_cable(cmd)
    # A 10 deg leg (slope 0.18) could never catch a boundary receding at 0.3 m/m: it must be steeper,
    # by whole steps, forward, and no steeper than the cap.
    assert abs(np.tan(heading)) > 0.3
    assert an[1][0] > an[0][0] and abs(np.degrees(heading)) <= 70.0 + 1e-6
    assert (abs(np.degrees(heading)) - 10.0) % 5.0 == pytest.approx(0.0, abs=1e-6)
    assert an[1][1] == pytest.approx(-np.interp(an[1][0], a, bound), abs=0.2)


def test_without_steepening_a_shallow_leg_keeps_its_angle_and_runs_to_the_routes_end():
    cfg = PlannerConfig(min_search_angle_deg=10, full_angle_bound_m=20.0)
    _, _, post = _widening_posterior()
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    heading, an = _heading_cable(planner.step(_nav(-40.0, 0.1), post, None))
    assert abs(np.degrees(heading)) == pytest.approx(10.0, abs=1e-6)
    assert an[1][0] >= 50.0 + cfg.end_margin_m - 0.2  # no reach cap: on to the far end


def test_leg_reach_factor_caps_a_leg_that_cannot_reach_the_boundary():
    cfg = PlannerConfig(min_search_angle_deg=10, full_angle_bound_m=20.0, leg_reach_factor=3)
    _, _, post = _widening_posterior()
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    heading, an = _heading_cable(planner.step(_nav(-40.0, 0.1), post, None))
    length = float(np.linalg.norm(an[1] - an[0]))
    b = 0.3
    assert abs(np.degrees(heading)) == pytest.approx(10.0, abs=1e-6)
    assert length == pytest.approx(3 * (2 * b + 1.0) / np.sin(np.radians(70.0)), abs=0.15)


def test_improved_backtracks_after_refind_past_frontier():
    cfg = load_config(None, ["planner.kind=improved", "planner.backtrack_min_gap_m=1.5"]).planner
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    post = _posterior(bound=3.0)
    planner.step(_nav(0.0, 0.0), post, _detection(0.0, 0.0))
    for k in range(4):
        planner.step(_nav(1.0 + k, 0.0), post, None)
    cmd = planner.step(_nav(12.0, 0.5), post, _detection(12.0, 0.0))
    heading, _an = _heading_cable(cmd)
    assert cmd.mode == BACKTRACK
    assert np.cos(heading) < 0  # heading back towards the frontier
    # Still seeing cable while going back: keep backtracking until past the frontier or lost.
    assert planner.step(_nav(8.0, 0.0), post, _detection(8.0, 0.0)).mode == BACKTRACK


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("planner.return_target=prior", "planner.return_target = 'prior': expected one of nearest_prior"),
        ("planner.full_angle_u_frac=0", "planner.full_angle_u_frac = 0"),
        ("planner.leg_reach_factor=-1", "planner.leg_reach_factor = -1"),
        ("planner.leg_steepening=2", "planner.leg_steepening = 2: expected true or false"),
        ("mapper.vehicle_relative_map=yes", "mapper.vehicle_relative_map = 'yes': expected true or false"),
        ("mapper.correlated_prior=1", "mapper.correlated_prior = 1: expected true or false"),
        ("planner.backtrack_to_start=maybe", "planner.backtrack_to_start = 'maybe': expected true or false"),
        ("planner.tracker_fit_m=-1", "planner.tracker_fit_m = -1"),
        ("planner.tracker_fit_m=60", "planner.tracker_fit_m = 60"),
    ],
)
def test_bad_switch_values_exit_2_with_one_line_naming_the_field(auvsim_cli, override, fragment):
    rc, err = auvsim_cli(["routes", "--set", override])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in err


def test_kind_moves_defaults_but_explicit_values_win(tmp_path):
    improved = load_config(None, ["planner.kind=improved"])
    assert improved.planner.full_angle_bound_m == 2.0 and improved.planner.leg_steepening
    assert improved.mapper.vehicle_relative_map and improved.planner.return_target == "posterior_ahead"
    # An explicit value wins whatever the order of --set.
    cfg = load_config(None, ["planner.leg_steepening=false", "planner.kind=improved"])
    assert cfg.planner.kind == "improved" and not cfg.planner.leg_steepening and cfg.planner.reverse_search
    p = tmp_path / "c.toml"
    p.write_text('[mapper]\ngate_sigma = 0.0\n[planner]\nkind = "improved"\n')
    assert load_config(p).mapper.gate_sigma == 0.0 and load_config(p).mapper.heading_from_data
    # Back to the paper: the knobs still at the improved defaults return to the paper's.
    assert load_config(p, ["planner.kind=paper"]).planner == PlannerConfig()


def _improved(**overrides):
    # Tests of the gap behaviours start with the vehicle at the first detection: no trip back to the start.
    overrides.setdefault("backtrack_to_start", "false")
    sets = ["planner.kind=improved"] + [f"planner.{k}={v}" for k, v in overrides.items()]
    return load_config(None, sets).planner


def test_improved_backtrack_holds_then_heads_forward_along_the_mean():
    cfg = _improved(backtrack_min_gap_m=1.5, track_hold_frames=2)
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    post = _posterior(bound=3.0)
    planner.step(_nav(0.0, 0.0), post, _detection(0.0, 0.0))
    for k in range(4):
        planner.step(_nav(1.0 + k, 0.0), post, None)
    assert planner.step(_nav(12.0, 0.5), post, _detection(12.0, 0.0)).mode == BACKTRACK
    held = [planner.step(_nav(11.0 - k, 0.0), post, None) for k in range(2)]
    assert all(c.mode == BACKTRACK and c.info.get("holding") for c in held)
    resumed = planner.step(_nav(9.0, 0.0), post, None)
    heading, an = _heading_cable(resumed)
    assert resumed.mode == TRACK and resumed.info.get("resumed") and np.cos(heading) > 0.99
    np.testing.assert_allclose(an[0], [9.0, 0.0], atol=1e-9)


def test_improved_no_backtrack_when_refound_within_the_gap():
    planner = make_planner(_improved(backtrack_min_gap_m=5.0), _prior(), -50.0, 50.0)
    post = _posterior(bound=3.0)
    planner.step(_nav(10.0, 0.0), post, _detection(10.0, 0.0))
    for k in range(4):
        planner.step(_nav(11.0 + k, 0.0), post, None)
    assert planner.step(_nav(14.0, 0.5), post, _detection(14.0, 0.0)).mode == TRACK  # 4 m < 5 m past it


def test_improved_follows_the_centre_line_where_the_footprint_spans_the_band():
    planner = make_planner(_improved(), _prior(), -50.0, 50.0)
    cmd = planner.step(_nav(-40.0, 0.2), _posterior(bound=0.3), None)
    heading, an = _heading_cable(cmd)
    assert cmd.mode == SEARCH and cmd.info.get("weave") is False
    assert heading == pytest.approx(0.0, abs=1e-9) and an[0][1] == pytest.approx(0.0)
    # A wider band: a weave, not the centre line.
    cmd = make_planner(_improved(), _prior(), -50.0, 50.0).step(_nav(-40.0, 0.2), _posterior(bound=6.0), None)
    assert cmd.info.get("weave") is not False and abs(_heading_cable(cmd)[0]) > np.radians(30)


def test_improved_weave_centre_carries_the_frontier_slope_and_fades_into_the_mean():
    from auvsim.planning.zigzag import PosteriorView

    cfg = _improved(extrapolate_m=8.0)
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    post = _posterior(bound=6.0)
    planner.step(_nav(0.0, 1.0), post, _detection(0.0, 1.0, np.radians(10)))
    centre, width = planner._centre_and_width(PosteriorView(post), np.array([0.0, 1.0]))
    fa, fn = planner.frontier_an
    d = 4.0
    expected = (1 - d / 8.0) * (fn + np.tan(np.radians(10)) * d)  # the mean is 0 here
    assert float(centre(fa + d)) == pytest.approx(expected, abs=1e-6)
    assert float(centre(fa + 9.0)) == pytest.approx(0.0, abs=1e-9)
    assert float(width(fa + d)) == pytest.approx(6.0 / 3.0 * cfg.weave_sigma_factor)


def _start_trip(planner, post, a_first=20.0):
    """First detection at `a_first`, the cable seen while tracking back to a = -5, then buried to the start."""
    cmds = [planner.step(_nav(a_first, 0.0), post, _detection(a_first, 0.0))]
    for a in np.arange(a_first - 1.0, -5.0, -1.0):
        cmds.append(planner.step(_nav(a, 0.0), post, _detection(a, 0.0)))
    for a in np.arange(-5.0, -53.0, -1.0):
        cmds.append(planner.step(_nav(a, 0.0), post, None))
    return cmds


def test_improved_goes_back_to_the_start_after_the_first_detection_then_forward():
    planner = make_planner(_improved(backtrack_to_start="true", track_hold_frames=2), _prior(), -50.0, 50.0)
    post = _posterior(bound=3.0)
    cmds = _start_trip(planner, post)
    # Tracked backwards while the cable is seen (heading -a), then holding, then searching back.
    first = cmds[0]
    assert first.mode == BACKTRACK and np.cos(_heading_cable(first)[0]) < -0.99
    assert all(c.mode == BACKTRACK for c in cmds[1:25])
    assert [c.info.get("holding") for c in cmds[25:27]] == [True, True]
    searching = cmds[27:40]
    assert all(c.mode == SEARCH for c in searching)
    assert all(np.cos(_heading_cable(c)[0]) < 0 for c in searching)  # legs run back towards the start
    # Past the start (minus the end margin): forward again, along +a, and no new backtrack on the known cable.
    fwd = planner.step(_nav(-53.0, 0.0), post, None)
    assert not planner.to_start and planner.direction == 1.0 and np.cos(_heading_cable(fwd)[0]) > 0
    assert planner.step(_nav(-20.0, 0.0), post, _detection(-20.0, 0.0)).mode == TRACK
    # The frontier stayed at the first detection: a re-find past it after a gap still backtracks.
    for a in (21.0, 22.0, 23.0):
        planner.step(_nav(a, 0.0), post, None)
    assert planner.step(_nav(26.0, 0.0), post, _detection(26.0, 0.0)).mode == BACKTRACK


def test_improved_no_trip_back_when_found_at_the_start_or_switched_off():
    post = _posterior(bound=3.0)
    near = make_planner(_improved(backtrack_to_start="true", backtrack_min_gap_m=1.5), _prior(), -50.0, 50.0)
    assert near.step(_nav(-49.0, 0.0), post, _detection(-49.0, 0.0)).mode == TRACK  # 1 m from the start
    off = make_planner(_improved(backtrack_to_start="false"), _prior(), -50.0, 50.0)
    assert off.step(_nav(20.0, 0.0), post, _detection(20.0, 0.0)).mode == TRACK
    assert load_config(None, ["planner.kind=improved"]).planner.backtrack_to_start


def test_centre_behind_the_frontier_is_the_posterior_mean():
    planner = make_planner(_improved(), _prior(), -50.0, 50.0)
    post = _posterior(bound=3.0)
    planner.step(_nav(10.0, 0.0), post, _detection(10.0, 2.5))  # frontier 2.5 m off the mean
    from auvsim.planning.zigzag import PosteriorView

    centre, _ = planner._centre_and_width(PosteriorView(post), np.array([0.0, 0.0]))
    assert float(centre(5.0)) == pytest.approx(0.0)
    assert float(centre(10.0)) == pytest.approx(2.5, abs=1e-6)


def test_chord_bearing_is_the_mean_chord_ahead_or_behind():
    from auvsim.planning.zigzag import PosteriorView

    a = np.arange(-50.0, 51.0, 1.0)
    sigma = np.ones_like(a)
    view = PosteriorView(Posterior(a, 5.0 + 0.2 * a + 0.01 * a**2, sigma, sigma))
    assert view.chord_bearing(0.0, 10.0) == pytest.approx(np.arctan(0.2 + 0.1))
    assert view.chord_bearing(0.0, -10.0) == pytest.approx(np.arctan(0.2 - 0.1))
    assert view.bearing(10.5) == pytest.approx(np.arctan(0.2 + 0.01 * 21.0))


# --- tracking on the cable tracker (improved planner) ----------------------------------------------------------


def _bend_cable(a):
    """A buried cable in FRAME: straight along n = 0 to a = 0, then a 12 m radius bend to -40 deg, then straight."""
    r, turn = 12.0, np.radians(40.0)
    a = np.asarray(a, float)
    a_end = r * np.sin(turn)
    n_end = -r * (1.0 - np.cos(turn))
    inside = np.clip(a, 0.0, a_end)
    n_bend = -(r - np.sqrt(r**2 - inside**2))
    return np.where(a <= a_end, n_bend, n_end - np.tan(turn) * (a - a_end))


def _tracker_detection(point_an, t):
    obs = CableObservation(
        t, FRAME.to_world(np.asarray(point_an, float)[None]), np.eye(2)[None] * 1e-4, np.eye(2) * 1e-4, source="tracker"
    )
    return Detection(obs, None, 1.0, info={"source": "tracker"})


def _fly_on_tracker(cfg, cable, start_an, heading_rad, frames, camera_frames=0, seed=0):
    """A vehicle with ideal speed and a rate-limited heading (models/auv.json: LOS lookahead 4 m, 0.6 /s gain,
    0.2 rad/s) flying the planner's lines at 0.25 m/s; each 1 s frame a tracker record of the nearest cable
    point (1 cm noise), or a camera line for the first `camera_frames`. Returns the vehicle's along and its
    distance from the cable per frame."""
    rng = np.random.default_rng(seed)
    planner = make_planner(cfg, _prior(u_m=3.0), -50.0, 50.0)
    post = _posterior(bound=1.0)  # a straight map: its bearing is the wrong one through the bend
    grid = np.arange(-60.0, 60.0, 0.01)
    curve = np.column_stack([grid, cable(grid)])
    p, psi = np.array(start_an, float), float(heading_rad)
    cmd, along, dist = None, [], []
    for k in range(frames):
        i = int(np.argmin(np.linalg.norm(curve - p, axis=1)))
        if k < camera_frames:
            det = _detection(curve[i, 0], curve[i, 1], np.arctan2(*(curve[min(i + 1, len(grid) - 1)] - curve[i])[::-1]))
        else:
            det = _tracker_detection(curve[i] + [0.0, 0.01 * rng.standard_normal()], float(k))
        cmd = planner.step(_nav(p[0], p[1], float(k)), post, det)
        s, e = FRAME.to_cable(np.vstack([cmd.start_xy_enu_m, cmd.end_xy_enu_m]))
        ang = np.arctan2(e[1] - s[1], e[0] - s[0])
        for _ in range(10):  # 10 Hz guidance within the frame
            cross = -np.sin(ang) * (p[0] - s[0]) + np.cos(ang) * (p[1] - s[1])
            chi = ang - np.arctan(cross / 4.0)
            err = np.arctan2(np.sin(chi - psi), np.cos(chi - psi))
            psi += 0.1 * np.clip(0.6 * err, -0.2, 0.2)
            p = p + 0.025 * np.array([np.cos(psi), np.sin(psi)])
        i = int(np.argmin(np.linalg.norm(curve - p, axis=1)))
        along.append(p[0])
        dist.append(float(np.linalg.norm(curve[i] - p)))
    return np.array(along), np.array(dist), planner


def test_on_the_tracker_the_vehicle_stays_on_a_buried_bend_the_map_does_not_show():
    # Camera tracking up to the burial, then only tracker records through a 40 deg bend the map lacks.
    along, dist, planner = _fly_on_tracker(_improved(), _bend_cable, (-6.0, 0.0), 0.0, 120, camera_frames=8)
    assert planner.mode == TRACK
    through = (along > 0.0) & (along < 20.0)
    assert through.sum() > 40
    # Within half the camera's 1.7 m swath: where the cable emerges, the camera sees it again.
    assert dist[through].max() < 0.35
    # The map's bearing instead (tracker_fit_m = 0): lookahead x tan(bearing error) off the cable, out of view.
    _, dist_map, _ = _fly_on_tracker(_improved(tracker_fit_m=0), _bend_cable, (-6.0, 0.0), 0.0, 120, camera_frames=8)
    assert dist_map[through].max() > 1.0


def test_on_first_tracker_contact_the_vehicle_converges_onto_the_cable():
    # First contact 3 m to the side of a straight buried cable that runs 15 deg off the map's bearing.
    def cable(a):
        return np.tan(np.radians(15.0)) * np.asarray(a, float)

    along, dist, _ = _fly_on_tracker(_improved(), cable, (-30.0, cable(-30.0) + 3.0), 0.0, 160)
    assert dist[0] > 2.5
    travelled = along - along[0]
    # On the cable (within 0.2 m) once it has travelled 15 m along, and it stays there.
    assert dist[travelled > 15.0].max() < 0.2
    _, dist_map, _ = _fly_on_tracker(_improved(tracker_fit_m=0), cable, (-30.0, cable(-30.0) + 3.0), 0.0, 160)
    assert dist_map[travelled > 15.0].max() > 0.5  # the map's bearing: 4 m x tan(15 deg) ~ 1 m off


def test_camera_lines_are_followed_as_detected_whatever_the_memory_holds():
    cfg = _improved()
    planner = make_planner(cfg, _prior(), -50.0, 50.0)
    post = _posterior()
    for k in range(8):  # tracker records on a line at +20 deg
        planner.step(_nav(k * 0.25, 0.0), post, _tracker_detection([k * 0.25, np.tan(np.radians(20)) * k * 0.25], k))
    assert np.degrees(_heading_cable(planner.step(_nav(2.0, 0.7), post, _tracker_detection([2.0, 0.73], 8)))[0]) > 15
    cmd = planner.step(_nav(2.2, 0.0), post, _detection(2.2, 0.0, np.radians(-5)))
    assert np.degrees(_heading_cable(cmd)[0]) == pytest.approx(-5.0, abs=1e-6)


def test_paper_planner_tracks_a_tracker_record_on_the_maps_bearing():
    # The paper's planner has no tracker mode of its own: a record is a point on the map's bearing.
    planner = make_planner(PlannerConfig(), _prior(), -50.0, 50.0)
    post = _posterior(slope=0.1)
    for k in range(8):
        cmd = planner.step(_nav(k * 0.25, 0.0), post, _tracker_detection([k * 0.25, 0.5 * k * 0.25], k))
    assert _heading_cable(cmd)[0] == pytest.approx(np.arctan(0.1), abs=1e-6)
    assert not hasattr(planner, "cable_memory")


def test_after_a_tracker_contact_at_the_start_the_cameras_first_find_sends_the_vehicle_back():
    # The tracker reaches 8 m to the side: at the start it finds the cable before the camera can see it.
    post = _posterior(bound=3.0)
    planner = make_planner(_improved(backtrack_to_start="true"), _prior(), -50.0, 50.0)
    assert planner.step(_nav(-49.8, 1.3), post, _tracker_detection([-49.8, 0.0], 0.0)).mode == TRACK  # no trip
    for k in range(3):
        planner.step(_nav(-49.5 + 0.25 * k, 1.0), post, _tracker_detection([-49.5 + 0.25 * k, 0.0], 1.0 + k))
    # The camera's first find, 1 m past the start (less than backtrack_min_gap_m): back to image what it missed.
    cmd = planner.step(_nav(-49.0, 0.6), post, _detection(-49.0, 0.0))
    assert planner.to_start and cmd.mode == BACKTRACK and np.cos(_heading_cable(cmd)[0]) < 0
    # Camera only, the same first find is too near the start for a trip.
    alone = make_planner(_improved(backtrack_to_start="true"), _prior(), -50.0, 50.0)
    assert alone.step(_nav(-49.0, 0.6), post, _detection(-49.0, 0.0)).mode == TRACK and not alone.to_start


def test_the_trip_back_to_the_start_happens_once():
    post = _posterior(bound=3.0)
    planner = make_planner(_improved(backtrack_to_start="true"), _prior(), -50.0, 50.0)
    planner.step(_nav(10.0, 1.0), post, _tracker_detection([10.0, 0.0], 0.0))  # tracker contact far along: trip
    assert planner.to_start
    for a in np.arange(9.0, -53.0, -1.0):
        planner.step(_nav(a, 0.0), post, None)
    planner.step(_nav(-53.0, 0.0), post, None)
    assert not planner.to_start and planner.direction == 1.0
    assert planner.step(_nav(-20.0, 0.0), post, _detection(-20.0, 0.0)).mode == TRACK  # the camera's first: no trip
    assert not planner.to_start
