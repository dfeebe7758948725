"""Marine snow: each particle's brightness follows its size, range and light; its blur its defocus; the count its knob."""

import math

import cv2
import numpy as np
import pytest

from auvsim.camera import Intrinsics
from auvsim.camera.optics import JERLOV, Lamp
from auvsim.camera.water import MARINE_SNOW_ALBEDO, ImageFormation
from auvsim.config import CameraConfig, WaterConfig

CAM = CameraConfig(width_px=160, height_px=120)
# A lens with a wide aperture (f/0.5 on a 100 um binned pixel) so that defocus blur is several pixels.
WIDE_OPEN = CameraConfig(width_px=160, height_px=120, pixel_pitch_um=100.0, f_number=0.5)
QUIET = dict(forward_scatter=False, blur_sigma_px=0.0)


class PlacedSnow:
    """Stands in for the formation's generator: draws the given particles instead of random ones.

    Each particle: pixel (u, v), the fraction of the way from the lens to the seabed behind it, and its
    diameter as a multiple of the configured mean.
    """

    def __init__(self, particles: list[tuple[float, float, float, float]]) -> None:
        u, v, frac, size = (np.array(x, float) for x in zip(*particles, strict=True))
        self._uniform = [u, v, frac**3]  # the formation takes the cube root (uniform in volume)
        self._size = size
        self.bounds: list[tuple[float, float]] = []  # the (lo, hi) of each uniform draw, in order

    def poisson(self, lam: float) -> int:
        return len(self._size)

    def uniform(self, lo: float, hi: float, n: int) -> np.ndarray:
        out = self._uniform.pop(0)
        assert len(out) == n and np.all((lo <= out) & (out <= hi))
        self.bounds.append((lo, hi))
        return out

    def exponential(self, scale: float, n: int) -> np.ndarray:
        return scale * self._size


def snow_only(particles, depth_m: float = 1.5, lamps=(), daylight=True, camera=CAM, jerlov="II", **kw) -> np.ndarray:
    """Radiance the given particles add to a black scene over a flat seabed at `depth_m`."""
    cfg = dict(jerlov=jerlov, **QUIET, **kw)
    rgb = np.zeros((camera.height_px, camera.width_px, 3), np.uint8)
    depth = np.full(rgb.shape[:2], depth_m, np.float32)
    out = []
    for snow in (False, True):
        form = ImageFormation(
            WaterConfig(marine_snow=snow, **cfg),
            Intrinsics.from_config(camera),
            list(lamps),
            np.random.default_rng(0),
            10.0,
            camera,
            daylight=daylight,
        )
        form.rng = placed = PlacedSnow(particles)
        out.append(form.radiance(rgb, depth).astype(float))
    # Particle centres may fall anywhere on the frame, edge pixels included (pixel centres at integer u, v),
    # at any fraction of the way to the seabed.
    assert placed.bounds == [(-0.5, camera.width_px - 0.5), (-0.5, camera.height_px - 0.5), (0, 1)]
    return out[1] - out[0]


def particle_power(e_w_m2, diameter_m: float, range_m: float, c_rgb) -> np.ndarray:
    """Summed pixel radiance of a Lambertian grain: albedo/pi E x its area x exp(-c t) / t^2 over a pixel's solid angle."""
    intr = Intrinsics.from_config(CAM)
    j = MARINE_SNOW_ALBEDO / math.pi * np.asarray(e_w_m2) * math.pi * diameter_m**2 / 4
    return j * np.exp(-np.asarray(c_rgb) * range_m) / range_m**2 * intr.fx * intr.fy


def blob_sigma_px(img: np.ndarray) -> tuple[float, float]:
    """(sigma along u, sigma along v) of the light in `img` (green), from its second moments."""
    g = img[..., 1]
    vv, uu = np.indices(g.shape)
    tot = g.sum()
    mu, mv = (g * uu).sum() / tot, (g * vv).sum() / tot
    return math.sqrt((g * (uu - mu) ** 2).sum() / tot), math.sqrt((g * (vv - mv) ** 2).sum() / tot)


def e_day(route_depth_m: float = 10.0) -> np.ndarray:
    f = ImageFormation(
        WaterConfig(jerlov="II"), Intrinsics.from_config(CAM), [], np.random.default_rng(0), route_depth_m, CAM,
        daylight=True,
    )  # fmt: skip
    return f.e_day.astype(float)


