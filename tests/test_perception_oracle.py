"""The oracle detector: exactly the exposed cable inside the true footprint, reported through the estimated pose."""

import dataclasses
import math

import numpy as np
import pytest

from auvsim.camera import CameraFrame, CameraPose, Intrinsics, rpy_to_matrix
from auvsim.config import CameraConfig, DetectorConfig, load_config
from auvsim.perception import OracleDetector, footprint_quad
from auvsim.routes import Route, reference_route
from auvsim.types import NavEstimate

INTR = Intrinsics.from_config(CameraConfig())  # 60 x 46 degrees
R_BODY_CAM = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
ALT_M = 2.0
ACROSS_M = 2 * ALT_M * math.tan(math.radians(30))  # footprint width across track (north when heading east)
ALONG_M = 2 * ALT_M * math.tan(math.radians(23))  # footprint length along track (east)


def pose(xy=(0.0, 0.0), heading_rad=0.0, altitude_m=ALT_M) -> CameraPose:
    r = rpy_to_matrix(np.array([0.0, 0.0, heading_rad])) @ R_BODY_CAM
    return CameraPose(np.array([xy[0], xy[1], altitude_m]), r, altitude_m)


def line_route(p0, p1, spacing_m=0.1, buried=()) -> Route:
    n = round(np.linalg.norm(np.subtract(p1, p0)) / spacing_m) + 1
    xy = np.linspace(p0, p1, n)
    pts = np.column_stack([xy, np.zeros(n)])
    return Route("line", pts, np.array(buried, float).reshape(-1, 2), 20.0, 3.0)


def nav(t_s=5.0) -> NavEstimate:
    return NavEstimate(t_s, np.zeros(3), np.zeros(3), np.zeros(3), ALT_M, 18.0, np.diag([0.04, 0.09]))


def detect(route, true_pose, est_pose=None, **cfg):
    oracle = OracleDetector(route, INTR, dataclasses.replace(DetectorConfig(), **cfg))
    frame = CameraFrame(5.0, None, None, None, true_pose)
    return oracle.detect(frame, est_pose or true_pose, nav())


def test_a_cable_across_the_footprint_is_seen_over_exactly_its_width():
    oracle = OracleDetector(line_route((0.3, -10.0), (0.3, 10.0)), INTR, DetectorConfig())
    length, mids = oracle.visible_length_m(pose())
    assert length == pytest.approx(ACROSS_M, rel=1e-9)
    assert np.all(np.abs(mids[:, 1]) <= ACROSS_M / 2) and np.allclose(mids[:, 0], 0.3)


def test_a_diagonal_cable_is_clipped_at_the_nearer_edge():
    oracle = OracleDetector(line_route((-10.0, -10.0), (10.0, 10.0)), INTR, DetectorConfig())
    length, _ = oracle.visible_length_m(pose())
    assert length == pytest.approx(ALONG_M * math.sqrt(2), rel=1e-9)  # leaves through the east/west edges


@pytest.mark.parametrize("heading_rad", [0.0, 0.7, math.pi / 2, 2.5, -2.0])
def test_visible_length_does_not_depend_on_heading_for_a_cable_through_the_centre(heading_rad):
    # The cable runs across track at every heading: the footprint width is what is seen.
    d = np.array([-math.sin(heading_rad), math.cos(heading_rad)]) * 10
    oracle = OracleDetector(line_route(-d, d), INTR, DetectorConfig())
    length, _ = oracle.visible_length_m(pose(heading_rad=heading_rad))
    assert length == pytest.approx(ACROSS_M, rel=1e-6)


def test_a_low_small_footprint_still_sees_its_width():
    oracle = OracleDetector(line_route((0.0, -5.0), (0.0, 5.0), spacing_m=0.02), INTR, DetectorConfig())
    length, _ = oracle.visible_length_m(pose(altitude_m=0.3))
    assert length == pytest.approx(2 * 0.3 * math.tan(math.radians(30)), rel=1e-9)


