"""OpenCV detector on rendered frames, and the oracle against segmentation visibility."""

import numpy as np
import pytest

from auvsim.camera import CameraRenderer, camera_pose_from_data, make_labels
from auvsim.camera.tiny_scene import tiny_scene
from auvsim.config import CameraConfig, DetectorConfig, WaterConfig
from auvsim.perception import OpenCVDetector, OracleDetector
from auvsim.types import NavEstimate


def nav_for(pose) -> NavEstimate:
    return NavEstimate(0.0, pose.position_enu_m, np.zeros(3), np.zeros(3), pose.altitude_m, 0.0, np.eye(2) * 0.04)


def true_pose(scene, altitude):
    return camera_pose_from_data(scene.model, scene.data, scene.camera_name, altitude)


@pytest.fixture(scope="module")
def cable_scene():
    return tiny_scene()


@pytest.fixture(scope="module")
def empty_scene():
    return tiny_scene(cable=False)


def test_opencv_finds_the_rendered_cable_in_a_clean_frame(cable_scene):
    s = cable_scene
    cfg = CameraConfig()
    with CameraRenderer(s.model, cfg, s.camera_name, water=WaterConfig(jerlov="II")) as cam:
        det = OpenCVDetector(cam.intr, DetectorConfig(kind="opencv"), 0.025)
        for offset_m, heading in [(0.2, 0.3), (-0.35, -0.6), (0.0, 1.2)]:
            s.place_vehicle(np.array([0.0, offset_m]), 1.5, heading)
            pose = true_pose(s, 1.5)
            frame = cam.render(s.data, 0.0, pose)
            d = det.detect(frame, pose, nav_for(pose))
            assert d is not None
            pts = d.observation.points_enu_m
            # The cable lies on y = 0: every reported seabed point within a few centimetres of it.
            assert np.max(np.abs(pts[:, 1])) < 0.05
            assert abs(d.observation.direction_enu[1]) < 0.05  # along x
            np.testing.assert_allclose(d.observation.nav_cov_m2, np.eye(2) * 0.04)
            assert d.observation.detection_cov_m2.shape == (len(pts), 2, 2)


def test_opencv_reports_nothing_on_cable_free_frames(empty_scene):
    s = empty_scene
    rng = np.random.default_rng(1)
    with CameraRenderer(s.model, CameraConfig(), s.camera_name, water=WaterConfig(jerlov="II")) as cam:
        det = OpenCVDetector(cam.intr, DetectorConfig(kind="opencv"), 0.025)
        for _ in range(6):
            s.place_vehicle(rng.uniform(-5, 5, 2), rng.uniform(1.2, 2.0), rng.uniform(-3, 3))
            pose = true_pose(s, 1.5)
            assert det.detect(cam.render(s.data, 0.0, pose), pose, nav_for(pose)) is None


def test_oracle_agrees_with_segmentation_visibility():
    s = tiny_scene(buried_intervals_m=[(6.0, 9.0), (13.0, 13.8)], size_px=(160, 120))
    cfg = CameraConfig(width_px=160, height_px=120)
    rng = np.random.default_rng(7)
    agree, n = 0, 300
    with CameraRenderer(s.model, cfg, s.camera_name, water=None, segmentation=True) as cam:
        oracle = OracleDetector(s.route, cam.intr, DetectorConfig())
        positives = 0
        for _ in range(n):
            alt = rng.uniform(1.2, 2.0)
            s.place_vehicle(np.array([rng.uniform(-9, 9), rng.uniform(-1.5, 1.5)]), alt, rng.uniform(-np.pi, np.pi))
            pose = true_pose(s, alt)
            seen = make_labels(cam.render_segmentation(s.data), s.cable_geom_ids).visible_px > 0
            from auvsim.camera import CameraFrame

            det = oracle.detect(CameraFrame(0.0, None, None, None, pose), pose, nav_for(pose))
            agree += int(seen == (det is not None))
            positives += int(seen)
    assert agree / n >= 0.99
    assert 0.2 * n < positives < 0.9 * n  # the draw mixes frames with and without cable
