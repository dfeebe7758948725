"""Prior cable maps: the paper's displaced-truth prior and an as-laid record with a correlated lateral error.

Both models displace the prior by the level's fraction of the initial uncertainty U (30 / 60 / 90 %,
paper Sec. III) as the *mean* lateral offset from the truth, on a side drawn per trial; they differ
in what lies on top of that offset:

- ``paper``: the truth itself, rotated slightly and given a smooth shape error of std
  ``min(shape_error_frac * U, shape_error_max_m)`` (<= 1 m). The prior therefore carries the true
  cable's meander, which is how the paper builds its priors ("various displacements are added to
  generate prior cable paths").
- ``as_laid``: what a cable-lay record holds. The record is the truth smoothed by a Gaussian-weighted
  local straight line of 1-sigma ``as_laid_smoothing_depths * depth`` (a ship's track and touchdown
  estimate do not resolve metre-scale meander on the seabed), plus a zero-mean squared-exponential
  Gaussian-process lateral error of std ``as_laid_error_frac * U`` and correlation length
  ``as_laid_correlation_depths * depth``, whose route mean is replaced by the level's offset, and an
  optional along-track stretch.

Sources and what is derived. Paper Sec. I (citing its ref. [3]): mapped cable routes are uncertain
by 5-10 % of water depth because of currents during the lay; the project reads U = 10 % of depth as
the 3-sigma half-width (routes/reference.py), so the error's 1-sigma default is U / 3. No published along-route
correlation length or smoothing scale of as-laid cable records was found; both defaults are DERIVED
from a named model, not quoted: the touchdown point lags the lay vessel by the suspended cable's
horizontal extent (the layback), which for a surface lay is of the order of the water depth, so the
touchdown error (current acting on the suspended span) and the record's resolution of the seabed
shape both vary over about one water depth. They are knobs so that a user with survey data can set them.
"""

from __future__ import annotations

import numpy as np

from auvsim.cable_frame import CableFrame
from auvsim.config import DisplacementConfig
from auvsim.geometry.polyline import resample_polyline
from auvsim.routes.reference import _meander
from auvsim.routes.route import PriorMap, Route

# Prior displacement per level, as a fraction of the initial uncertainty U (the paper: 30 / 60 / 90 %).
DISPLACEMENT_FRACTION = {"low": 0.3, "medium": 0.6, "high": 0.9}

_SALT = 0x9210  # keeps prior draws independent of the route geometry's generator


def prior_rng(route: Route, cfg: DisplacementConfig, seed: int) -> np.random.Generator:
    """The prior's generator: run seed, path, level and trial (the same for both models)."""
    level_idx = list(DISPLACEMENT_FRACTION).index(cfg.level)
    return np.random.default_rng([seed, route.path_id or 0, level_idx, cfg.trial, _SALT])


def make_prior(route: Route, cfg: DisplacementConfig, seed: int = 0) -> PriorMap:
    """The prior map of `cfg.prior_model`, reproducible from the run seed, path, level and trial."""
    rng = prior_rng(route, cfg, seed)
    u = route.initial_uncertainty_m
    frame = route.truth_frame
    pts = resample_polyline(route.points_enu_m[:, :2], cfg.node_spacing_m)
    an = frame.to_cable(pts)
    a, n = an[:, 0], an[:, 1]
    side = rng.choice([-1.0, 1.0])
    offset = side * DISPLACEMENT_FRACTION[cfg.level] * u
    rotation_sigma = shape_sigma = shape_corr = None
    if cfg.prior_model == "as_laid":
        a_new, n_new = as_laid_record(rng, a, n, u, route.depth_m, cfg, offset)
        offset_sigma, local_sigma, corr = as_laid_stated_error(a, n, u, route.depth_m, cfg)
        sigma = float(np.hypot(offset_sigma, local_sigma))
    else:
        a_new, n_new = a, n + paper_lateral_error(rng, a, u, cfg, offset)
        offset_sigma, local_sigma, corr = paper_stated_error(a, u, cfg)
        sigma = u / 3.0
        rotation_sigma, shape_sigma, shape_corr = paper_stated_rigid_error(a, u, cfg)
    prior_xy = frame.to_world(np.column_stack([a_new, n_new]))
    return PriorMap(
        points_enu_m=prior_xy,
        sigma_m=np.full(len(prior_xy), sigma),
        frame=CableFrame.from_points(prior_xy),
        level=cfg.level,
        displacement_m=float(offset),
        initial_uncertainty_m=u,
        offset_sigma_m=offset_sigma,
        local_sigma_m=np.full(len(prior_xy), local_sigma),
        correlation_m=corr,
        rotation_sigma_rad=rotation_sigma,
        shape_sigma_m=None if shape_sigma is None else np.full(len(prior_xy), shape_sigma),
        shape_correlation_m=shape_corr,
    )