def test_cable_beside_the_footprint_is_not_seen():
    route = line_route((ALONG_M / 2 + 0.05, -10.0), (ALONG_M / 2 + 0.05, 10.0))
    assert OracleDetector(route, INTR, DetectorConfig()).visible_length_m(pose())[0] == 0.0
    assert detect(route, pose()) is None


def test_a_cable_ending_inside_the_footprint_counts_up_to_its_end():
    oracle = OracleDetector(line_route((0.0, -10.0), (0.0, 0.5)), INTR, DetectorConfig())
    length, _ = oracle.visible_length_m(pose())
    assert length == pytest.approx(ACROSS_M / 2 + 0.5, rel=1e-9)


def test_buried_cable_is_not_seen():
    # Arc from the south end: the footprint covers arc 10 +- 1.15 m; burying arc [9.5, 10.5) hides 1 m of it.
    route = line_route((0.0, -10.0), (0.0, 10.0), buried=[(9.5, 10.5)])
    length, mids = OracleDetector(route, INTR, DetectorConfig()).visible_length_m(pose())
    assert length == pytest.approx(ACROSS_M - 1.0, abs=0.1 + 1e-9)  # one 0.1 m segment each side is resolution
    assert not np.any(np.abs(mids[:, 1]) < 0.4)
    fully = line_route((0.0, -10.0), (0.0, 10.0), buried=[(0.0, 20.0)])
    assert detect(fully, pose()) is None


def test_exposure_threshold_decides_what_a_partly_buried_stretch_shows():
    route = line_route((0.0, -10.0), (0.0, 10.0))

    def half(arc):
        return np.full(np.shape(arc), 0.4)

    seen = OracleDetector(route, INTR, dataclasses.replace(DetectorConfig(), oracle_exposure_threshold=0.3), half)
    hidden = OracleDetector(route, INTR, dataclasses.replace(DetectorConfig(), oracle_exposure_threshold=0.5), half)
    assert seen.visible_length_m(pose())[0] == pytest.approx(ACROSS_M)
    assert hidden.visible_length_m(pose())[0] == 0.0


def test_min_visible_length_drops_slivers():
    route = line_route((0.0, 0.0), (0.0, 10.0))  # starts at the centre: half the width is visible
    assert detect(route, pose(), oracle_min_visible_m=ACROSS_M / 2 + 0.01) is None
    assert detect(route, pose(), oracle_min_visible_m=ACROSS_M / 2 - 0.01) is not None


def test_detection_lies_on_the_cable_at_the_configured_spacing_with_its_direction():
    route = line_route((0.3, -10.0), (0.3, 10.0))
    det = detect(route, pose(), observation_spacing_m=0.5)
    obs = det.observation
    pts = obs.points_enu_m
    np.testing.assert_allclose(pts[:, 0], 0.3, atol=1e-9)
    assert np.all(np.abs(pts[:, 1]) <= ACROSS_M / 2 + 1e-9)
    steps = np.diff(pts[:, 1])
    assert np.all(steps > 0)  # ordered along the cable
    # The configured spacing between interior samples; the end ones are midpoints of segments clipped at the edge.
    np.testing.assert_allclose(steps[1:-1], 0.5, atol=1e-9)
    assert np.all((steps[[0, -1]] > 0) & (steps[[0, -1]] <= 0.5 + 1e-9))
    assert pts[0, 1] == pytest.approx(-ACROSS_M / 2, abs=0.051)  # the first sample at the edge
    assert pts[-1, 1] == pytest.approx(ACROSS_M / 2 - 0.05, abs=0.051)  # the last sample kept
    np.testing.assert_allclose(obs.direction_enu, [0.0, 1.0], atol=1e-9)
    assert obs.detection_cov_m2.shape == (len(pts), 2, 2)
    assert np.all(np.linalg.eigvalsh(obs.detection_cov_m2) > 0)
    np.testing.assert_allclose(obs.nav_cov_m2, np.diag([0.04, 0.09]))
    assert obs.t_s == 5.0 and det.info["n_points"] == len(pts)


