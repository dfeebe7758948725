"""Planner: eqs. 1-2 bearings, alternating legs to the opposite bound, return waypoint, tracking."""

import numpy as np
import pytest

from auvsim.cable_frame import CableFrame
from auvsim.config import PlannerConfig
from auvsim.planning.zigzag import BACKTRACK, RETURN, SEARCH, TRACK, make_planner, search_angle_rad
from auvsim.types import CableObservation, Detection, NavEstimate, Posterior

FRAME = CableFrame((10.0, -5.0), np.radians(30.0))


def _nav(a, n, t=0.0):
    xy = FRAME.to_world(np.array([a, n]))
    return NavEstimate(t, np.array([xy[0], xy[1], 1.5]), np.zeros(3), np.zeros(3), 1.5, 10.0, np.eye(2) * 0.01)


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
    assert np.degrees(search_angle_rad(1.0, cfg)) == pytest.approx(35.0)
    assert np.degrees(search_angle_rad(2.0, cfg)) == pytest.approx(70.0)
    assert np.degrees(search_angle_rad(50.0, cfg)) == pytest.approx(70.0)


@pytest.mark.parametrize("slope", [0.0, 0.2])
def test_bearings_follow_eqs_1_2_and_alternate(slope):
    cfg = PlannerConfig(max_search_angle_deg=70, full_angle_bound_m=2.0)
    post = _posterior(slope=slope, bound=6.0)
    planner = make_planner(cfg, FRAME, -50.0, 50.0)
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
    planner = make_planner(PlannerConfig(), FRAME, -50.0, 50.0)
    post = _posterior()
    cmd = planner.step(_nav(-40.0, 1.0), post, None)
    again = planner.step(_nav(-39.5, -0.5), post, None)
    np.testing.assert_allclose(cmd.end_xy_enu_m, again.end_xy_enu_m)


def test_outside_bounds_gives_return_waypoint_to_nearest_cable_point():
    planner = make_planner(PlannerConfig(), FRAME, -50.0, 50.0)
    cmd = planner.step(_nav(-10.0, 20.0), _posterior(bound=6.0), None)
    assert cmd.mode == RETURN
    an = FRAME.to_cable(cmd.end_xy_enu_m)
    np.testing.assert_allclose(an, [-10.0, 0.0], atol=1e-9)


def _detection(a0, n0, bearing=0.0):
    pts = np.array([[a0 - 0.5, n0 - 0.5 * np.tan(bearing)], [a0 + 0.5, n0 + 0.5 * np.tan(bearing)]])
    obs = CableObservation(0.0, FRAME.to_world(pts), np.tile(np.eye(2) * 1e-3, (2, 1, 1)), np.eye(2) * 1e-3)
    return Detection(obs)


def test_tracking_follows_detected_line_ahead_then_hands_over_to_search():
    cfg = PlannerConfig(track_hold_frames=2)
    planner = make_planner(cfg, FRAME, -50.0, 50.0)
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
    planner = make_planner(PlannerConfig(end_margin_m=2.0), FRAME, -50.0, 50.0)
    planner.step(_nav(40.0, 0.0), _posterior(), _detection(40.0, 0.0))
    cmd = planner.step(_nav(52.5, 0.0), _posterior(), None)
    assert cmd.done and cmd.end_status == "reached_end"


def test_never_found_searches_back_then_gives_up():
    planner = make_planner(PlannerConfig(end_margin_m=2.0), FRAME, -50.0, 50.0)
    post = _posterior(bound=6.0)
    cmd = planner.step(_nav(52.5, 1.0), post, None)
    heading, _ = _heading_cable(cmd)
    assert cmd.mode == SEARCH and not cmd.done and np.cos(heading) < 0
    cmd = planner.step(_nav(-52.5, 1.0), post, None)
    assert cmd.done and cmd.end_status == "cable_not_found"


def test_leg_steepens_until_it_can_reach_a_widening_bound():
    cfg = PlannerConfig(max_search_angle_deg=70, min_search_angle_deg=10, full_angle_bound_m=20.0)
    a = np.arange(-50.0, 51.0, 1.0)
    bound = 0.3 + 0.3 * np.abs(a + 40.0)  # grows 0.3 m per m away from an observation at a = -40
    post = Posterior(a, np.zeros_like(a), bound / 3, bound / 3)
    planner = make_planner(cfg, FRAME, -50.0, 50.0)
    cmd = planner.step(_nav(-40.0, 0.1), post, None)
    heading, an = _heading_cable(cmd)
    # A 10 deg leg (slope 0.18) could never catch a boundary receding at 0.3 m/m: it must be steeper.
    assert abs(np.tan(heading)) > 0.3
    assert an[1][1] == pytest.approx(-np.interp(an[1][0], a, bound), abs=0.2)


def test_improved_backtracks_after_refind_past_frontier():
    cfg = PlannerConfig(kind="improved", backtrack_min_gap_m=1.5)
    planner = make_planner(cfg, FRAME, -50.0, 50.0)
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
