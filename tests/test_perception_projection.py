"""Pixel <-> seabed projection: round trip, footprint size, covariance from pixel error."""

import math

import numpy as np
import pytest

from auvsim.camera import CameraPose, Intrinsics, rpy_to_matrix
from auvsim.config import CameraConfig
from auvsim.perception import footprint_quad, pixel_cov_to_seafloor, pixel_to_seafloor, seafloor_to_pixel

INTR = Intrinsics.from_config(CameraConfig())
# Camera axes in the body frame: x = starboard (image right), y = forward (image up), z = up (backward).
R_BODY_CAM = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def pose(rpy=(0.0, 0.0, 0.0), altitude=1.5, xy=(3.0, -2.0)) -> CameraPose:
    r = rpy_to_matrix(np.array(rpy)) @ R_BODY_CAM
    return CameraPose(np.array([xy[0], xy[1], altitude + 0.2]), r, altitude)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.05, -0.08, 1.2), (-0.1, 0.1, -2.5)])
def test_round_trip_pixel_seafloor_pixel(rpy):
    p = pose(rpy)
    uv = np.random.default_rng(0).uniform([0, 0], [639, 479], (50, 2))
    ground = pixel_to_seafloor(uv, p, INTR)
    np.testing.assert_allclose(ground[:, 2], 0.2, atol=1e-9)  # on the flat seabed
    np.testing.assert_allclose(seafloor_to_pixel(ground[:, :2], p, INTR), uv, atol=1e-6)


def test_footprint_matches_fields_of_view_and_image_orientation():
    quad = footprint_quad(pose(altitude=2.0), INTR)
    across = np.linalg.norm(quad[1] - quad[0])  # top edge: image left -> right
    along = np.linalg.norm(quad[3] - quad[0])
    assert across == pytest.approx(2 * 2.0 * math.tan(math.radians(30)), rel=1e-3)
    assert along == pytest.approx(2 * 2.0 * math.tan(math.radians(23)), rel=1e-3)
    # Heading east: image up is east (forward), image right is south (starboard).
    centre = quad.mean(axis=0)
    assert quad[0][0] > centre[0] and quad[0][1] > centre[1]  # top-left: forward and to port


def test_pixel_error_covariance_scales_with_altitude():
    uv = np.array([[320.0, 240.0]])
    c1 = pixel_cov_to_seafloor(uv, pose(altitude=1.0), INTR, 2.0)[0]
    c2 = pixel_cov_to_seafloor(uv, pose(altitude=2.0), INTR, 2.0)[0]
    assert np.trace(c2) == pytest.approx(4 * np.trace(c1), rel=1e-3)
    # Heading east: east runs along image v (fy), north along image u (fx).
    assert math.sqrt(c1[0, 0]) == pytest.approx(2.0 / INTR.fy, rel=1e-3)
    assert math.sqrt(c1[1, 1]) == pytest.approx(2.0 / INTR.fx, rel=1e-3)


def test_footprint_is_the_image_corners_on_the_seabed_and_kept_per_intrinsics():
    p = pose((0.05, -0.08, 1.2))
    quad = footprint_quad(p, INTR)
    np.testing.assert_array_equal(quad, pixel_to_seafloor(INTR.corners_px(), p, INTR)[:, :2])
    assert footprint_quad(p, INTR) is quad and not quad.flags.writeable
    half = INTR.scaled(0.5)  # other intrinsics on the same pose: its own footprint, not the kept one
    np.testing.assert_array_equal(footprint_quad(p, half), pixel_to_seafloor(half.corners_px(), p, half)[:, :2])
    wide = Intrinsics.from_config(CameraConfig(fovx_deg=80.0))
    assert np.ptp(footprint_quad(p, wide)[:, 0]) > np.ptp(quad[:, 0]) + 0.1