def test_detection_covariance_follows_the_pixel_error():
    route = line_route((0.3, -10.0), (0.3, 10.0))
    c1 = detect(route, pose(), pixel_sigma_px=1.0).observation.detection_cov_m2
    c2 = detect(route, pose(), pixel_sigma_px=3.0).observation.detection_cov_m2
    np.testing.assert_allclose(c2, 9 * c1, rtol=1e-9)


def test_points_are_placed_through_the_estimated_pose():
    route = line_route((0.3, -10.0), (0.3, 10.0))
    truth = detect(route, pose()).observation.points_enu_m
    shifted = detect(route, pose(), est_pose=pose(xy=(1.0, -0.5))).observation.points_enu_m
    np.testing.assert_allclose(shifted - truth, np.tile([1.0, -0.5], (len(truth), 1)), atol=1e-9)
    turned = detect(route, pose(), est_pose=pose(heading_rad=math.pi / 2)).observation
    # Seen through a pose turned 90 degrees left, the north-south cable is reported east-west.
    assert abs(turned.direction_enu[0]) == pytest.approx(1.0, abs=1e-9)


def test_the_oracle_needs_the_true_pose():
    oracle = OracleDetector(line_route((0.0, -1.0), (0.0, 1.0)), INTR, DetectorConfig())
    with pytest.raises(ValueError, match="true_pose"):
        oracle.detect(CameraFrame(0.0, None, None, None, None), pose(), nav())


def test_footprint_orientation_is_handled_either_way():
    # The clipping walks the quad counter-clockwise; a clockwise quad must give the same answer.
    route = line_route((0.3, -10.0), (0.3, 10.0))
    quad = footprint_quad(pose(), INTR)
    area = 0.5 * (np.dot(quad[:, 0], np.roll(quad[:, 1], -1)) - np.dot(quad[:, 1], np.roll(quad[:, 0], -1)))
    mirrored = CameraPose(pose().position_enu_m, pose().R_world_cam @ np.diag([-1.0, 1.0, 1.0]), ALT_M)
    quad_m = footprint_quad(mirrored, INTR)
    area_m = 0.5 * (np.dot(quad_m[:, 0], np.roll(quad_m[:, 1], -1)) - np.dot(quad_m[:, 1], np.roll(quad_m[:, 0], -1)))
    assert np.sign(area) != np.sign(area_m)
    oracle = OracleDetector(route, INTR, DetectorConfig())
    assert oracle.visible_length_m(mirrored)[0] == pytest.approx(ACROSS_M, rel=1e-9)
    assert oracle.visible_length_m(pose())[0] == pytest.approx(ACROSS_M, rel=1e-9)


# The footprint search by k-d tree finds exactly what a scan of every cable sample finds.
class _AllSamples:
    """A stand-in k-d tree that returns every sample: the full scan the tree replaced."""

    def __init__(self, n: int) -> None:
        self.n = n

    def query_ball_point(self, centre, radius):
        return list(range(self.n))

    def may_hold(self, *box):  # and the OccupiedCells that never rules a box out
        return True


