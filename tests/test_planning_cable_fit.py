"""Cable point memory: the local fit that gives a tracker record's line its point and bearing."""

import numpy as np
import pytest

from auvsim.planning.cable_fit import CablePointMemory


def _feed(mem, a, n):
    for ai, ni in zip(a, n, strict=True):
        mem.add(np.array([[ai, ni]]))


def test_one_point_or_a_short_span_fixes_no_bearing():
    mem = CablePointMemory(3.0)
    assert mem.fit() is None
    mem.add(np.array([[0.0, 1.0]]))
    assert mem.fit() is None  # a tracker record is one point
    mem.add(np.array([[0.2, 1.0]]))
    assert mem.fit() is None  # 0.2 m of span: below MIN_SPAN_M
    mem.add(np.array([[0.4, 1.0]]))
    point, bearing = mem.fit()
    np.testing.assert_allclose(point, [0.4, 1.0], atol=1e-9)
    assert bearing == pytest.approx(0.0, abs=1e-9)


def test_straight_cable_gives_its_bearing_and_the_point_at_the_newest_along():
    mem = CablePointMemory(3.0)
    a = np.arange(0.0, 2.0, 0.25)
    _feed(mem, a, 0.5 + np.tan(np.radians(20.0)) * a)
    point, bearing = mem.fit()
    assert np.degrees(bearing) == pytest.approx(20.0, abs=1e-6)
    np.testing.assert_allclose(point, [a[-1], 0.5 + np.tan(np.radians(20.0)) * a[-1]], atol=1e-9)
    p2, _ = mem.fit(a_m=10.0)
    assert p2[1] == pytest.approx(0.5 + np.tan(np.radians(20.0)) * 10.0)


def test_in_a_bend_the_tangent_at_the_newest_point_does_not_lag():
    # A 12 m radius bend: the chord over a 3 m window lags the tangent at its end by ~7 deg; the fit must not.
    r = 12.0
    theta = np.arange(0.0, 0.6, 0.25 / r)
    a, n = r * np.sin(theta), r * (1.0 - np.cos(theta))
    mem = CablePointMemory(3.0)
    _feed(mem, a, n)
    point, bearing = mem.fit()
    assert np.degrees(bearing) == pytest.approx(np.degrees(theta[-1]), abs=1.0)
    assert point[1] == pytest.approx(n[-1], abs=0.01)
    # A line through the same window is off by several degrees: the quadratic is what removes the lag.
    sel = np.abs(a - a[-1]) <= 3.0
    chord = np.degrees(np.arctan(np.polyfit(a[sel], n[sel], 1)[0]))
    assert abs(chord - np.degrees(theta[-1])) > 3.0


def test_points_beyond_the_window_are_forgotten():
    mem = CablePointMemory(2.0)
    _feed(mem, np.arange(0.0, 3.0, 0.25), np.zeros(12))  # an old stretch along n = 0
    _feed(mem, np.arange(10.0, 11.0, 0.25), 5.0 + 0.5 * np.arange(4) * 0.25)  # after a gap, n = 5 + 0.5 (a - 10)
    assert mem.points_an[:, 0].min() >= 10.0 - 1e-9
    point, bearing = mem.fit()
    assert np.tan(bearing) == pytest.approx(0.5, abs=1e-6) and point[1] == pytest.approx(5.0 + 0.5 * 0.75)
    mem.clear()
    assert mem.fit() is None and len(mem.points_an) == 0


def test_a_fit_steeper_than_a_cable_along_the_frame_is_refused():
    mem = CablePointMemory(3.0)
    _feed(mem, np.array([0.0, 0.2, 0.4, 0.6]), np.array([0.0, 1.0, 2.0, 3.0]))  # 79 deg to the frame
    assert mem.fit() is None


def test_noise_of_a_tracker_record_moves_the_bearing_by_about_a_degree():
    rng = np.random.default_rng(3)
    a = np.arange(0.0, 3.0, 0.25)
    errs = []
    for _ in range(200):
        mem = CablePointMemory(3.0)
        _feed(mem, a, 0.01 * rng.standard_normal(len(a)))  # the manual's ~1 cm reading scatter
        errs.append(np.degrees(mem.fit()[1]))
    assert np.std(errs) < 1.5


def test_window_must_be_positive():
    with pytest.raises(ValueError, match="window_m"):
        CablePointMemory(0.0)


def test_a_short_window_is_fitted_by_a_line_so_the_scatter_stays_small():
    # 1 m of records (below half the window): a quadratic through them would amplify the scatter ~4x.
    rng = np.random.default_rng(4)
    a = np.arange(0.0, 1.01, 1.0 / 6.0)
    errs = []
    for _ in range(200):
        mem = CablePointMemory(3.0)
        _feed(mem, a, 0.01 * rng.standard_normal(len(a)))
        errs.append(np.degrees(mem.fit()[1]))
    assert np.std(errs) < 1.2


def test_six_points_over_half_the_window_are_enough_for_the_curvature():
    r = 12.0
    theta = np.linspace(0.3, 0.3 + 1.7 / r, 6)  # 6 points over 1.58 m (> half the window) of a 12 m bend
    mem = CablePointMemory(3.0)
    _feed(mem, r * np.sin(theta), r * (1.0 - np.cos(theta)))
    assert np.degrees(mem.fit()[1]) == pytest.approx(np.degrees(theta[-1]), abs=0.3)


def test_after_clear_the_memory_fills_and_fits_again():
    mem = CablePointMemory(3.0)
    _feed(mem, np.arange(0.0, 2.0, 0.25), np.zeros(8))
    mem.clear()
    _feed(mem, np.arange(5.0, 6.0, 0.25), 0.1 * np.arange(4) * 0.25)
    assert np.tan(mem.fit()[1]) == pytest.approx(0.1, abs=1e-9)