def efold_length_m(x: np.ndarray, spacing_m: float) -> float:
    """Lag at which the sample autocorrelation of `x` (uniform `spacing_m`) first drops below 1/e."""
    x = np.asarray(x, float) - float(np.mean(x))
    if len(x) < 3 or not np.any(x):
        return spacing_m
    c = np.correlate(x, x, "full")[len(x) - 1 :]
    below = np.flatnonzero(c < c[0] / np.e)
    return spacing_m * float(below[0] if len(below) else len(x))


def combine_error_terms(terms: list[tuple[float, float]], extent_m: float) -> tuple[float, float, float]:
    """(offset sigma, local sigma, e-folding length) of a sum of independent error terms (sigma, e-fold).

    A term correlated over more than the route's along extent is a route-common offset there and
    joins the first (offset) term; the rest form one exponentially correlated (Ornstein-Uhlenbeck)
    local error whose correlation length is the variance-weighted harmonic mean of theirs, which
    matches the sum's short-lag decorrelation (1 - sum(w_k d / L_k)): the mapper's OU chain then
    lets the map change between stations at least as fast as the sum of terms can.
    """
    offset_var, local = terms[0][0] ** 2, []
    for sig, length in terms[1:]:
        if sig <= 0:
            continue
        if length >= extent_m:
            offset_var += sig**2
        else:
            local.append((sig**2, max(length, 1e-6)))
    local_var = sum(v for v, _ in local)
    if local_var <= 0:
        return float(np.sqrt(offset_var)), 0.0, float(extent_m)
    inv_len = sum(v / length for v, length in local) / local_var
    return float(np.sqrt(offset_var)), float(np.sqrt(local_var)), float(1.0 / inv_len)


def paper_stated_error(a: np.ndarray, u: float, cfg: DisplacementConfig) -> tuple[float, float, float]:
    """The paper model's error as the mapper should believe it (total 1-sigma U / 3, as the paper's U).

    Terms: the displacement (route-common, U / 3: the levels are 0.9-2.7 of it), the rotation (a
    ramp whose end offset is uniform in +/- rotation_end_offset_frac U: RMS over the route frac U / 3,
    correlated over the route's half-length) and the shape error (std min(frac U, max), a sum of
    sinusoids whose autocorrelation cos(2 pi d / lambda) falls to 1/e at 0.19 of the shortest
    wavelength). The offset takes what the local terms leave of (U / 3)**2.
    """
    extent = float(np.ptp(a)) if len(a) else 0.0
    rot = cfg.rotation_end_offset_frac * u / 3.0
    shape = min(cfg.shape_error_frac * u, cfg.shape_error_max_m)
    shape_len = float(np.arccos(1.0 / np.e) / (2.0 * np.pi)) * cfg.shape_wavelength_min_m
    _, local, corr = combine_error_terms([(0.0, extent), (rot, 0.5 * extent), (shape, shape_len)], extent)
    offset = float(np.sqrt(max((u / 3.0) ** 2 - local**2, (0.5 * u / 3.0) ** 2)))
    return offset, local, corr


def paper_stated_rigid_error(a: np.ndarray, u: float, cfg: DisplacementConfig) -> tuple[float, float, float]:
    """(rotation 1-sigma [rad], shape 1-sigma [m], shape e-folding length [m]) of the paper model's error.

    The rotation is drawn uniform in +/- atan(rotation_end_offset_frac U / half-length) (`paper_lateral_error`):
    1-sigma that bound / sqrt(3). Stated as one variable it keeps its correlation over the whole route, which
    the single Ornstein-Uhlenbeck local term of `paper_stated_error` (correlation length the harmonic mean of
    the rotation's and the short shape error's) does not: there a 300 m ramp looks like ~30 independent
    pieces and the rotation seems known to a few mrad. What is left locally is the shape error alone.
    """
    half = max(0.5 * float(np.ptp(a)) if len(a) else 0.0, 1e-9)
    rotation = float(np.arctan(cfg.rotation_end_offset_frac * u / half) / np.sqrt(3.0))
    shape = min(cfg.shape_error_frac * u, cfg.shape_error_max_m)
    shape_len = float(np.arccos(1.0 / np.e) / (2.0 * np.pi)) * cfg.shape_wavelength_min_m
    return rotation, float(shape), shape_len


