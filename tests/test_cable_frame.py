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


def test_direction_follows_the_route_order_far_from_the_origin():
    # A route running west, 1 km east of the origin: the along axis points from its first point to its last.
    x = np.linspace(1000.0, 900.0, 11)
    west = CableFrame.from_points(np.column_stack([x, np.full_like(x, 300.0)]))
    np.testing.assert_allclose(abs(west.bearing_rad), np.pi, atol=1e-12)
    east = CableFrame.from_points(np.column_stack([x[::-1], np.full_like(x, 300.0)]))
    np.testing.assert_allclose(east.bearing_rad, 0.0, atol=1e-12)
    first_along = west.to_cable(np.array([[1000.0, 300.0]]))[0, 0]
    assert first_along == -50.0 or np.isclose(first_along, -50.0)


def test_two_points_make_a_frame_and_one_does_not():
    f = CableFrame.from_points(np.array([[0.0, 0.0], [3.0, 4.0]]))
    np.testing.assert_allclose(f.origin_xy_m, (1.5, 2.0), atol=1e-12)
    np.testing.assert_allclose(f.bearing_rad, np.arctan2(4.0, 3.0), atol=1e-12)
    try:
        CableFrame.from_points(np.array([[1.0, 2.0]]))
    except ValueError as exc:
        assert "two points" in str(exc)
    else:
        raise AssertionError("one point accepted")


def test_enu_points_with_height_are_projected_on_the_plane():
    f = CableFrame((10.0, 0.0), np.pi / 2)
    np.testing.assert_allclose(f.to_cable(np.array([[12.0, 5.0, -30.0]])), [[5.0, -2.0]], atol=1e-12)
    np.testing.assert_allclose(f.to_cable(np.array([12.0, 5.0, -30.0])), [5.0, -2.0], atol=1e-12)


def test_headings_round_trip_through_the_cable_frame():
    f = CableFrame((0.0, 0.0), 0.9)
    h = np.linspace(-3.0, 3.0, 13)
    np.testing.assert_allclose(f.heading_to_world(f.heading_to_cable(h)), h, atol=1e-12)
    assert abs(f.heading_to_world(0.0) - 0.9) < 1e-12  # along the cable is the frame's bearing in ENU
    assert abs(f.heading_to_cable(0.9 + np.pi / 2) - np.pi / 2) < 1e-12


def test_wrap_angle_range_and_types():
    a = np.array([0.5, -0.5, np.pi, -np.pi, 1.5 * np.pi, -1.5 * np.pi, 7.0, -7.0])
    want = np.array([0.5, -0.5, np.pi, np.pi, -0.5 * np.pi, 0.5 * np.pi, 7.0 - 2 * np.pi, -7.0 + 2 * np.pi])
    np.testing.assert_allclose(wrap_angle(a), want, atol=1e-12)  # (-pi, pi]: -pi maps to +pi
    assert isinstance(wrap_angle(0.25), float) and wrap_angle(0.25) == 0.25  # scalars stay plain floats (JSON)
    assert isinstance(wrap_angle(a), np.ndarray) and wrap_angle(a).shape == a.shape
    assert wrap_angle(np.array([0.25])).shape == (1,)


def test_a_frame_is_an_immutable_value_shared_safely():
    import dataclasses

    import pytest

    f = CableFrame.from_points(np.array([[0.0, 0.0], [10.0, 0.0]]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.bearing_rad = 1.0  # the planner, mapper and metrics hold the same frame: none may turn it
    assert {f: "route"}[CableFrame((5.0, 0.0), 0.0)] == "route"  # equal frames are one key


def test_direction_is_first_to_last_point_however_the_route_wanders_between():
    # The route backs off first, overshoots its end, or its last leg runs back: the along axis still points
    # from the first point to the last (not from the second, nor to the second-last).
    for pts in (
        [[0.0, 0.0], [-2.0, 0.1], [5.0, 0.0], [10.0, 0.0]],
        [[0.0, 0.0], [12.0, 0.1], [5.0, 0.0], [10.0, 0.0]],
        [[0.0, 0.0], [5.0, 0.1], [-2.0, 0.0], [10.0, 0.0]],
    ):
        f = CableFrame.from_points(np.array(pts))
        assert abs(f.bearing_rad) < 0.05, pts
    # Half a metre long: still pointing from its first point to its last.
    f = CableFrame.from_points(np.array([[0.0, 0.0], [0.5, 0.0]]))
    assert abs(f.bearing_rad) < 1e-12
    np.testing.assert_allclose(f.origin_xy_m, (0.25, 0.0), atol=1e-12)


def test_a_prior_with_depths_gives_the_frame_of_its_plan_view():
    # Route points carrying a depth (N, 3) that varies more than the route's width: the frame is fitted in
    # the horizontal plane only.
    rng = np.random.default_rng(2)
    x = np.linspace(0.0, 40.0, 21)
    xy = np.column_stack([x, 0.5 * x + rng.normal(0.0, 0.2, x.size)])
    xyz = np.column_stack([xy, -30.0 - 60.0 * rng.uniform(size=x.size)])
    flat, deep = CableFrame.from_points(xy), CableFrame.from_points(xyz)
    assert deep.bearing_rad == flat.bearing_rad
    assert deep.origin_xy_m == flat.origin_xy_m
