"""Underwater image formation from inherent optical properties: lamp light, daylight, backscatter, forward scatter.

Per pixel and colour channel, with the camera range r, the lamp -> surface distances d_l and the
beam attenuation c = a + b of the water (`optics.JERLOV`):

    L = rho/pi * [sum_l I_l beam_l(psi) cos(theta_l) / d_l^2 * exp(-c d_l) + E_day cos(theta_sun)] * exp(-c r)
        + forward-scattered part of the same, blurred    + B_lamps + B_day + marine snow

The GL pass (`render.CameraRenderer`) draws the scene under MuJoCo spot lights placed at the lamps (and a
downwelling directional light on shallow routes) with no distance falloff: it supplies rho times the
beam pattern times the cosine of incidence, with the lamps' shadows when they are switched on. The water's
share of each lamp (inverse square, exp(-c d_l)) is the ratio of the physical to the GL irradiance,
evaluated with depth-derived normals on a coarse grid; exact where one lamp dominates or the lamps'
weights match the GL pass, approximate in one lamp's shadow.

Backscatter B_lamps is the single-scattering integral along each camera ray through the lamps' beams,
b * p_HG(theta) * I_l beam_l / d^2 * exp(-c (d + t)) dt, sampled along the ray up to the depth buffer's
range (Jaffe 1990, "Computer modeling and the design of optimal underwater imaging systems", IEEE JOE
15(2), eq. for the backscatter component; McGlamery 1980). B_day is the single-scattered diffuse daylight,
b_b E_day / (2 pi c) (1 - exp(-c r)). Forward scatter: the light scattered within
`forward_scatter_max_deg` stays in the image, attenuated by a + (1 - eta) b instead of c, and blurred by
the small-angle random walk sigma^2 = b eta <theta^2>/2 * r / 3 (eta and <theta^2> from the phase function).
The sensor (`sensor.Sensor`) then sets exposure and gain, adds shot and read noise and quantises.
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.optics import (
    GL_LIGHT_LEVEL,
    JERLOV,
    Lamp,
    WaterIOP,
    hg_backscatter_fraction,
    hg_forward_lobe,
    lamp_irradiance,
    lamp_rays,
    water_for_route,
    water_iop,
    water_type,
)
from auvsim.camera.sensor import Sensor
from auvsim.config import CameraConfig, WaterConfig

__all__ = [
    "JERLOV",
    "ImageFormation",
    "Lamp",
    "WaterIOP",
    "lamp_irradiance",
    "water_for_route",
    "water_iop",
    "water_type",
]

# Marine snow: aggregates scatter roughly like rough Lambertian grains of this albedo (a modelling choice,
# not a measured value: aggregates are mostly translucent detritus).
MARINE_SNOW_ALBEDO = 0.3
# Width of the soft edge given to the beams in the backscatter integral (real beams have no hard cutoff).
BEAM_SOFT_EDGE_RAD = math.radians(8.0)
# Forward scatter and backscatter are formed at 1/LOW_RES of the frame (both are smooth or blurred).
LOW_RES = 4


class ImageFormation:
    """Turns a GL render (lamps without falloff) + metric depth into the camera's image; seeded, deterministic.

    Entry point: `apply(rgb, depth_m, up_cam)`; `radiance(...)` gives the float radiance and its terms.
    """

    def __init__(
        self,
        cfg: WaterConfig,
        intr: Intrinsics,
        lamps: list[Lamp],
        rng: np.random.Generator,
        route_depth_m: float | None = None,
        camera: CameraConfig | None = None,
        *,
        daylight: bool = False,
        iop: WaterIOP | None = None,
        cache_backscatter: bool = True,
    ) -> None:
        self.cfg = cfg
        self.intr = intr
        # Names of the lamps the GL pass draws as spot lights (the shadow-casting ones): their beam pattern and
        # incidence are in the GL image. The others are drawn as directional lights along their axes, and the
        # beam and true incidence come from here, per grid node, whatever the meshes' vertex spacing.
        self.gl_spot_lamps: frozenset[str] = frozenset()
        self._bs_table: tuple[np.ndarray, np.ndarray] | None = None
        # True: the backscatter integral is tabulated along every grid ray once per water and lamps, and each
        # frame reads it (a mission: one water, fixed lamps). False: each frame integrates every ray up to its
        # own range only (datasets change water and lamps every frame; the samples beyond the seabed are
        # skipped). Both give the same values (float32 rounding, tests/test_camera_water.py).
        self.cache_backscatter = bool(cache_backscatter)
        self.rng = rng
        self.route_depth_m = route_depth_m
        self.daylight = bool(daylight)
        cam = camera if camera is not None else CameraConfig(width_px=intr.width, height_px=intr.height)
        self.camera = cam
        self._t_max_m = float(cam.zfar_m)
        self.lamps = lamps
        self.sensor = Sensor(cam, intr, rng)
        self.set_water(iop if iop is not None else water_iop(cfg, route_depth_m))
        f = max(1, int(cfg.grid_step_px))
        # Grid nodes sit on full-resolution pixels (every f-th, starting half a step in).
        iu = np.minimum(np.arange(-(-intr.width // f)) * f + f // 2, intr.width - 1)
        iv = np.minimum(np.arange(-(-intr.height // f)) * f + f // 2, intr.height - 1)
        self._iu, self._iv = iu, iv
        xn = (iu.astype(np.float32) - np.float32(intr.cx)) / np.float32(intr.fx)
        yn = -(iv.astype(np.float32) - np.float32(intr.cy)) / np.float32(intr.fy)
        ray = np.stack(np.broadcast_arrays(xn[None, :], yn[:, None], np.float32(-1.0)), axis=-1)
        self._ray_norm = np.sqrt(np.sum(ray * ray, axis=-1)).astype(np.float32)
        self._dir = (ray / self._ray_norm[..., None]).astype(np.float32)  # unit camera-frame ray per grid node
        shape = (intr.height, intr.width, 3)
        self._full = {k: np.empty(shape, np.float32) for k in ("direct", "back", "img")}
        self.last_terms: dict[str, float] = {}

    # -- water and light -------------------------------------------------------------------------------
    def set_water(self, iop: WaterIOP) -> None:
        """Switch the water (per-frame randomisation) without rebuilding the sensor or the grid."""
        cfg = self.cfg
        self.water = iop
        self.a = np.array(iop.a_rgb, np.float32)
        self.b = np.array(iop.b_rgb, np.float32)
        self.c = self.a + self.b
        self.kd = np.array(iop.kd_rgb, np.float32)
        g = float(cfg.phase_g)
        self.bb = self.b * np.float32(hg_backscatter_fraction(g))
        eta, msq = hg_forward_lobe(g, math.radians(cfg.forward_scatter_max_deg))
        self._fs_eta, self._fs_msq = np.float32(eta), np.float32(msq)
        # Forward-scattered light stays in the image: attenuated by a + (1 - eta) b, not c.
        self.c_fs = self.a + (np.float32(1) - self._fs_eta) * self.b
        depth = self.route_depth_m if self.route_depth_m is not None else 0.0
        e0 = np.float32(cfg.daylight_surface_w_m2) if self.daylight else np.float32(0.0)
        self.e_day = (e0 * np.exp(-self.kd * np.float32(depth))).astype(np.float32)  # at the seabed, W/m^2/band
        self._bs_table = None

    def forward_scatter_sigma_px(self, range_m: float) -> float:
        """Blur (Gaussian sigma, pixels) of the forward-scattered light from a surface at `range_m` (green)."""
        var = float(self.b[1]) * float(self._fs_eta) * float(self._fs_msq) / 2.0 * range_m / 3.0
        return float(self.intr.fx) * math.sqrt(max(var, 0.0))

    def _grid(self, depth_m: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(depth_m[np.ix_(self._iv, self._iu)]).astype(np.float32, copy=False)

    def coarse_terms(self, depth_m: np.ndarray, up_cam: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Grid terms: the GL -> irradiance factor, direct and forward-scatter transmittance, backscatter."""
        z = self._grid(depth_m)
        r = z * self._ray_norm  # range along each ray
        pts = self._dir * r[..., None]
        # Surface normals from the depth-derived points (central differences on the grid).
        du = np.gradient(pts, axis=1)
        dv = np.gradient(pts, axis=0)
        nrm = np.cross(du, dv)
        length = np.sqrt(np.sum(nrm * nrm, axis=-1, keepdims=True))
        nrm = np.where(length > 1e-12, nrm / np.maximum(length, 1e-12), -self._dir)
        flip = np.sum(nrm * self._dir, axis=-1, keepdims=True) > 0
        nrm = np.where(flip, -nrm, nrm).astype(np.float32)
        num = np.zeros(z.shape + (3,), np.float32)  # physical irradiance / albedo
        den = np.zeros(z.shape, np.float32)  # what the GL pass drew / albedo
        for lamp in self.lamps:
            dist, u, beam = lamp_rays(lamp, pts)
            geo = beam * np.clip(-np.sum(u * nrm, axis=-1), 0, None)
            if lamp.name in self.gl_spot_lamps:
                den += np.float32(GL_LIGHT_LEVEL) * geo
            else:  # drawn as a directional light along the lamp's axis (render.CameraRenderer._update)
                axis = lamp.axis_cam.astype(np.float32)
                den += np.float32(GL_LIGHT_LEVEL) * np.clip(-np.sum(axis * nrm, axis=-1), 0, None)
            e = np.float32(lamp.intensity_w_sr) * geo / dist**2
            num += e[..., None] * np.exp(-dist[..., None] * self.c)
        if self.daylight:
            up = np.asarray(up_cam if up_cam is not None else (0.0, 0.0, 1.0), np.float32)
            g_day = np.clip(np.sum(nrm * up, axis=-1), 0, None)
            den += np.float32(GL_LIGHT_LEVEL) * g_day
            num += g_day[..., None] * self.e_day
        factor = num / np.maximum(den, np.float32(1e-6))[..., None] / np.float32(math.pi)
        t_direct = np.exp(-r[..., None] * self.c)
        t_fs = np.exp(-r[..., None] * self.c_fs) - t_direct if self.cfg.forward_scatter else np.zeros_like(t_direct)
        return {
            "range_m": r,
            "direct": factor * t_direct,
            "fs": factor * t_fs,
            "back": self.backscatter(r) + self.daylight_veil(r),
        }

    @property
    def lamps(self) -> list[Lamp]:
        return self._lamps

    @lamps.setter
    def lamps(self, lamps: list[Lamp]) -> None:
        self._lamps = list(lamps)
        self._bs_table = None  # the backscatter table depends on the lamps

    def _backscatter_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(t samples (M,), cumulative backscatter (gh, gw, M, 3)) along every grid ray, from the camera out.

        The integrand depends on the ray's direction, the lamps and the water only, so the integral up to
        any range is a lookup in this table; it is rebuilt when the water or the lamps change.
        """
        if self._bs_table is not None:
            return self._bs_table
        t, args = self._backscatter_args()
        cum = _backscatter_cumulative(self._dir.reshape(-1, 3), t, *args)
        self._bs_table = (t, cum.reshape(*self._dir.shape[:2], len(t), 3))
        return self._bs_table

    def _backscatter_args(self) -> tuple[np.ndarray, tuple]:
        """(t samples (M,), the lamp and water arguments of the backscatter kernels)."""
        n = int(self.cfg.backscatter_samples)
        # Denser near the camera, where the beams enter the view and the light is strongest.
        t = np.concatenate([[0.0], np.geomspace(0.01, max(self._t_max_m, 0.02), n)]).astype(np.float32)
        lamps = self._lamps
        # A soft beam edge: the grid's bilinear upsampling would draw a hard cutoff as a staircase.
        inner = [math.cos(max(lp.cutoff_rad - BEAM_SOFT_EDGE_RAD, 0.0)) for lp in lamps]
        return t, (
            np.array([lp.position_cam_m for lp in lamps], np.float32).reshape(-1, 3),
            np.array([lp.axis_cam for lp in lamps], np.float32).reshape(-1, 3),
            np.array([lp.exponent for lp in lamps], np.float32),
            np.array([math.cos(lp.cutoff_rad) for lp in lamps], np.float32),
            np.array(inner, np.float32),
            np.array([lp.intensity_w_sr for lp in lamps], np.float32),
            self.c,
            self.b,
            np.float32(self.cfg.phase_g),
        )

    def _backscatter_per_ray(self, range_m: np.ndarray) -> np.ndarray:
        """`backscatter(range_m)` without the table: each grid ray integrated up to its own range only."""
        t, args = self._backscatter_args()
        r = np.ascontiguousarray(range_m, np.float32).reshape(-1)
        out = _backscatter_to_range(self._dir.reshape(-1, 3), r, t, *args)
        return out.reshape(range_m.shape + (3,))

    def backscatter(self, range_m: np.ndarray) -> np.ndarray:
        """(gh, gw, 3) radiance scattered once towards the camera out of the lamps' beams, up to each ray's range."""
        if not self._lamps:
            return np.zeros(range_m.shape + (3,), np.float32)
        if self._bs_table is None and not self.cache_backscatter:
            return self._backscatter_per_ray(range_m)
        t, cum = self._backscatter_table()
        r = np.clip(range_m, 0, t[-1])
        j = np.clip(np.searchsorted(t, r), 1, len(t) - 1)
        w = ((r - t[j - 1]) / (t[j] - t[j - 1]))[..., None]
        gi, gj = np.indices(r.shape)
        return (cum[gi, gj, j - 1] * (1 - w) + cum[gi, gj, j] * w).astype(np.float32)

    def daylight_veil(self, range_m: np.ndarray) -> np.ndarray:
        """(..., 3) single-scattered diffuse daylight along each ray (zero without daylight)."""
        if not self.daylight:
            return np.zeros(range_m.shape + (3,), np.float32)
        l_inf = self.bb * self.e_day / (np.float32(2 * math.pi) * self.c)
        return l_inf * (np.float32(1) - np.exp(-range_m[..., None] * self.c))

    # -- image -----------------------------------------------------------------------------------------
    def _low(self, rgb: np.ndarray, terms: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, float]:
        """(low-res forward-scatter + backscatter radiance, low-res rgb, blur sigma px) at 1/LOW_RES of the frame.

        The forward-scattered light is blurred over many pixels and the backscatter is smooth, so both are
        formed at low resolution; blur(rgb x fs) ~ blur(rgb) x fs because fs varies slowly.
        """
        cfg, intr = self.cfg, self.intr
        low = (intr.width // LOW_RES, intr.height // LOW_RES)
        rgb_low = cv2.resize(rgb, low, interpolation=cv2.INTER_AREA)
        part = cv2.resize(terms["back"], low, interpolation=cv2.INTER_LINEAR)
        sigma = self.forward_scatter_sigma_px(float(np.median(terms["range_m"]))) if cfg.forward_scatter else 0.0
        if cfg.forward_scatter:
            fs = cv2.resize(terms["fs"], low, interpolation=cv2.INTER_LINEAR)
            scattered = cv2.multiply(rgb_low, fs, scale=1.0 / 255.0, dtype=cv2.CV_32F)
            if sigma / LOW_RES >= 0.25:
                scattered = cv2.GaussianBlur(scattered, (0, 0), sigma / LOW_RES)
            part += scattered
        return part, rgb_low, sigma

    def _compose(self, rgb: np.ndarray, direct: np.ndarray, part_low: np.ndarray) -> np.ndarray:
        """Full-resolution image: rgb x upsampled direct factor + upsampled low-res part."""
        size = (self.intr.width, self.intr.height)
        full = self._full
        d = cv2.resize(direct, size, dst=full["direct"], interpolation=cv2.INTER_LINEAR)
        img = cv2.multiply(rgb, d, dst=full["img"], scale=1.0 / 255.0, dtype=cv2.CV_32F)
        img += cv2.resize(part_low, size, dst=full["back"], interpolation=cv2.INTER_LINEAR)
        return img

    def _prepare(self, rgb: np.ndarray, depth_m: np.ndarray, up_cam: np.ndarray | None):
        sigma = self.cfg.blur_sigma_px
        if sigma > 0:
            # Lens blur on uint8; a 3-tap kernel holds a sigma below 0.8 px (it has >97 % of the weight).
            k = 3 if sigma <= 0.8 else 0
            rgb = cv2.GaussianBlur(rgb, (k, k), sigma)
        terms = self.coarse_terms(depth_m, up_cam)
        part, rgb_low, sigma = self._low(rgb, terms)
        self.last_terms = {
            "direct_mean": float(terms["direct"].mean()),
            "backscatter_mean": float(terms["back"].mean()),
            "forward_scatter_sigma_px": sigma,
            "median_range_m": float(np.median(terms["range_m"])),
        }
        return rgb, terms, part, rgb_low

    def radiance(self, rgb: np.ndarray, depth_m: np.ndarray, up_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) float32 scene radiance at the lens (W m^-2 sr^-1 per band); buffer reused by the next call."""
        rgb, terms, part, _ = self._prepare(rgb, depth_m, up_cam)
        img = self._compose(rgb, terms["direct"], part)
        if self.cfg.marine_snow:
            self._marine_snow(img, depth_m)
        return img

    def apply(self, rgb: np.ndarray, depth_m: np.ndarray, up_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 GL render + (H, W) depth (m) -> the camera's (H, W, 3) uint8 (or uint16) image.

        `up_cam` is the world's up direction in the camera frame (daylight shading); None: looking straight down.
        Same image as `sensor.expose(radiance(...))`, with the exposure, gain and vignetting folded into the
        smooth terms so that the full-resolution frame is touched a few times only.
        """
        rgb, terms, part, rgb_low = self._prepare(rgb, depth_m, up_cam)
        sensor = self.sensor
        vig_low = sensor.vignette[LOW_RES // 2 :: LOW_RES, LOW_RES // 2 :: LOW_RES][: part.shape[0], : part.shape[1]]
        direct_low = cv2.resize(terms["direct"], part.shape[1::-1], interpolation=cv2.INTER_LINEAR)
        lum_low = rgb_low[..., 1].astype(np.float32) / np.float32(255) * direct_low[..., 1] + part[..., 1]
        snow = self._snow_draw(depth_m) if self.cfg.marine_snow else None
        snow_g = 0.0 if snow is None else float(snow[4][:, 1].sum()) / (self.intr.width * self.intr.height)
        ex = sensor.meter(float((lum_low * vig_low).mean()) + snow_g)
        k = sensor.dn_per_radiance(ex)
        # Vignetting folded into the smooth terms: on the grid for the direct factor, at low res for the rest.
        vig_grid = sensor.vignette[np.ix_(self._iv, self._iu)][..., None]
        part *= vig_low[..., None] * k
        size, full = (self.intr.width, self.intr.height), self._full
        factor = cv2.resize(terms["direct"] * (vig_grid * k), size, dst=full["direct"], interpolation=cv2.INTER_LINEAR)
        extra = cv2.resize(part, size, dst=full["back"], interpolation=cv2.INTER_LINEAR)
        if snow is not None:
            self._snow_splat(extra, snow, k)  # particles near the centre: vignetting left out
        out = sensor.quantise_composed(rgb, factor, extra, ex)
        self.last_terms.update(exposure_s=ex.exposure_s, gain=ex.gain, gain_saturated=ex.saturated)
        return out

    def _marine_snow(self, img: np.ndarray, depth_m: np.ndarray) -> None:
        """Add lit particles to a radiance image in place."""
        snow = self._snow_draw(depth_m)
        if snow is not None:
            self._snow_splat(img, snow, np.ones(3, np.float32))

    def _snow_draw(self, depth_m: np.ndarray):
        """Particles between camera and seabed, lit by the lamps (and daylight), attenuated, defocus-blurred.

        Returns (u, v, sigma_px, n, total) with `total` (n, 3) the radiance summed over each blob's pixels.
        """
        intr, cfg = self.intr, self.cfg
        n = int(self.rng.poisson(cfg.marine_snow_per_frame))
        if n == 0:
            return None
        h, w = depth_m.shape
        us = self.rng.uniform(-0.5, w - 0.5, n)  # pixel centres at integer (u, v), as in Intrinsics
        vs = self.rng.uniform(-0.5, h - 0.5, n)
        frac = self.rng.uniform(0, 1, n) ** (1.0 / 3.0)  # uniform in the viewing pyramid's volume
        diam_m = self.rng.exponential(cfg.marine_snow_diameter_mm * 1e-3, n)
        xn = (us - intr.cx) / intr.fx
        yn = -(vs - intr.cy) / intr.fy
        ray = np.stack([xn, yn, -np.ones(n)], axis=-1)
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
        surf = depth_m[np.rint(vs).astype(int).clip(0, h - 1), np.rint(us).astype(int).clip(0, w - 1)].astype(float)
        t = np.maximum(frac * surf * np.sqrt(1 + xn**2 + yn**2), 0.1)
        pts = (ray * t[:, None]).astype(np.float32)
        e = lamp_irradiance(self.lamps, pts, self.c).astype(float) + self.e_day.astype(float)[None, :]
        # Power reaching the lens, spread over the pixels of the blob: J exp(-c t) / (t^2 * pixel solid angle).
        j = MARINE_SNOW_ALBEDO / math.pi * e * (math.pi * diam_m**2 / 4)[:, None]
        total = j * np.exp(-t[:, None] * self.c.astype(float)) / t[:, None] ** 2 * (intr.fx * intr.fy)
        focal_m = intr.fx * self.camera.pixel_pitch_um * 1e-6
        aperture_m = focal_m / self.camera.f_number
        focus = float(np.median(depth_m))
        defocus_px = intr.fx * aperture_m * np.abs(1.0 / t - 1.0 / max(focus, 0.1)) / 2.4
        size_px = diam_m * intr.fx / t / 2.0
        sig = np.sqrt(defocus_px**2 + size_px**2 + 0.25)
        return us, vs, sig, n, total

    @staticmethod
    def _snow_splat(img: np.ndarray, snow, scale: np.ndarray) -> None:
        us, vs, sig, _n, total = snow
        h, w = img.shape[:2]
        for u, v, s, tot in zip(us, vs, sig, total * scale[None, :], strict=True):
            rad = int(math.ceil(3 * s))
            x0, x1 = max(round(u) - rad, 0), min(round(u) + rad + 1, w)
            y0, y1 = max(round(v) - rad, 0), min(round(v) + rad + 1, h)
            if x0 >= x1 or y0 >= y1:
                continue
            gx = np.exp(-0.5 * ((np.arange(x0, x1) - u) / s) ** 2)
            gy = np.exp(-0.5 * ((np.arange(y0, y1) - v) / s) ** 2)
            k = np.outer(gy, gx)
            k /= 2 * math.pi * s * s
            img[y0:y1, x0:x1] += (k[..., None] * tot[None, None, :]).astype(np.float32)


@numba.njit(cache=True, fastmath=True, inline="always")
def _integrand(dx, dy, dz, tk, along_k, lamp_pos, lamp_axis, lamp_exp, cos_cut, cos_inner, intensity, c, gg, g, cur):
    """Into `cur` (3,): the single-scattering integrand at distance tk along the unit ray (dx, dy, dz).

    Per lamp: b p_HG(u . -ray) I beam(u . axis) / d^2 exp(-c (d + t)), the beam cos^n inside the cutoff
    with a linear ramp (in cosine) to zero over the soft edge; `along_k` is exp(-c t) b, the camera leg.
    """
    inv4pi = np.float32(1.0 / (4.0 * math.pi))
    cur[:] = 0
    for lp in range(lamp_pos.shape[0]):
        vx = dx * tk - lamp_pos[lp, 0]
        vy = dy * tk - lamp_pos[lp, 1]
        vz = dz * tk - lamp_pos[lp, 2]
        dist = max(math.sqrt(vx * vx + vy * vy + vz * vz), np.float32(1e-3))
        ca = (vx * lamp_axis[lp, 0] + vy * lamp_axis[lp, 1] + vz * lamp_axis[lp, 2]) / dist
        if ca < cos_cut[lp]:
            continue
        ramp = min(max((ca - cos_cut[lp]) / max(cos_inner[lp] - cos_cut[lp], 1e-9), 0.0), 1.0)
        beam = min(max(ca, 0.0), 1.0) ** lamp_exp[lp] * ramp
        mu = -(vx * dx + vy * dy + vz * dz) / dist  # cosine between the lamp's ray and the way to the camera
        den = max(1.0 + gg - 2.0 * g * mu, 1e-9)
        w = intensity[lp] * beam * (1.0 - gg) * inv4pi / (den * math.sqrt(den)) / (dist * dist)
        for ch in range(3):
            cur[ch] += w * math.exp(-dist * c[ch]) * along_k[ch]


@numba.njit(cache=True, fastmath=True)
def _backscatter_cumulative(dirs, t, lamp_pos, lamp_axis, lamp_exp, cos_cut, cos_inner, intensity, c, b, g):
    """(R, M, 3) single-scattering integral from the camera to each t sample along each unit ray (R, 3).

    The integrand is `_integrand`'s; trapezoid rule, cumulative from the camera. One loop instead of numpy's
    (R, M, 3)-sized temporaries.
    """
    n_ray, n_t = dirs.shape[0], t.shape[0]
    out = np.zeros((n_ray, n_t, 3), np.float32)
    gg = g * g
    prev = np.zeros(3, np.float32)
    cur = np.zeros(3, np.float32)
    along = np.exp(-np.outer(t, c)).astype(np.float32) * b  # exp(-c t) b, the camera leg: the same on every ray
    for r in range(n_ray):
        for k in range(n_t):
            _integrand(
                dirs[r, 0], dirs[r, 1], dirs[r, 2], t[k], along[k], lamp_pos, lamp_axis, lamp_exp, cos_cut,
                cos_inner, intensity, c, gg, g, cur,
            )  # fmt: skip
            if k > 0:
                dt = t[k] - t[k - 1]
                for ch in range(3):
                    out[r, k, ch] = out[r, k - 1, ch] + 0.5 * (cur[ch] + prev[ch]) * dt
            prev[:] = cur
    return out


@numba.njit(cache=True, fastmath=True)
def _backscatter_to_range(dirs, range_m, t, lamp_pos, lamp_axis, lamp_exp, cos_cut, cos_inner, intensity, c, b, g):
    """(R, 3) `_backscatter_cumulative` read at each ray's range (linear between samples), as `backscatter` reads it.

    The same trapezoid sums, stopped at the first sample at or beyond the ray's range (clipped to the last
    sample): the samples behind the seabed, a third or more of them at 1-4 m altitude, are never evaluated.
    """
    n_ray, n_t = dirs.shape[0], t.shape[0]
    out = np.zeros((n_ray, 3), np.float32)
    gg = g * g
    prev = np.zeros(3, np.float32)
    cur = np.zeros(3, np.float32)
    acc = np.zeros(3, np.float32)
    last = np.zeros(3, np.float32)
    along = np.exp(-np.outer(t, c)).astype(np.float32) * b
    for r in range(n_ray):
        rr = min(max(range_m[r], np.float32(0.0)), t[n_t - 1])
        j = 1  # the first sample at or beyond rr, at least 1 (np.searchsorted, then clipped, as in `backscatter`)
        while j < n_t - 1 and t[j] < rr:
            j += 1
        acc[:] = 0
        for k in range(j + 1):
            _integrand(
                dirs[r, 0], dirs[r, 1], dirs[r, 2], t[k], along[k], lamp_pos, lamp_axis, lamp_exp, cos_cut,
                cos_inner, intensity, c, gg, g, cur,
            )  # fmt: skip
            if k > 0:
                last[:] = acc
                dt = t[k] - t[k - 1]
                for ch in range(3):
                    acc[ch] = acc[ch] + 0.5 * (cur[ch] + prev[ch]) * dt
            prev[:] = cur
        w = (rr - t[j - 1]) / (t[j] - t[j - 1])
        for ch in range(3):
            out[r, ch] = last[ch] * (np.float32(1.0) - w) + acc[ch] * w
    return out
