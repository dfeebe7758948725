"""Observation efficiency (eq. 3) on hand-made interval cases."""

import numpy as np
import pytest

from auvsim.geometry.intervals import intersect_intervals, total_length, union_intervals
from auvsim.metrics import efficiency_all_cable, footprint_intervals, observation_efficiency


def test_union_overlaps_counted_once():
    u = union_intervals(np.array([[0, 2], [1, 3], [5, 6], [5.5, 5.7], [3, 4]]))
    np.testing.assert_allclose(u, [[0, 4], [5, 6]])
    assert total_length(np.array([[0, 2], [1, 3]])) == 3


def test_intersection():
    out = intersect_intervals(np.array([[0, 10]]), np.array([[2, 3], [8, 12]]))
    np.testing.assert_allclose(out, [[2, 3], [8, 10]])


def test_efficiency_ignores_before_first_observation():
    exposed = np.array([[0, 40], [60, 100]])  # 20 m buried in the middle
    observed = np.array([[20, 40], [60, 80], [10, 15]])  # [10,15] lies before the first observation
    # Remaining observable after 20 m: 20 + 40 = 60; observed inside it: 20 + 20 = 40.
    assert observation_efficiency(observed, exposed, 20.0, 100.0) == pytest.approx(40 / 60)


def test_efficiency_double_counting_and_buried():
    exposed = np.array([[0, 50], [70, 100]])
    observed = np.array([[10, 30], [20, 50], [50, 70], [70, 100]])  # overlap, and a buried stretch
    assert observation_efficiency(observed, exposed, 10.0, 100.0) == pytest.approx(1.0)


def test_efficiency_all_cable_counts_buried_cable_in_the_denominator_only():
    exposed = np.array([[0, 40], [60, 100]])  # 20 m buried in the middle
    observed = np.array([[20, 40], [60, 100]])  # every exposed metre after the first find
    assert observation_efficiency(observed, exposed, 20.0, 100.0) == pytest.approx(1.0)
    # 60 m seen of the 80 m after the first find: perfect tracking scores 1 - the buried share.
    assert efficiency_all_cable(observed, 20.0, 100.0) == pytest.approx(60 / 80)
    assert efficiency_all_cable(observed, None, 100.0) == 0.0


def test_efficiency_never_observed_is_zero():
    assert observation_efficiency(np.zeros((0, 2)), np.array([[0, 10]]), None, 10.0) == 0.0


def test_footprint_intervals_on_straight_cable():
    s = np.arange(0, 10.0001, 0.1)
    cable = np.column_stack([s, np.zeros_like(s)])
    quad = np.array([[2.0, -1], [4.0, -1], [4.0, 1], [2.0, 1]])
    iv = footprint_intervals(s, cable, quad)
    assert len(iv) == 1
    assert iv[0, 0] == pytest.approx(2.0, abs=0.06) and iv[0, 1] == pytest.approx(4.0, abs=0.06)
    assert len(footprint_intervals(s, cable, quad + [0, 5])) == 0


def test_footprint_intervals_split_on_subset_gaps():
    s = np.arange(0, 10.0001, 0.1)
    cable = np.column_stack([s, np.zeros_like(s)])
    keep = (s < 3) | (s > 6)  # a caller passing only nearby samples leaves an arc gap
    quad = np.array([[-1.0, -1], [11.0, -1], [11.0, 1], [-1.0, 1]])
    iv = footprint_intervals(s[keep], cable[keep], quad, spacing_m=0.1)
    assert len(iv) == 2
    assert iv[0, 1] < 3.1 and iv[1, 0] > 5.9


# --- metrics beyond eq. (3) ------------------------------------------------------------------------


def test_late_first_find_scores_high_in_eq3_and_low_in_coverage():
    from auvsim.metrics import coverage

    exposed = np.array([[0.0, 100.0]])
    observed = np.array([[90.0, 100.0]])  # first found at 90 % of the way, then everything seen
    assert observation_efficiency(observed, exposed, 90.0, 100.0) == pytest.approx(1.0)
    assert coverage(observed, exposed) == pytest.approx(0.10)