def test_oracle_visible_length_matches_a_full_scan():
    cfg = load_config(None, [])
    route = reference_route(2, seed=0)
    det = OracleDetector(route, Intrinsics.from_config(cfg.camera), cfg.detector)
    full = OracleDetector(route, Intrinsics.from_config(cfg.camera), cfg.detector)
    rng = np.random.default_rng(0)
    xy = route.points_enu_m[:, :2]
    hits = 0
    misses = 0
    for k in range(120):
        # Half the poses near the cable, half up to 10 m away (where the cells rule the tree query out).
        c = xy[rng.integers(len(xy))] + rng.normal(0.0, 0.8 if k % 2 else 5.0, 2)
        yaw = rng.uniform(-np.pi, np.pi)
        cz, sz = np.cos(yaw), np.sin(yaw)
        # Down-looking camera: x right, y up (forward along yaw), z backward (up in the world).
        rot = np.array([[sz, cz, 0.0], [-cz, sz, 0.0], [0.0, 0.0, 1.0]])
        alt = rng.uniform(1.0, 3.0)
        pose = CameraPose(np.array([c[0], c[1], -775.0 + alt]), rot, alt)
        length, mids = det.visible_length_m(pose)
        full._tree, full._cells = _AllSamples(len(xy)), _AllSamples(len(xy))
        want_len, want_mids = full.visible_length_m(pose)
        assert length == want_len
        np.testing.assert_array_equal(mids, want_mids)
        hits += length > 0
        misses += not det._cells.may_hold(*(pose.position_enu_m[:2] - 0.5), *(pose.position_enu_m[:2] + 0.5))
    assert hits > 20 and misses > 10


def test_the_perfect_detector_reports_full_confidence():
    det = detect(line_route((0.3, -10.0), (0.3, 10.0)), pose())
    assert det.confidence == 1.0 and det.observation.confidence == 1.0  # a probability, and certain
    assert det.line_px is None and det.info["kind"] == "oracle"


def test_a_short_visible_stretch_is_still_reported():
    route = line_route((0.0, -10.0), (0.0, -ACROSS_M / 2 + 0.4))  # 0.4 m of cable inside the footprint
    det = detect(route, pose())
    assert det is not None and len(det.observation.points_enu_m) >= 2


def test_the_last_point_reaches_the_far_edge_wherever_the_samples_fall():
    for spacing_m in (0.2, 0.3, 0.4, 0.5, 0.6):
        for y0 in np.linspace(0.0, 0.1, 11):  # shift the samples against the footprint edges
            route = line_route((0.3, -10.0 + y0), (0.3, 10.0 + y0))
            pts = detect(route, pose(), observation_spacing_m=spacing_m).observation.points_enu_m
            assert ACROSS_M / 2 - pts[-1, 1] <= 0.05 + 1e-9, (spacing_m, y0)  # the last clipped segment's midpoint
            assert pts[0, 1] + ACROSS_M / 2 <= 0.05 + 1e-9, (spacing_m, y0)
            assert np.all(np.diff(pts[:, 1]) > 1e-6), (spacing_m, y0)  # no point twice


def test_a_small_footprint_still_gives_the_cable_direction():
    route = line_route((0.0, -5.0), (0.0, 5.0), spacing_m=0.02)
    obs = detect(route, pose(altitude_m=0.3), observation_spacing_m=0.05).observation
    assert obs.direction_enu is not None
    np.testing.assert_allclose(obs.direction_enu, [0.0, 1.0], atol=1e-9)


def test_direction_of_a_bent_cable_is_its_chord_across_the_footprint():
    # A cable bent at the footprint centre: heading north-east, then north.
    xy = np.vstack([np.linspace([-5.0, -5.0], [0.0, 0.0], 71)[:-1], np.linspace([0.0, 0.0], [0.0, 10.0], 101)])
    route = Route("bent", np.column_stack([xy, np.zeros(len(xy))]), np.zeros((0, 2)), 20.0, 3.0)
    obs = detect(route, pose(), observation_spacing_m=0.2).observation
    chord = obs.points_enu_m[-1] - obs.points_enu_m[0]
    np.testing.assert_allclose(obs.direction_enu, chord / np.linalg.norm(chord), atol=1e-9)
    assert 0.1 < obs.direction_enu[0] < 0.7  # neither the first leg (0.71) nor the second (0)


