"""Prior models: the as-laid record's offset, shape, correlated error and stretch; reproducibility; CLI errors."""

import numpy as np
import pytest

from auvsim.config import DisplacementConfig
from auvsim.routes import DISPLACEMENT_FRACTION, Route, reference_route
from auvsim.routes.prior import (
    centred_se_error,
    combine_error_terms,
    efold_length_m,
    gp_lateral_error,
    local_line_smooth,
    make_prior,
    prior_error_m,
)


def _wavy_route(depth_m=15.0, u=1.5, amp_m=1.0, wavelength_m=20.0, length_m=150.0) -> Route:
    """A straight route with a short meander: the kind an as-laid record does not hold."""
    x = np.arange(0.0, length_m + 1e-9, 0.1)
    y = amp_m * np.sin(2 * np.pi * x / wavelength_m)
    pts = np.column_stack([x - length_m / 2, y, np.zeros_like(x)])
    return Route("wavy", pts, np.zeros((0, 2)), depth_m, u, path_id=None)


def _as_laid(**kw) -> DisplacementConfig:
    return DisplacementConfig(prior_model="as_laid", **kw)


@pytest.mark.parametrize("level", ["low", "medium", "high"])
def test_as_laid_mean_offset_is_the_level_and_the_side_matches_the_paper_model(level):
    r = reference_route(4)
    u = r.initial_uncertainty_m
    for trial in range(4):
        paper = make_prior(r, DisplacementConfig(level=level, trial=trial))
        laid = make_prior(r, _as_laid(level=level, trial=trial))
        err = prior_error_m(r, laid)
        assert abs(np.mean(err)) == pytest.approx(DISPLACEMENT_FRACTION[level] * u, abs=0.02 * u)
        assert np.sign(np.mean(err)) == np.sign(paper.displacement_m) == np.sign(laid.displacement_m)
        assert laid.displacement_m == pytest.approx(paper.displacement_m)
        # The stated sigma is the record's actual accuracy: at 15 m depth the unresolved meander exceeds U / 3.
        assert np.allclose(laid.sigma_m, np.hypot(laid.offset_sigma_m, laid.local_sigma_m))
        assert np.all(laid.sigma_m > u / 3.0)


def test_as_laid_record_drops_the_short_meander_the_paper_prior_keeps():
    r = _wavy_route()
    paper = prior_error_m(r, make_prior(r, DisplacementConfig(level="low")))
    # error 0: only the record's smoothing differs from the truth
    laid = prior_error_m(r, make_prior(r, _as_laid(level="low", as_laid_error_frac=0.0)))
    # the paper prior follows the 1 m meander to its <= 0.03 U shape error
    assert np.std(paper) < 0.06
    # the as-laid record is ~straight, so the prior misses the meander: error std ~ amp / sqrt(2)
    assert np.std(laid) == pytest.approx(1.0 / np.sqrt(2), rel=0.1)
    # with no smoothing and no error it is the displaced truth again
    same = prior_error_m(r, make_prior(r, _as_laid(level="low", as_laid_error_frac=0.0, as_laid_smoothing_depths=0.0)))
    assert np.std(same) < 1e-6 and abs(np.mean(same)) == pytest.approx(0.3 * 1.5)


def test_local_line_smooth_keeps_lines_and_tends_to_the_least_squares_line():
    x = np.arange(0.0, 100.0, 1.0)
    line = 0.3 * x - 2.0
    np.testing.assert_allclose(local_line_smooth(x, line, 10.0), line, atol=1e-9)  # ends not flattened
    rng = np.random.default_rng(0)
    y = line + rng.normal(0, 1, len(x))
    fit = np.polyval(np.polyfit(x, y, 1), x)
    np.testing.assert_allclose(local_line_smooth(x, y, 1e5), fit, atol=1e-6)
    np.testing.assert_array_equal(local_line_smooth(x, y, 0.0), y)
    # a 20 m sine is nearly removed by a 15 m kernel, a 1000 m one kept
    short = np.sin(2 * np.pi * x / 20.0)
    inner = slice(30, 70)  # two kernel widths from the ends, where the local line extrapolates
    assert np.std(local_line_smooth(x, short, 15.0)[inner]) < 0.05 * np.std(short)
    long = np.sin(2 * np.pi * x / 1000.0)
    np.testing.assert_allclose(local_line_smooth(x, long, 15.0), long, atol=0.01)