def test_coverage_counts_only_exposed_cable_once():
    from auvsim.metrics import coverage

    exposed = np.array([[0.0, 40.0], [60.0, 100.0]])  # 80 m exposed
    observed = np.array([[10.0, 30.0], [20.0, 50.0], [55.0, 70.0]])  # overlap, and buried 40-60 seen
    # exposed observed: 10-40 (30 m) + 60-70 (10 m) = 40 m of 80 m
    assert coverage(observed, exposed) == pytest.approx(0.5)
    assert coverage(np.zeros((0, 2)), exposed) == 0.0
    assert coverage(observed, np.zeros((0, 2))) == 1.0


def test_first_detection_fraction_and_distance_per_observed():
    from auvsim.metrics import distance_per_observed_m, first_detection_fraction

    assert first_detection_fraction(90.0, 100.0) == pytest.approx(0.9)
    assert first_detection_fraction(None, 100.0) is None
    assert first_detection_fraction(5.0, 0.0) is None
    assert distance_per_observed_m(300.0, 120.0) == pytest.approx(2.5)
    assert distance_per_observed_m(300.0, 0.0) is None


def test_fraction_in_band_on_hand_made_bands():
    from auvsim.metrics import fraction_in_band

    a = np.arange(0.0, 10.0, 0.1)  # 100 samples
    truth = np.column_stack([a, np.zeros_like(a)])
    st = np.array([0.0, 10.0])
    assert fraction_in_band(truth, st, [0.0, 0.0], [1.0, 1.0]) == 1.0
    # the band centre moves 4 sigma off on the second half: half the cable lies outside
    along = np.array([0.0, 4.95, 5.0, 10.0])
    mean = np.array([0.0, 0.0, 4.0, 4.0])
    assert fraction_in_band(truth, along, mean, np.ones(4)) == pytest.approx(0.5, abs=0.011)
    # 3 sigma is the edge: 2.9 sigma off is inside, 3.1 outside; k_sigma is honoured
    assert fraction_in_band(truth, st, [2.9, 2.9], [1.0, 1.0]) == 1.0
    assert fraction_in_band(truth, st, [3.1, 3.1], [1.0, 1.0]) == 0.0
    assert fraction_in_band(truth, st, [3.1, 3.1], [1.0, 1.0], k_sigma=4.0) == 1.0
    # cable beyond the band's stations is not covered by the map
    assert fraction_in_band(truth, np.array([0.0, 5.0]), [0.0, 0.0], [1.0, 1.0]) == pytest.approx(0.51, abs=0.011)
    assert fraction_in_band(np.zeros((0, 2)), st, [0.0, 0.0], [1.0, 1.0]) == 0.0
    # ... at either end, whatever the cable's normal offset
    off = truth + [0.0, 0.5]
    assert fraction_in_band(off, np.array([5.0, 12.0]), [0.5, 0.5], [1.0, 1.0]) == pytest.approx(0.5, abs=0.011)


def test_near_polyline_intervals_find_the_detected_stretch_only():
    from auvsim.metrics import near_polyline_intervals

    s = np.arange(0, 10.0001, 0.1)
    cable = np.column_stack([s, np.zeros_like(s)])
    line = np.array([[2.0, 0.05], [3.0, 0.05], [4.0, 0.05]])  # 5 cm off the cable, from x = 2 to 4
    iv = near_polyline_intervals(s, cable, line, tolerance_m=0.1, spacing_m=0.1)
    assert len(iv) == 1 and iv[0, 0] == pytest.approx(1.95, abs=1e-6) and iv[0, 1] == pytest.approx(4.05, abs=1e-6)
    # a line on a shadow 0.3 m beside the cable detects nothing, whatever the footprint holds
    assert len(near_polyline_intervals(s, cable, line + [0, 0.25], 0.1, 0.1)) == 0
    # a line crossing the cable detects only where it is near it
    cross = np.array([[5.0, -1.0], [5.0, 1.0]])
    iv = near_polyline_intervals(s, cable, cross, 0.1, 0.1)
    assert len(iv) == 1 and 4.8 < iv[0, 0] < iv[0, 1] < 5.2
    # a single point, and the default spacing
    iv = near_polyline_intervals(s, cable, np.array([[7.0, 0.0]]), 0.15)
    assert iv[0, 0] == pytest.approx(6.85, abs=1e-6) and iv[0, 1] == pytest.approx(7.15, abs=1e-6)  # 6.9-7.1 +- 0.05
    assert len(near_polyline_intervals(s, cable, np.zeros((0, 2)), 0.1)) == 0