def test_a_daylit_particle_sends_the_power_of_a_lambertian_grain_of_its_size_at_its_range():
    # Off axis, so that the range along the ray (not the depth) is what attenuates it.
    u, v, frac, depth_m = 130.25, 30.25, 0.4, 1.5  # a quarter-pixel offset: the sampled blob sums to 1 exactly
    intr = Intrinsics.from_config(CAM)
    xn, yn = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    range_m = frac * depth_m * math.sqrt(1 + xn * xn + yn * yn)
    c = JERLOV["II"].c_rgb
    for diameter_mm in (1.0, 3.0):
        img = snow_only([(u, v, frac, 1.0)], depth_m, marine_snow_diameter_mm=diameter_mm)
        want = particle_power(e_day(), diameter_mm * 1e-3, range_m, c)
        np.testing.assert_allclose(img.sum(axis=(0, 1)), want, rtol=0.02, err_msg=f"{diameter_mm} mm")
        assert np.all(img >= 0)
    # The drawn diameter is the configured mean times the sampled factor: twice the size, four times the light.
    one = snow_only([(u, v, frac, 1.0)], depth_m).sum()
    two = snow_only([(u, v, frac, 2.0)], depth_m).sum()
    assert two == pytest.approx(4 * one, rel=0.02)


def test_a_lamp_lit_particle_dims_with_its_range_and_its_distance_from_the_lamp():
    lamp = Lamp(np.zeros(3), np.array([0.0, 0.0, -1.0]), 2.0, math.radians(60), 10.0)  # at the lens, looking down
    intr = Intrinsics.from_config(CAM)
    c = np.array(JERLOV["II"].c_rgb)
    sums = {}
    for frac in (0.2, 0.4, 0.8):
        img = snow_only([(intr.cx + 0.25, intr.cy + 0.25, frac, 1.0)], 2.0, lamps=[lamp], daylight=False)
        t = frac * 2.0
        e = lamp.intensity_w_sr * np.exp(-c * t) / t**2  # on the beam's axis, the lamp as far as the lens
        np.testing.assert_allclose(img.sum(axis=(0, 1)), particle_power(e, 1e-3, t, c), rtol=0.02, err_msg=str(frac))
        sums[frac] = img.sum()
    assert sums[0.2] > 16 * sums[0.4] > 256 * sums[0.8]  # t^-4 exp(-2 c t): lamp and lens legs
    # Moved away from the lamp (same range from the lens): it gets less light.
    side = Lamp(np.array([0.4, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, math.radians(80), 10.0)
    near = snow_only([(intr.cx + 40, intr.cy, 0.5, 1.0)], 2.0, lamps=[side], daylight=False).sum()
    far = snow_only([(intr.cx - 40, intr.cy, 0.5, 1.0)], 2.0, lamps=[side], daylight=False).sum()
    assert near > 1.5 * far > 0


@pytest.mark.parametrize(("focus_m", "fracs"), [(1.5, (0.5, 0.3)), (0.15, (0.8, 0.7))])
def test_a_particle_is_sharp_at_the_focus_distance_and_blurs_with_defocus(focus_m, fracs):
    # The lens focuses at the seabed's median depth (here a flat seabed at focus_m).
    intr = Intrinsics.from_config(WIDE_OPEN)
    at_focus = snow_only([(intr.cx, intr.cy, 1.0, 0.2)], focus_m, camera=WIDE_OPEN)
    sharp = blob_sigma_px(at_focus)
    assert max(sharp) < 0.7  # a 0.2 mm grain in focus: the half-pixel floor and nothing else
    # Nearer the lens it blurs: sigma = fx A |1/t - 1/focus| / 2.4 with the aperture A = f / N.
    aperture_m = intr.fx * WIDE_OPEN.pixel_pitch_um * 1e-6 / WIDE_OPEN.f_number
    sig = {}
    for frac in fracs:
        img = snow_only([(intr.cx, intr.cy, frac, 0.2)], focus_m, camera=WIDE_OPEN)
        want = intr.fx * aperture_m * (1 / (frac * focus_m) - 1 / focus_m) / 2.4
        sig[frac] = blob_sigma_px(img)
        # Truncated at 3 sigma, the drawn blob's second moment is a few per cent below its sigma.
        np.testing.assert_allclose(sig[frac], [math.hypot(want, 0.5)] * 2, rtol=0.06, err_msg=str(frac))
    assert min(sig[fracs[1]]) > max(sig[fracs[0]]) > max(sharp)


@pytest.mark.parametrize("edge", ["left", "top"])
def test_a_particle_at_the_image_border_is_drawn_clipped_not_dropped(edge):
    intr = Intrinsics.from_config(WIDE_OPEN)
    # The border particle's centre lies outside the first pixel column (row); its range is made that of the
    # inner one (it sits a little nearer the lens along the depth), so the two blobs are the same.
    centre, f = (intr.cx, intr.fx) if edge == "left" else (intr.cy, intr.fy)
    at_in, at_edge, frac = centre + 0.1, -0.4, 0.3
    frac_edge = frac * math.hypot(1, (at_in - centre) / f) / math.hypot(1, (at_edge - centre) / f)
    if edge == "left":
        inside = snow_only([(at_in, intr.cy, frac, 1.0)], 1.5, camera=WIDE_OPEN)
        border = snow_only([(at_edge, intr.cy, frac_edge, 1.0)], 1.5, camera=WIDE_OPEN)
    else:  # rows as columns, so that the checks below read the same
        inside = snow_only([(intr.cx, at_in, frac, 1.0)], 1.5, camera=WIDE_OPEN).transpose(1, 0, 2)
        border = snow_only([(intr.cx, at_edge, frac_edge, 1.0)], 1.5, camera=WIDE_OPEN).transpose(1, 0, 2)
    cols = np.flatnonzero(inside.sum(axis=(0, 2)) > 0)
    assert cols.max() - cols.min() > 10  # a blob several pixels wide
    c0 = round(at_in)  # the column whose offset from the centre matches the border particle's column 0
    right = inside[:, c0 : cols.max() + 1]
    np.testing.assert_allclose(border[:, : right.shape[1]], right, rtol=1e-3, atol=1e-6 * right.max())
    assert border[:, right.shape[1] :].max() == 0
    assert 0.3 * inside.sum() < border.sum() < 0.7 * inside.sum()


def test_the_number_of_particles_follows_the_density_knob():
    rgb = np.zeros((120, 160, 3), np.uint8)
    depth = np.full((120, 160), 1.5, np.float32)

    def form(snow: bool, per_frame: float) -> ImageFormation:
        cfg = WaterConfig(jerlov="II", marine_snow=snow, marine_snow_per_frame=per_frame, **QUIET)
        return ImageFormation(cfg, Intrinsics.from_config(CAM), [], np.random.default_rng(4), 10.0, CAM, daylight=True)

    clean = form(False, 1.0).radiance(rgb, depth).astype(float)
    mean_blobs = {}
    for per_frame in (4.0, 16.0):
        f, n, frames = form(True, per_frame), 0, 10
        for _ in range(frames):
            lit = ((f.radiance(rgb, depth) - clean).max(axis=-1) > 0).astype(np.uint8)
            n += cv2.connectedComponents(lit)[0] - 1  # overlapping blobs count once: a slight undercount
        mean_blobs[per_frame] = n / frames
    assert mean_blobs[4.0] == pytest.approx(4.0, rel=0.3)
    assert mean_blobs[16.0] == pytest.approx(16.0, rel=0.25)


def test_the_fused_camera_frame_with_marine_snow_equals_the_sensor_on_the_radiance():
    # apply() meters the exposure on the smooth terms plus the snow's light and draws the snow into the
    # composed frame: the same frame, in the mean, as exposing the radiance image that has the snow in it.
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, math.radians(55), 10.0)
    rgb = np.full((120, 160, 3), 10, np.uint8)  # a dark seabed under a snowstorm of 5 mm flakes
    depth = np.full((120, 160), 1.5, np.float32)

    def form(snow: bool) -> ImageFormation:
        cfg = WaterConfig(jerlov="3C", marine_snow=snow, marine_snow_per_frame=300, marine_snow_diameter_mm=5.0)
        return ImageFormation(cfg, Intrinsics.from_config(CAM), [lamp], np.random.default_rng(7), None, CAM)

    plain = form(False).apply(rgb, depth).astype(float)
    fused = form(True).apply(rgb, depth).astype(float)
    ref_form = form(True)
    ref = ref_form.sensor.expose(ref_form.radiance(rgb, depth).copy()).astype(float)
    # The snow is bright enough to move the exposure: the background darkens under it in both paths.
    assert np.median(fused) < 0.9 * np.median(plain)
    np.testing.assert_allclose(np.median(fused, axis=(0, 1)), np.median(ref, axis=(0, 1)), rtol=0.05, atol=1)
    np.testing.assert_allclose(fused.mean(axis=(0, 1)), ref.mean(axis=(0, 1)), rtol=0.05)
    spots_fused = (fused - plain).max(axis=-1) > 30
    spots_ref = (ref - plain).max(axis=-1) > 30
    assert spots_fused.sum() > 50
    assert (spots_fused & spots_ref).sum() > 0.8 * spots_ref.sum()  # the same particles, in the same places