def as_laid_stated_error(
    a: np.ndarray, n: np.ndarray, u: float, depth_m: float, cfg: DisplacementConfig
) -> tuple[float, float, float]:
    """The as-laid record's error as a consistent survey statement would give it.

    Terms: the displacement (route-common, U / 3), the Gaussian-process lay error less its route
    mean (`centred_se_error`: the record replaces that mean by the displacement) and the
    meander the record does not resolve (truth minus its smoothed record). The last is stated as
    ONE route-level RMS and e-folding length, what a surveyor comparing records with inspection
    surveys of similar seabed would quote; per-station values would hand the mapper the truth.
    At 15 m depth this term (RMS ~1-1.3 m on paths 4-5) is larger than U / 3 = 0.5 m itself.
    The along stretch (off by default) is not included.
    """
    extent = float(np.ptp(a)) if len(a) else 0.0
    terms = [
        (u / 3.0, extent),
        centred_se_error(cfg.as_laid_error_frac * u, cfg.as_laid_correlation_depths * depth_m, extent),
    ]
    smoothing_m = cfg.as_laid_smoothing_depths * depth_m
    if smoothing_m > 0 and len(a) > 2:
        grid, n_g, rec_g = smoothed_record(a, n, smoothing_m)
        resid = rec_g - n_g
        terms.append((float(np.std(resid)), efold_length_m(resid, float(grid[1] - grid[0]))))
    return combine_error_terms(terms, extent)


def centred_se_error(std_m: float, correlation_m: float, extent_m: float, n: int = 201) -> tuple[float, float]:
    """(RMS, e-folding length) of a squared-exponential GP after its mean over the route is removed.

    The as-laid record replaces the error's route mean by the displacement level, so only the part
    of the GP that varies along the route is local error: with a correlation length of one water
    depth (775 m) over a 100-300 m route that is a few percent of its variance; at 15 m depth over
    150 m it is nearly all of it. Computed on `n` stations from the centred covariance H K H.
    """
    if std_m <= 0 or extent_m <= 0:
        return 0.0, max(extent_m, 1e-6)
    x = np.linspace(0.0, extent_m, n)
    k = std_m**2 * np.exp(-((x[:, None] - x[None, :]) ** 2) / (2.0 * correlation_m**2))
    c = k - k.mean(axis=0)[None, :] - k.mean(axis=1)[:, None] + k.mean()
    var = np.clip(np.diag(c), 1e-30, None)
    rms = float(np.sqrt(np.mean(var)))
    # Correlation at each lag averaged over the route (a tilt-like residual has no variance mid-route).
    rho = c / np.sqrt(var[:, None] * var[None, :])
    corr = np.array([np.mean(np.diagonal(rho, lag)) for lag in range(n)])
    below = np.flatnonzero(corr < 1.0 / np.e)
    length = float(x[below[0]]) if len(below) else extent_m
    return rms, length