def test_gp_error_has_the_configured_std_and_correlation_length():
    a = np.arange(0.0, 200.0, 1.0)
    ell = 20.0
    draws = np.array([gp_lateral_error(np.random.default_rng(s), a, 2.0, ell) for s in range(400)])
    assert np.std(draws) == pytest.approx(2.0, rel=0.06)
    i, j = 50, 50 + int(ell)
    corr = np.corrcoef(draws[:, i], draws[:, j])[0, 1]
    assert corr == pytest.approx(np.exp(-0.5), abs=0.08)  # squared exponential at one length
    far = np.corrcoef(draws[:, i], draws[:, i + 100])[0, 1]
    assert abs(far) < 0.15
    assert np.all(gp_lateral_error(np.random.default_rng(0), a, 0.0, ell) == 0.0)


def test_as_laid_error_scales_with_u_and_correlation_with_depth():
    r = reference_route(5)  # depth 15 m, U 1.5 m

    def resid_std(**kw):
        errs = [
            prior_error_m(r, make_prior(r, _as_laid(trial=t, as_laid_smoothing_depths=0.0, **kw))) for t in range(8)
        ]
        return float(np.mean([np.std(e) for e in errs]))

    base = resid_std()
    assert 0.5 * 0.5 < base < 1.2 * 0.5  # U / 3 = 0.5 m, minus what the route mean takes
    assert resid_std(as_laid_error_frac=2.0 / 3.0) == pytest.approx(2 * base, rel=1e-6)
    assert resid_std(as_laid_error_frac=0.0) < 1e-9
    # correlated over 100 depths (1.5 km) the error is nearly all route mean, which the level replaces
    assert resid_std(as_laid_correlation_depths=100.0) < 0.1 * base


def test_as_laid_stretch_scales_the_along_extent():
    r = reference_route(2)
    a_truth = r.truth_frame.to_cable(r.points_enu_m[:, :2])[:, 0]
    extents = []
    for t in range(6):
        p = make_prior(r, _as_laid(trial=t, as_laid_stretch_frac=0.2))
        a = r.truth_frame.to_cable(p.points_enu_m)[:, 0]
        extents.append(np.ptp(a) / np.ptp(a_truth))
    assert all(0.8 - 1e-3 <= e <= 1.2 + 1e-3 for e in extents)
    assert np.ptp(extents) > 0.05  # drawn per trial
    p0 = make_prior(r, _as_laid(trial=0))
    assert np.ptp(r.truth_frame.to_cable(p0.points_enu_m)[:, 0]) == pytest.approx(np.ptp(a_truth), rel=0.01)


def test_as_laid_prior_is_reproducible_and_seeded():
    r = reference_route(3)
    a = make_prior(r, _as_laid(trial=2, as_laid_stretch_frac=0.05), seed=7).points_enu_m
    b = make_prior(r, _as_laid(trial=2, as_laid_stretch_frac=0.05), seed=7).points_enu_m
    c = make_prior(r, _as_laid(trial=2, as_laid_stretch_frac=0.05), seed=8).points_enu_m
    d = make_prior(r, _as_laid(trial=3, as_laid_stretch_frac=0.05), seed=7).points_enu_m
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c) and not np.allclose(a, d)


def test_default_prior_model_is_the_paper_one():
    r = reference_route(1)
    np.testing.assert_array_equal(
        make_prior(r, DisplacementConfig()).points_enu_m,
        make_prior(r, DisplacementConfig(prior_model="paper")).points_enu_m,
    )
    assert DisplacementConfig().prior_model == "paper"


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("displacement.prior_model=gaussian", "displacement.prior_model"),
        ("displacement.as_laid_error_frac=1.5", "displacement.as_laid_error_frac"),
        ("displacement.as_laid_correlation_depths=0", "displacement.as_laid_correlation_depths"),
        ("displacement.as_laid_smoothing_depths=-1", "displacement.as_laid_smoothing_depths"),
        ("displacement.as_laid_stretch_frac=0.9", "displacement.as_laid_stretch_frac"),
        ("displacement.as_laid_stretch_frac=big", "displacement.as_laid_stretch_frac"),
    ],
)
def test_bad_prior_knobs_are_one_line_exit_2(auvsim_cli, setting, field):
    rc, err = auvsim_cli(["run", "--set", setting])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in err


