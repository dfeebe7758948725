"""Cable frame: regression axis, inverted normal, vectorised round trips."""

import numpy as np

from auvsim.cable_frame import CableFrame, wrap_angle


def test_round_trip_1e9():
    rng = np.random.default_rng(0)
    f = CableFrame((123.4, -56.7), 0.7)
    p = rng.uniform(-500, 500, (1000, 2))
    np.testing.assert_allclose(f.to_world(f.to_cable(p)), p, atol=1e-9)
    q = rng.uniform(-500, 500, (7, 3, 2))
    np.testing.assert_allclose(f.to_cable(f.to_world(q)), q, atol=1e-9)


def test_known_line_east():
    x = np.linspace(0, 100, 11)
    f = CableFrame.from_points(np.column_stack([x, np.full_like(x, 5.0)]))
    assert abs(f.bearing_rad) < 1e-12
    np.testing.assert_allclose(f.origin_xy_m, (50.0, 5.0))
    # A point north of an eastward cable is to port: positive normal.
    np.testing.assert_allclose(f.to_cable(np.array([[60.0, 7.0]])), [[10.0, 2.0]], atol=1e-12)


def test_known_line_north_and_reversed():
    y = np.linspace(-20, 20, 5)
    f = CableFrame.from_points(np.column_stack([np.zeros(5), y]))
    np.testing.assert_allclose(f.bearing_rad, np.pi / 2)
    # Heading north, east is to starboard: negative normal (the paper's inverted y_C).
    np.testing.assert_allclose(f.to_cable(np.array([[3.0, 10.0]])), [[10.0, -3.0]], atol=1e-12)
    g = CableFrame.from_points(np.column_stack([np.zeros(5), y[::-1]]))
    np.testing.assert_allclose(g.bearing_rad, -np.pi / 2)


def test_origin_is_centre_of_extent_not_mean():
    x = np.concatenate([np.linspace(0, 10, 100), np.linspace(10, 100, 10)])
    f = CableFrame.from_points(np.column_stack([x, np.zeros_like(x)]))
    np.testing.assert_allclose(f.origin_xy_m, (50.0, 0.0), atol=1e-9)


def test_heading_and_covariance_rotation():
    f = CableFrame((0.0, 0.0), np.pi / 2)
    assert abs(f.heading_to_cable(np.pi / 2)) < 1e-12
    cov = np.diag([4.0, 1.0])  # east variance 4
    c = f.cov_to_cable(cov)
    np.testing.assert_allclose(c, np.diag([1.0, 4.0]), atol=1e-12)
    assert abs(wrap_angle(3 * np.pi) - np.pi) < 1e-12