def test_detected_and_footprint_intervals_clip_at_the_cable_ends_and_accept_either_winding():
    from auvsim.metrics import near_polyline_intervals

    s = np.arange(0, 10.0001, 0.1)
    cable = np.column_stack([s, np.zeros_like(s)])
    iv = near_polyline_intervals(s, cable, np.array([[9.0, 0.0], [11.0, 0.0]]), 0.05, 0.1)
    assert iv[0, 1] == pytest.approx(10.0) and iv[0, 0] == pytest.approx(8.95)
    iv = near_polyline_intervals(s, cable, np.array([[-1.0, 0.0], [0.5, 0.0]]), 0.05, 0.1)
    assert iv[0, 0] == pytest.approx(0.0)
    ccw = np.array([[2.0, -1], [4.0, -1], [4.0, 1], [2.0, 1]])
    for quad in (ccw, ccw[::-1]):
        iv = footprint_intervals(s, cable, quad)
        assert len(iv) == 1 and iv[0, 0] == pytest.approx(2.0, abs=0.06)


def test_coverage_of_a_short_exposed_stretch_is_not_taken_as_nothing_to_see():
    from auvsim.metrics import coverage

    exposed = np.array([[10.0, 10.5]])  # half a metre of exposed cable, never observed
    assert coverage(np.zeros((0, 2)), exposed) == 0.0
    assert coverage(np.array([[10.0, 10.25]]), exposed) == pytest.approx(0.5)


def test_empty_interval_sets_stay_two_columns_and_combine_with_others():
    empty = union_intervals(np.zeros((0, 2)))
    assert empty.shape == (0, 2)
    assert np.vstack([empty, [[1.0, 2.0]]]).shape == (1, 2)  # as a caller appending intervals does
    assert union_intervals(np.array([[3.0, 3.0], [5.0, 4.0]])).shape == (0, 2)  # empty and reversed dropped


def test_detected_stretch_on_a_two_sample_cable_gets_half_a_spacing_each_side():
    from auvsim.metrics import near_polyline_intervals

    arc = np.array([0.0, 1.0])
    cable = np.array([[0.0, 0.0], [1.0, 0.0]])
    iv = near_polyline_intervals(arc, cable, np.array([[1.0, 0.02]]), tolerance_m=0.1)  # only the second sample
    assert total_length(iv) == pytest.approx(0.5)  # half the median spacing, clipped at the cable end


def test_detected_stretch_is_split_at_a_hole_in_the_cable_samples():
    from auvsim.metrics import near_polyline_intervals

    # Samples every 0.1 m with a 0.25 m hole (a stretch the subset left out): the hole is not detected cable.
    arc = np.array([0.0, 0.1, 0.2, 0.45, 0.55, 0.65])
    cable = np.column_stack([arc, np.zeros(len(arc))])
    line = np.array([[-1.0, 0.0], [2.0, 0.0]])
    iv = near_polyline_intervals(arc, cable, line, tolerance_m=0.1, spacing_m=0.1)
    np.testing.assert_allclose(iv, [[0.0, 0.25], [0.40, 0.65]], atol=1e-12)


def test_efficiency_with_under_a_metre_left_to_observe_still_counts_what_was_missed():
    exposed = np.array([[0.0, 100.0]])
    # First seen 0.6 m before the end; nothing of the remaining 0.6 m observed: 0, not "nothing to see".
    assert observation_efficiency(np.array([[10.0, 20.0]]), exposed, 99.4, 100.0) == 0.0
    assert observation_efficiency(np.array([[99.4, 99.7]]), exposed, 99.4, 100.0) == pytest.approx(0.5)