def smoothed_record(a: np.ndarray, n: np.ndarray, smoothing_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(uniform along grid, truth normal on it, the record's smoothed normal on it)."""
    order = np.argsort(a)
    a_s, n_s = a[order], n[order]
    # Uniform along grid for the smoother (the truth is resampled in arc length, not along).
    h = max(float(np.median(np.diff(a_s))), 1e-6)
    grid = np.arange(a_s[0], a_s[-1] + 0.5 * h, h)
    n_g = np.interp(grid, a_s, n_s)
    return grid, n_g, local_line_smooth(grid, n_g, smoothing_m)


def paper_lateral_error(
    rng: np.random.Generator, a: np.ndarray, u: float, cfg: DisplacementConfig, offset: float
) -> np.ndarray:
    """Offset + small rotation + smooth shape error (std <= min(0.03 U, 1 m)) added to the true normal."""
    half = max(0.5 * (a.max() - a.min()), 1e-9)
    theta = rng.uniform(-1, 1) * np.arctan(cfg.rotation_end_offset_frac * u / half)
    rot = np.tan(theta) * a
    shape_std = min(cfg.shape_error_frac * u, cfg.shape_error_max_m)
    shape = _meander(rng, a - a.min(), shape_std, cfg.shape_wavelength_min_m, cfg.shape_wavelength_max_m, 3)
    if len(a) > 2:
        # _meander removes tilt over its own support; this also removes any residual mean.
        shape -= shape.mean()
    return offset + (rot - rot.mean()) + shape


def local_line_smooth(x: np.ndarray, y: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian-weighted local linear regression of y(x) on a uniform grid, evaluated at every x.

    Unlike a plain Gaussian filter it does not flatten a sloped route at the ends, and as `sigma`
    grows it tends to the straight least-squares line through all points.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if sigma <= 0 or len(x) < 3:
        return y.copy()
    h = float(np.median(np.diff(x)))
    s = sigma / max(h, 1e-12)
    xc = x - x.mean()
    from scipy.ndimage import gaussian_filter1d  # here, not at the top: `import auvsim` stays free of scipy.ndimage

    def g(v: np.ndarray) -> np.ndarray:
        return gaussian_filter1d(v, s, mode="constant", cval=0.0, truncate=4.0)

    s0 = g(np.ones_like(x))
    mx, my = g(xc) / s0, g(y) / s0
    var_x = np.maximum(g(xc * xc) / s0 - mx * mx, 1e-12)
    beta = (g(xc * y) / s0 - mx * my) / var_x
    return my + beta * (xc - mx)


def gp_lateral_error(rng: np.random.Generator, a: np.ndarray, std_m: float, correlation_m: float) -> np.ndarray:
    """A squared-exponential Gaussian-process sample (std, correlation length) at along positions `a`.

    White noise filtered by a Gaussian of std ``correlation_m / sqrt(2)`` has covariance
    ``exp(-d**2 / (2 correlation_m**2))``; it is drawn on a grid padded by four kernel widths (no edge
    effect) and interpolated, O(N) where a Cholesky factor would be O(N**3).
    """
    a = np.asarray(a, float)
    if std_m <= 0 or len(a) == 0:
        return np.zeros(len(a))
    k_std = correlation_m / np.sqrt(2.0)
    step = k_std / 10.0  # the field is smooth at the kernel scale: linear interpolation is exact to ~1e-3
    pad = 4.0 * k_std
    grid = np.arange(a.min() - pad, a.max() + pad + step, step)
    noise = rng.standard_normal(len(grid))
    sd = k_std / step
    from scipy.ndimage import gaussian_filter1d  # lazy, as in local_line_smooth

    filt = gaussian_filter1d(noise, sd, mode="constant", cval=0.0, truncate=4.0)
    impulse = np.zeros(2 * int(4.0 * sd + 0.5) + 1)
    impulse[len(impulse) // 2] = 1.0
    kernel = gaussian_filter1d(impulse, sd, mode="constant", cval=0.0, truncate=4.0)
    field = filt / np.sqrt(np.sum(kernel**2)) * std_m
    return np.interp(a, grid, field)


def as_laid_record(
    rng: np.random.Generator,
    a: np.ndarray,
    n: np.ndarray,
    u: float,
    depth_m: float,
    cfg: DisplacementConfig,
    offset: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(along, normal) of the as-laid prior in the truth frame, from the truth's (along, normal).

    The mean lateral offset of the prior from the truth is exactly `offset` (the displacement level);
    the stretch scales the along coordinate about the route's centre by ``1 + e``, ``e`` drawn
    uniformly in +/- `as_laid_stretch_frac`.
    """
    smoothing_m = cfg.as_laid_smoothing_depths * depth_m
    if smoothing_m > 0 and len(a) > 2:
        grid, _, rec_g = smoothed_record(a, n, smoothing_m)
        record = np.interp(a, grid, rec_g)
    else:
        record = np.asarray(n, float).copy()
    err = gp_lateral_error(rng, a, cfg.as_laid_error_frac * u, cfg.as_laid_correlation_depths * depth_m)
    lateral = record + err
    lateral += offset - float(np.mean(lateral - n))
    stretch = rng.uniform(-1.0, 1.0) * cfg.as_laid_stretch_frac
    centre = 0.5 * (a.min() + a.max())
    return centre + (1.0 + stretch) * (a - centre), lateral


def prior_error_m(route: Route, prior: PriorMap) -> np.ndarray:
    """Lateral error (prior - truth) at every prior point, in the truth frame (metres).

    Each prior point is compared with the truth at the same along position (the truth is a function
    of along: routes do not loop back).
    """
    frame = route.truth_frame
    t = frame.to_cable(route.points_enu_m[:, :2])
    order = np.argsort(t[:, 0])
    p = frame.to_cable(prior.points_enu_m)
    return p[:, 1] - np.interp(p[:, 0], t[order, 0], t[order, 1])
