"""Observation efficiency (eq. 3) on hand-made interval cases."""

import numpy as np
import pytest

from auvsim.metrics import (
    footprint_intervals,
    intersect_intervals,
    observation_efficiency,
    total_length,
    union_intervals,
)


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