def test_fraction_in_band_follows_a_sigma_that_changes_along_the_cable():
    from auvsim.metrics import fraction_in_band

    along = np.linspace(0.0, 10.0, 101)
    truth = np.column_stack([along, np.full_like(along, 1.0)])  # 1 m beside the band centre everywhere
    # sigma grows from 0.1 m to 1.1 m along the cable: the 3-sigma band reaches 1 m from along = 7/3 m on
    frac = fraction_in_band(truth, np.array([0.0, 10.0]), [0.0, 0.0], [0.1, 1.1])
    assert frac == pytest.approx((10.0 - 7.0 / 3.0) / 10.0, abs=0.011)


def test_a_cable_sample_between_detected_ones_but_off_the_line_splits_the_stretch():
    from auvsim.metrics import near_polyline_intervals

    arc = np.array([0.0, 0.1, 0.16, 0.23, 0.33])
    cable = np.column_stack([arc, [0.0, 0.0, 0.5, 0.0, 0.0]])  # the third sample lies 0.5 m off the line
    line = np.array([[-1.0, 0.0], [2.0, 0.0]])
    iv = near_polyline_intervals(arc, cable, line, tolerance_m=0.1, spacing_m=0.1)
    np.testing.assert_allclose(iv, [[0.0, 0.15], [0.18, 0.33]], atol=1e-12)


def test_first_detection_fraction_on_a_route_under_a_metre_long():
    from auvsim.metrics import first_detection_fraction

    assert first_detection_fraction(0.4, 0.8) == pytest.approx(0.5)


def test_fraction_in_band_of_a_band_centred_off_the_route_line_on_the_cable():
    from auvsim.metrics import fraction_in_band

    # The cable lies 2 m to port of the route line; a band centred there with sigma 0.5 m holds it all,
    # one centred 2 m to starboard holds none of it.
    a = np.arange(0.0, 10.0, 0.1)
    truth = np.column_stack([a, np.full_like(a, 2.0)])
    st = np.array([0.0, 10.0])
    assert fraction_in_band(truth, st, [2.0, 2.0], [0.5, 0.5]) == 1.0
    assert fraction_in_band(truth, st, [-2.0, -2.0], [0.5, 0.5]) == 0.0


def test_nothing_detected_is_an_empty_two_column_interval_set():
    from auvsim.metrics import near_polyline_intervals

    s = np.arange(0, 10.0001, 0.1)
    cable = np.column_stack([s, np.zeros_like(s)])
    for iv in (
        near_polyline_intervals(s, cable, np.zeros((0, 2)), 0.1),  # no detected points
        near_polyline_intervals(s[:0], cable[:0], np.array([[1.0, 0.0]]), 0.1),  # no cable samples
        near_polyline_intervals(s, cable, np.array([[1.0, 5.0], [2.0, 5.0]]), 0.1),  # a line far off the cable
    ):
        assert iv.shape == (0, 2)
        assert union_intervals(np.vstack([iv, [[1.0, 2.0]]])).shape == (1, 2)


def test_points_in_a_turned_footprint_are_those_inside_its_rectangle():
    from auvsim.metrics import points_in_quad

    # A 3 m x 2 m footprint turned by 35 degrees, centred off the origin; either winding.
    heading = np.radians(35.0)
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    centre = np.array([4.0, -1.5])
    corners = np.array([[-1.5, -1.0], [1.5, -1.0], [1.5, 1.0], [-1.5, 1.0]]) @ rot.T + centre
    p = np.random.default_rng(5).uniform(-1.0, 9.0, (4000, 2)) - [0.0, 5.0]
    local = (p - centre) @ rot  # the points in the footprint's own axes
    want = (np.abs(local[:, 0]) <= 1.5) & (np.abs(local[:, 1]) <= 1.0)
    assert 100 < want.sum() < 3900
    for quad in (corners, corners[::-1]):
        np.testing.assert_array_equal(points_in_quad(p, quad), want)