@pytest.mark.parametrize("offset", [(0.0, 0.0), (3.0e5, -4.0e5)])
def test_signed_area_is_the_shoelace_area_either_winding(offset):
    from auvsim.perception.oracle import _signed_area

    quad = np.array([[0.0, 0.0], [3.0, 0.5], [2.5, 2.0], [-0.5, 1.5]]) + offset  # counter-clockwise
    d1, d2 = quad[2] - quad[0], quad[3] - quad[1]
    area = 0.5 * abs(d1[0] * d2[1] - d1[1] * d2[0])  # half the cross product of the diagonals
    assert _signed_area(quad) == pytest.approx(area, rel=1e-6)
    assert _signed_area(quad[::-1]) == pytest.approx(-area, rel=1e-6)


def test_a_segment_with_one_visible_end_counts_where_its_exposure_reaches_the_threshold():
    # Exposure ramps 0 -> 1 over arc [10, 10.1) (the footprint's centre): the threshold 0.25 is crossed a quarter in.
    route = line_route((0.0, -10.0), (0.0, 10.0))

    def ramp(arc):
        return np.clip((np.asarray(arc) - 10.0) / 0.1, 0.0, 1.0)

    cfg = dataclasses.replace(DetectorConfig(), oracle_exposure_threshold=0.25)
    length, mids = OracleDetector(route, INTR, cfg, ramp).visible_length_m(pose())
    assert length == pytest.approx(ACROSS_M / 2 - 0.025, abs=1e-6)
    assert mids[:, 1].min() >= 0.025 - 1e-9
    # An isolated visible sample still shows the stretch around it where the exposure is above the threshold.
    spike = OracleDetector(route, INTR, cfg, lambda arc: np.where(np.isclose(arc, 10.0), 1.0, 0.0))
    assert spike.visible_length_m(pose())[0] == pytest.approx(2 * 0.075, abs=1e-6)


def test_the_footprint_is_cut_at_the_cable_top_height_not_the_seabed():
    # The cable's top 0.5 m above the seabed: the camera sees 1.5 / 2 of the across-track width there.
    route = line_route((0.3, -10.0), (0.3, 10.0))
    axis_z = np.full(len(route.arc_m), 0.5)
    raised = OracleDetector(route, INTR, DetectorConfig(), None, axis_z)
    length, _ = raised.visible_length_m(pose())
    assert length == pytest.approx(ACROSS_M * (ALT_M - 0.5) / ALT_M, rel=1e-9)
    det = raised.detect(CameraFrame(5.0, None, None, None, pose()), pose(), nav())
    # Reported as an image detector would: the pixels of the raised cable, placed on the seabed, fill the image.
    assert det is not None and np.all(np.abs(det.observation.points_enu_m[:, 1]) <= ACROSS_M / 2 + 1e-9)
    assert np.abs(det.observation.points_enu_m[:, 1]).max() > ACROSS_M / 2 * 0.75 + 0.1
    flat = OracleDetector(route, INTR, DetectorConfig(), None, np.zeros(len(route.arc_m)))
    assert flat.visible_length_m(pose())[0] == pytest.approx(ACROSS_M, rel=1e-9)
    # A 0.1 m tube shows 0.1 m of axis beyond either edge (its silhouette reaches into the image).
    thick = OracleDetector(route, INTR, DetectorConfig(), None, axis_z, 0.1)
    assert thick.visible_length_m(pose())[0] == pytest.approx(ACROSS_M * (ALT_M - 0.5) / ALT_M + 0.2, rel=1e-9)


def test_a_falling_exposure_is_seen_up_to_where_it_drops_below_the_threshold():
    # Exposure falls 1 -> 0 over arc [9, 11]; threshold 0.5: visible from the footprint's south edge to arc 10.
    route = line_route((0.0, -10.0), (0.0, 10.0))
    cfg = dataclasses.replace(DetectorConfig(), oracle_exposure_threshold=0.5)
    fall = OracleDetector(route, INTR, cfg, lambda arc: np.clip((11.0 - np.asarray(arc)) / 2.0, 0.0, 1.0))
    length, mids = fall.visible_length_m(pose())
    assert length == pytest.approx(ACROSS_M / 2, abs=1e-6)
    assert mids[:, 1].max() <= 1e-9