def test_paper_model_shape_error_std_and_rotation_bound():
    r = reference_route(3)  # U = 77.5 m: shape std = min(0.03 U, 1 m) = 1 m
    u = r.initial_uncertainty_m
    for t in range(3):
        err = prior_error_m(r, make_prior(r, DisplacementConfig(trial=t, rotation_end_offset_frac=0.0)))
        assert np.std(err) == pytest.approx(1.0, rel=0.02)
        assert abs(np.mean(err)) == pytest.approx(0.9 * u, rel=1e-3)
    ends = []
    for t in range(6):
        cfg = DisplacementConfig(trial=t, shape_error_frac=0.0)
        err = prior_error_m(r, make_prior(r, cfg)) - make_prior(r, cfg).displacement_m
        assert np.std(np.diff(err, 2)) < 1e-3  # a pure rotation: the error is a straight line along
        ends.append(np.max(np.abs(err)))
    # the end offset is uniform in +-0.05 U: six draws reach past half of it (0.92 of it here)
    assert max(ends) <= 0.05 * u * 1.02 and max(ends) > 0.6 * 0.05 * u
    r4 = reference_route(4)  # U = 1.5 m: shape std = 0.03 U = 4.5 cm
    err = prior_error_m(r4, make_prior(r4, DisplacementConfig(rotation_end_offset_frac=0.0)))
    assert np.std(err) == pytest.approx(0.045, rel=0.02)


@pytest.mark.parametrize(
    ("path", "model"), [(4, "as_laid"), (5, "as_laid"), (3, "as_laid"), (3, "paper"), (4, "paper")]
)
def test_stated_local_error_matches_the_realised_error(path, model):
    """What the prior says about its error (local sigma, correlation) is what its draws show."""
    r = reference_route(path)
    stds, lens = [], []
    for trial in range(6):
        p = make_prior(r, DisplacementConfig(prior_model=model, level="medium", trial=trial))
        local = prior_error_m(r, p)
        local = local - local.mean()
        stds.append(np.std(local))
        lens.append(efold_length_m(local, 1.0))
    assert float(p.local_sigma_m[0]) == pytest.approx(float(np.sqrt(np.mean(np.square(stds)))), rel=0.35)
    # The stated correlation length may err short (more conservative), never long by more than 30 %.
    assert p.correlation_m <= 1.3 * float(np.median(lens))
    assert p.correlation_m >= 0.3 * float(np.median(lens))


def test_combine_error_terms_folds_long_terms_into_the_offset_and_weights_lengths():
    off, loc, length = combine_error_terms([(3.0, 100.0), (4.0, 500.0), (1.0, 10.0), (1.0, 30.0)], 100.0)
    assert off == pytest.approx(5.0)  # the 500 m term is common over a 100 m route
    assert loc == pytest.approx(np.sqrt(2.0))
    assert length == pytest.approx(1.0 / (0.5 / 10.0 + 0.5 / 30.0))
    assert combine_error_terms([(2.0, 50.0), (0.0, 5.0)], 50.0) == (2.0, 0.0, 50.0)


def test_efold_length_of_an_exponential_series():
    rng = np.random.default_rng(3)
    x = np.zeros(20000)
    rho = np.exp(-1.0 / 8.0)
    for k in range(1, len(x)):
        x[k] = rho * x[k - 1] + rng.normal()
    assert efold_length_m(x, 0.5) == pytest.approx(4.0, rel=0.25)
    assert efold_length_m(np.ones(10), 2.0) == 2.0


def test_centred_gp_error_keeps_only_what_varies_along_the_route():
    """The record replaces the GP's route mean by the displacement: a 775 m-correlated error over 101 m is
    nearly all offset (a few percent of its std is local), a 15 m-correlated one over 150 m nearly all local."""
    long_rms, long_len = centred_se_error(25.8, 775.0, 101.0)
    assert long_rms < 0.05 * 25.8 and long_len > 10.0
    short_rms, short_len = centred_se_error(0.5, 15.0, 150.0)
    assert short_rms == pytest.approx(0.5, rel=0.15)
    assert short_len == pytest.approx(np.sqrt(2.0) * 15.0, rel=0.25)
    # Against draws: the centred sample's RMS matches.
    rng = np.random.default_rng(0)
    a = np.arange(0.0, 150.0, 1.0)
    draws = [gp_lateral_error(rng, a, 0.5, 15.0) for _ in range(200)]
    rms = np.sqrt(np.mean([np.mean((d - d.mean()) ** 2) for d in draws]))
    assert rms == pytest.approx(short_rms, rel=0.1)


@pytest.mark.parametrize("path", [1, 4])
def test_paper_prior_states_u_over_3_split_into_offset_and_local(path):
    r = reference_route(path)
    u = r.initial_uncertainty_m
    p = make_prior(r, DisplacementConfig())
    assert np.allclose(p.sigma_m, u / 3.0)
    assert float(np.hypot(p.offset_sigma_m, p.local_sigma_m[0])) == pytest.approx(u / 3.0)
    # The local part: shape error std min(0.03 U, 1 m) and the rotation's RMS 0.05 U / 3.
    assert float(p.local_sigma_m[0]) == pytest.approx(np.hypot(min(0.03 * u, 1.0), 0.05 * u / 3.0))
