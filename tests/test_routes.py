"""Reference routes match Tables I/II; priors are displaced as the paper says."""

import numpy as np
import pytest

from auvsim.config import DisplacementConfig
from auvsim.routes import DISPLACEMENT_FRACTION, REFERENCE_ROUTES, make_prior, reference_route


@pytest.mark.parametrize("path", list(REFERENCE_ROUTES))
def test_reference_route_matches_tables(path):
    spec = REFERENCE_ROUTES[path]
    r = reference_route(path, seed=0)
    assert abs(r.along_length_m - spec.along_length_m) / spec.along_length_m < 0.01
    assert len(r.buried_intervals_m) == spec.buried_sections
    assert abs(100 * r.buried_fraction - spec.buried_percent) <= 0.5
    assert r.min_bend_radius_m >= 1.5
    assert np.max(np.diff(r.arc_m)) <= 0.1 + 1e-9
    # Buried sections are disjoint, inside the route, and of varied length.
    iv = r.buried_intervals_m
    assert np.all(iv[:, 1] > iv[:, 0]) and np.all(iv[1:, 0] > iv[:-1, 1])
    assert iv[0, 0] > 0 and iv[-1, 1] < r.length_m
    if len(iv) > 1:
        assert np.ptp(iv[:, 1] - iv[:, 0]) > 0.5


@pytest.mark.parametrize("seed", [1, 7, 42])
def test_bend_radius_holds_for_other_seeds_and_tighter_limits(seed):
    r = reference_route(3, seed=seed, bend_radius_m=6.0)
    assert r.min_bend_radius_m >= 6.0


def test_no_loops_along_axis():
    for p in REFERENCE_ROUTES:
        r = reference_route(p)
        a = r.truth_frame.to_cable(r.points_enu_m[:, :2])[:, 0]
        assert np.all(np.diff(a) > 0)


def test_same_seed_same_route_different_seed_differs():
    a, b, c = reference_route(2, seed=3), reference_route(2, seed=3), reference_route(2, seed=4)
    np.testing.assert_array_equal(a.points_enu_m, b.points_enu_m)
    np.testing.assert_array_equal(a.buried_intervals_m, b.buried_intervals_m)
    assert a.points_enu_m.shape != c.points_enu_m.shape or not np.allclose(a.points_enu_m, c.points_enu_m)


def test_longer_buried_stretches_on_shallow_paths():
    deep = max(np.max(np.diff(reference_route(p).buried_intervals_m, axis=1)) for p in (1, 2, 3))
    shallow = min(np.max(np.diff(reference_route(p).buried_intervals_m, axis=1)) for p in (4, 5))
    assert shallow > deep


@pytest.mark.parametrize("level", ["low", "medium", "high"])
def test_prior_displacement_means(level):
    frac = DISPLACEMENT_FRACTION[level]
    for path in (1, 4):
        r = reference_route(path)
        u = r.initial_uncertainty_m
        frame = r.truth_frame
        offsets = []
        for trial in range(5):
            prior = make_prior(r, DisplacementConfig(level=level, trial=trial))
            an_p = frame.to_cable(prior.points_enu_m)
            an_t = frame.to_cable(r.points_enu_m[:, :2])
            truth_at = np.interp(an_p[:, 0], an_t[:, 0], an_t[:, 1])
            lateral = an_p[:, 1] - truth_at
            offsets.append(np.mean(np.abs(lateral.mean())))
            assert np.allclose(prior.sigma_m, u / 3)
            # The shape differs from the truth's: the offset is not constant.
            assert np.std(lateral) > 0
        np.testing.assert_allclose(offsets, frac * u, rtol=0.02)


def test_prior_side_and_shape_come_from_the_trial():
    r = reference_route(1)
    sides = {np.sign(make_prior(r, DisplacementConfig(trial=t)).displacement_m) for t in range(10)}
    assert sides == {-1.0, 1.0}
    a = make_prior(r, DisplacementConfig(trial=0)).points_enu_m
    b = make_prior(r, DisplacementConfig(trial=0)).points_enu_m
    np.testing.assert_array_equal(a, b)


def test_is_buried_is_start_inclusive_end_exclusive_over_overlapping_and_unsorted_intervals():
    import dataclasses

    r = dataclasses.replace(
        reference_route(1, seed=0), buried_intervals_m=np.array([[30.0, 40.0], [5.0, 10.0], [8.0, 12.0], [50.0, 50.0]])
    )
    s = np.array([-1.0, 4.999, 5.0, 9.0, 10.0, 11.999, 12.0, 29.0, 30.0, 39.999, 40.0, 50.0, 1e9, np.nan])
    want = [False, False, True, True, True, True, False, False, True, True, False, False, False, False]
    np.testing.assert_array_equal(r.is_buried(s), want)
    assert r.is_buried(np.zeros((2, 3))).shape == (2, 3)
    assert not dataclasses.replace(r, buried_intervals_m=np.zeros((0, 2))).is_buried(s).any()
