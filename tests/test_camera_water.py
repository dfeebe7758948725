"""Underwater image formation behaves physically: spectral attenuation, backscatter, lamps, noise."""

import itertools

import numpy as np
import pytest

from auvsim.camera import Intrinsics, water_type
from auvsim.camera.water import JERLOV, ImageFormation, Lamp, water_for_route
from auvsim.config import CameraConfig, WaterConfig


def coef(f: ImageFormation, z: float) -> tuple[np.ndarray, np.ndarray]:
    mult, add = f.coefficients(np.full((120, 160), z, np.float32))
    return mult.copy(), add.copy()  # the formation reuses its buffers


def formation(jerlov: str = "II", lamps=None, **kw) -> ImageFormation:
    intr = Intrinsics.from_config(CameraConfig(width_px=160, height_px=120))
    cfg = WaterConfig(jerlov=jerlov, **kw)
    return ImageFormation(cfg, intr, lamps or [], np.random.default_rng(0))


def test_red_attenuates_fastest_in_oceanic_water():
    f = formation("II")
    near, _ = coef(f, 1.0)
    far, _ = coef(f, 4.0)
    kept = far[60, 80] / near[60, 80]  # R, G, B fraction of the direct signal kept over 3 m more water
    assert kept[0] < kept[1] and kept[0] < kept[2]
    # Oceanic water passes blue best; turbid coastal water passes green best (Jerlov).
    assert kept[2] > kept[1]
    f9 = formation("9C")
    n9, _ = coef(f9, 1.0)
    f9_far, _ = coef(f9, 4.0)
    k9 = f9_far[60, 80] / n9[60, 80]
    assert k9[1] > k9[2] and k9[1] > k9[0]


def test_backscatter_grows_with_range_towards_b_inf():
    f = formation("5C")
    adds = [coef(f, z)[1][60, 80] for z in (0.5, 1.5, 5.0, 500.0)]
    for a, b in itertools.pairwise(adds):
        assert np.all(b > a)
    np.testing.assert_allclose(adds[-1], 255.0 * np.array(JERLOV["5C"].b_inf_rgb), rtol=1e-3)


def test_black_scene_shows_only_backscatter_and_turbid_water_is_brighter():
    rgb = np.zeros((120, 160, 3), np.uint8)
    depth = np.full((120, 160), 3.0, np.float32)
    clear = formation("I", shot_noise_e_per_dn=0, read_noise_dn=0).apply(rgb, depth)
    turbid = formation("9C", shot_noise_e_per_dn=0, read_noise_dn=0).apply(rgb, depth)
    assert turbid.mean() > clear.mean() > 0


def test_lamp_light_falls_off_with_distance_and_off_axis():
    lamp = Lamp(np.zeros(3), np.array([0.0, 0.0, -1.0]), 2.0, np.radians(60), 1.0)
    f = formation("I", lamps=[lamp], vignetting=False, backscatter_gain=0.0)
    near, _ = coef(f, 1.5)
    far, _ = coef(f, 3.0)
    # Inverse square on the way down plus attenuation: more than 4x darker at twice the altitude.
    assert near[60, 80, 1] / far[60, 80, 1] > 4.0
    assert near[60, 80, 1] > near[2, 2, 1]  # the spot and the longer oblique path darken the corners


def test_noise_is_seeded_and_grows_with_signal():
    rgb = np.full((120, 160, 3), 40, np.uint8)
    depth = np.full((120, 160), 1.5, np.float32)
    a = formation("I", backscatter_gain=0.0, blur_sigma_px=0.0).apply(rgb, depth)
    b = formation("I", backscatter_gain=0.0, blur_sigma_px=0.0).apply(rgb, depth)
    assert np.array_equal(a, b)
    bright = formation("I", backscatter_gain=0.0, blur_sigma_px=0.0, exposure=4.0).apply(rgb, depth)
    assert bright[..., 1].astype(float).std() > a[..., 1].astype(float).std()


def test_auto_water_type_by_depth():
    cfg = WaterConfig()
    assert water_type(cfg, 775.0).name == "II"
    assert water_type(cfg, 15.0).name == "5C"
    assert water_for_route(cfg, 15.0).jerlov == "5C"
    assert {"I", "II", "1C", "5C", "9C"} <= set(JERLOV)
    with pytest.raises(KeyError):
        water_type(WaterConfig(jerlov="XX"))


def test_marine_snow_adds_seeded_bright_particles():
    rgb = np.full((120, 160, 3), 30, np.uint8)
    depth = np.full((120, 160), 1.5, np.float32)
    quiet = dict(shot_noise_e_per_dn=0, read_noise_dn=0, blur_sigma_px=0.0)
    clean = formation("II", **quiet).apply(rgb, depth)
    snow_a = formation("II", marine_snow=True, marine_snow_per_frame=40, **quiet).apply(rgb, depth)
    snow_b = formation("II", marine_snow=True, marine_snow_per_frame=40, **quiet).apply(rgb, depth)
    assert np.array_equal(snow_a, snow_b)
    brighter = (snow_a.astype(int) - clean.astype(int)).max(axis=-1) > 5
    assert brighter.sum() > 20  # particles light up pixels...
    assert brighter.mean() < 0.2  # ...but do not veil the frame
    assert np.all(snow_a.astype(int) >= clean.astype(int))
