"""Underwater image formation (Akkaynak-Treibitz revised model) with Jerlov water types and vehicle lamps.

Per pixel and colour channel c, with camera range z and lamp-to-seafloor distance d_l:

    I_c = J_c * E_c(d_l) * exp(-beta_D,c * z) * V + B_inf,c * (1 - exp(-beta_B,c * z))

J is MuJoCo's render under a unit headlight (albedo times the cosine of incidence), E the lamps'
irradiance (inverse square, spot cosine-power falloff, attenuated along the lamp path), V the
cos^4 vignetting of the lens. Akkaynak and Treibitz, "A Revised Underwater Image Formation Model",
CVPR 2018, eq. (10): the direct signal and backscatter have different coefficients beta_D and beta_B.

Coefficients: Jerlov's diffuse attenuation K_d(lambda) of his oceanic (I..III) and coastal (1C..9C)
classes at 650 / 550 / 475 nm for R / G / B (Jerlov, "Marine Optics", 1976, as tabulated by Solonenko
and Mobley, "Inherent optical properties of Jerlov water types", Applied Optics 54(17), 2015; the
same source Akkaynak et al., "What is the space of attenuation coefficients in underwater computer
vision?", CVPR 2017, use), rounded to two figures and used as wideband beta_D. B_inf is the veiling
colour of lamp light scattered by that water (blue in oceanic, green in coastal water), relative
units. Everything smooth (attenuation, lamp light, vignetting) is evaluated on a coarse grid and
upsampled, and the sensor noise comes from a seeded noise bank, so post-processing costs a few ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from auvsim.camera.intrinsics import Intrinsics
from auvsim.config import WaterConfig


@dataclass(frozen=True)
class WaterType:
    """One Jerlov class: wideband attenuation of the direct signal and of backscatter (1/m, RGB) and B_inf."""

    name: str
    beta_d_rgb: tuple[float, float, float]
    b_inf_rgb: tuple[float, float, float]
    beta_b_rgb: tuple[float, float, float] | None = None  # None: equal to beta_D

    @property
    def beta_b(self) -> tuple[float, float, float]:
        return self.beta_b_rgb if self.beta_b_rgb is not None else self.beta_d_rgb


# K_d at 650 / 550 / 475 nm (see the module docstring for the source).
JERLOV: dict[str, WaterType] = {
    "I": WaterType("I", (0.35, 0.064, 0.020), (0.010, 0.050, 0.090)),
    "IA": WaterType("IA", (0.35, 0.068, 0.025), (0.010, 0.052, 0.090)),
    "IB": WaterType("IB", (0.36, 0.073, 0.033), (0.012, 0.055, 0.088)),
    "II": WaterType("II", (0.37, 0.089, 0.057), (0.014, 0.062, 0.085)),
    "III": WaterType("III", (0.40, 0.12, 0.11), (0.020, 0.075, 0.080)),
    "1C": WaterType("1C", (0.42, 0.15, 0.18), (0.030, 0.085, 0.070)),
    "3C": WaterType("3C", (0.46, 0.21, 0.30), (0.040, 0.095, 0.060)),
    "5C": WaterType("5C", (0.52, 0.29, 0.46), (0.050, 0.105, 0.050)),
    "7C": WaterType("7C", (0.60, 0.40, 0.69), (0.060, 0.110, 0.045)),
    "9C": WaterType("9C", (0.75, 0.58, 1.10), (0.070, 0.115, 0.040)),
}

# Routes shallower than this are coastal (the paper's 15 m routes), deeper ones oceanic (775 m).
COASTAL_DEPTH_LIMIT_M = 200.0


def water_type(cfg: WaterConfig, route_depth_m: float | None = None) -> WaterType:
    """The configured class; `auto` picks oceanic II for deep routes and coastal 5C for shallow ones."""
    name = cfg.jerlov
    if name == "auto":
        deep = route_depth_m is None or route_depth_m > COASTAL_DEPTH_LIMIT_M
        name = "II" if deep else "5C"
    wt = JERLOV[name]
    if cfg.backscatter_beta_ratio != 1.0:
        wt = WaterType(
            wt.name, wt.beta_d_rgb, wt.b_inf_rgb, tuple(b * cfg.backscatter_beta_ratio for b in wt.beta_d_rgb)
        )
    return wt


def water_for_route(cfg: WaterConfig, route_depth_m: float | None) -> WaterConfig:
    """A copy of the water config with `auto` resolved for a route of that depth."""
    import dataclasses

    return dataclasses.replace(cfg, jerlov=water_type(cfg, route_depth_m).name)


@dataclass(frozen=True)
class Lamp:
    """A spot lamp in the camera frame (x right, y up, z backward): position (m), unit axis, falloff."""

    position_cam_m: np.ndarray  # (3,)
    axis_cam: np.ndarray  # (3,) unit
    exponent: float
    cutoff_rad: float
    power: float = 1.0  # relative radiant intensity on the axis (W/sr up to a constant)


def lamp_irradiance(lamps: list[Lamp], points_cam_m: np.ndarray, beta_rgb: np.ndarray) -> np.ndarray:
    """(..., 3) points -> (..., 3) RGB irradiance: inverse square, cos^exponent spot, attenuated path."""
    out = np.zeros(points_cam_m.shape[:-1] + (3,), np.float32)
    for lamp in lamps:
        d = points_cam_m - lamp.position_cam_m.astype(np.float32)
        dist = np.sqrt(np.sum(d * d, axis=-1)).clip(1e-3)
        cos_axis = np.sum(d * lamp.axis_cam.astype(np.float32), axis=-1) / dist
        spot = np.where(cos_axis >= np.cos(lamp.cutoff_rad), np.clip(cos_axis, 0, 1) ** lamp.exponent, 0.0)
        e = (lamp.power * spot / dist**2).astype(np.float32)
        out += e[..., None] * np.exp(-dist[..., None] * beta_rgb.astype(np.float32))
    return out


class ImageFormation:
    """Turns (rgb under a unit headlight, depth) into an underwater camera image; seeded and deterministic."""

    def __init__(
        self,
        cfg: WaterConfig,
        intr: Intrinsics,
        lamps: list[Lamp],
        rng: np.random.Generator,
        route_depth_m: float | None = None,
        exposure_altitude_m: float = 1.5,
    ) -> None:
        self.cfg = cfg
        self.intr = intr
        self.lamps = lamps
        self.rng = rng
        self.water = water_type(cfg, route_depth_m)
        self.beta_d = np.array(self.water.beta_d_rgb, np.float32)
        self.beta_b = np.array(self.water.beta_b, np.float32)
        self.b_inf = np.array(self.water.b_inf_rgb, np.float32) * np.float32(cfg.backscatter_gain)
        f = max(1, int(cfg.grid_step_px))
        # Grid nodes sit on full-resolution pixels (every f-th, starting half a step in).
        self._iu = np.minimum(np.arange(-(-intr.width // f)) * f + f // 2, intr.width - 1)
        self._iv = np.minimum(np.arange(-(-intr.height // f)) * f + f // 2, intr.height - 1)
        self._gridded = f > 1
        xn = (self._iu.astype(np.float32) - np.float32(intr.cx)) / np.float32(intr.fx)
        yn = -(self._iv.astype(np.float32) - np.float32(intr.cy)) / np.float32(intr.fy)
        self._xn = np.ascontiguousarray(np.broadcast_to(xn[None, :], (len(yn), len(xn))))
        self._yn = np.ascontiguousarray(np.broadcast_to(yn[:, None], (len(yn), len(xn))))
        self._ray_norm = np.sqrt(1 + self._xn**2 + self._yn**2).astype(np.float32)
        self._vignette = (
            (1.0 / self._ray_norm**4).astype(np.float32) if cfg.vignetting else np.ones_like(self._ray_norm)
        )
        # Fixed exposure: a flat seafloor at the mission altitude reads full scale in green at the centre.
        ref = lamp_irradiance(lamps, np.array([0.0, 0.0, -exposure_altitude_m], np.float32), self.beta_d)
        ref_g = float(ref[1]) * float(np.exp(-self.beta_d[1] * exposure_altitude_m)) if lamps else 1.0
        self.gain = np.float32(cfg.exposure / max(ref_g, 1e-12))
        shape = (intr.height, intr.width, 3)
        self._buf_mult, self._buf_add = np.empty(shape, np.float32), np.empty(shape, np.float32)
        self._buf_img, self._buf_var = np.empty(shape, np.float32), np.empty(shape, np.float32)
        # Noise bank: one draw at start-up, a random window of it per frame (standard normal per pixel).
        pad = 32
        self._pad = pad
        self._noise = rng.standard_normal((intr.height + pad, intr.width + pad, 3), dtype=np.float32)

    def coefficients(self, depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel multiplicative (H, W, 3) and additive (H, W, 3, digital numbers) terms at full resolution.

        The arrays are buffers reused by the next call; copy them to keep them.
        """
        intr = self.intr
        d = depth_m.astype(np.float32, copy=False)
        if self._gridded:
            d = np.ascontiguousarray(d[np.ix_(self._iv, self._iu)])
        pts = np.stack([self._xn * d, self._yn * d, -d], axis=-1)
        r = d * self._ray_norm
        if self.lamps:
            e = lamp_irradiance(self.lamps, pts, self.beta_d)
        else:
            e = np.ones(d.shape + (3,), np.float32)
        mult = e * np.exp(-r[..., None] * self.beta_d) * (self._vignette[..., None] * self.gain)
        add = (np.float32(255.0) * self.b_inf) * (1.0 - np.exp(-r[..., None] * self.beta_b))
        if self._gridded:
            # Reused full-size buffers: fresh 4 MB arrays per frame cost more in page faults than the maths.
            size = (intr.width, intr.height)
            mult = cv2.resize(mult, size, dst=self._buf_mult, interpolation=cv2.INTER_LINEAR)
            add = cv2.resize(add, size, dst=self._buf_add, interpolation=cv2.INTER_LINEAR)
        return mult, add

    def apply(self, rgb: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 render + (H, W) depth (m) -> (H, W, 3) uint8 underwater image."""
        cfg = self.cfg
        mult, add = self.coefficients(depth_m)
        # The optical blur is applied to the scene radiance before the smooth attenuation and
        # backscatter terms (it commutes with them to first order) because blurring uint8 is ~5x cheaper.
        if cfg.blur_sigma_px > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), cfg.blur_sigma_px)
        img = self._buf_img
        img[:] = rgb  # digital numbers 0..255 throughout
        cv2.multiply(img, mult, dst=img)
        cv2.add(img, add, dst=img)
        if cfg.marine_snow:
            self._marine_snow(img, depth_m)
        if cfg.shot_noise_e_per_dn > 0 or cfg.read_noise_dn > 0:
            oy, ox = (int(v) for v in self.rng.integers(0, self._pad + 1, 2))
            n = self._noise[oy : oy + img.shape[0], ox : ox + img.shape[1]]
            k = np.float32(1.0 / cfg.shot_noise_e_per_dn) if cfg.shot_noise_e_per_dn > 0 else np.float32(0)
            # Shot noise variance grows with the signal (Poisson electrons), read noise is constant.
            var = self._buf_var
            cv2.min(img, 255.0, dst=var)
            var *= k
            var += np.float32(cfg.read_noise_dn**2)
            cv2.max(var, 0.0, dst=var)
            cv2.sqrt(var, dst=var)
            var *= n
            img += var
        cv2.max(img, 0.0, dst=img)
        return cv2.convertScaleAbs(img)

    def _marine_snow(self, img: np.ndarray, depth_m: np.ndarray) -> None:
        """Lamp-lit particles between camera and seafloor: small bright discs, dimmer further away."""
        h, w = img.shape[:2]
        n = int(self.rng.poisson(self.cfg.marine_snow_per_frame))
        if n == 0:
            return
        us = self.rng.uniform(0, w, n)
        vs = self.rng.uniform(0, h, n)
        frac = self.rng.uniform(0.1, 0.9, n)  # fraction of the way to the seafloor
        for u, v, f in zip(us, vs, frac, strict=True):
            z = float(depth_m[int(v), int(u)]) * f
            radius = max(1, round(0.004 * self.intr.fx / max(z, 0.05)))
            level = float(np.exp(-self.beta_d[1] * 2 * z) / max(z, 0.3) ** 2) * 0.3
            colour = tuple(float(255.0 * level * np.exp(-b * z)) for b in self.beta_d)
            cv2.circle(img, (int(u), int(v)), radius, colour, -1, lineType=cv2.LINE_AA)
