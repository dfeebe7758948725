"""Terrain grid: the one-point height lookup equals the array lookup exactly; the sediment texture's grain."""

import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.routes import reference_route
from auvsim.scene.terrain import build_terrain


@pytest.mark.parametrize("path", [1, 4])
def test_scalar_height_is_the_array_height_exactly_inside_and_outside_the_grid(path):
    t = build_terrain(reference_route(path), load_config().scene)
    rng = np.random.default_rng(path)
    centre = t.frame.origin_xy_m
    xy = np.asarray(centre) + rng.uniform(-400, 400, (3000, 2))  # well beyond the grid: edge clamping too
    arr = t.height_m(xy[:, 0], xy[:, 1])
    one = np.array([float(t.height_m(x, y)) for x, y in xy])
    assert np.array_equal(arr, one)
    assert np.ptp(arr) > 0.1  # relief, not a flat plane that any formula would match
    assert np.ndim(t.height_m(np.array(xy[0, 0]), np.array(xy[0, 1]))) == 0


def test_sediment_texture_has_grain_at_the_cameras_pixel_scale():
    # At 1.5 m a pixel spans ~2.7 mm of seabed: texels no larger than that, carrying mm-scale grain contrast
    # (the smooth blobs alone looked out of focus next to the sharp cable).
    import math

    from auvsim.scene.terrain import RippleField, sediment_texture

    cfg = load_config()
    sc, cam = cfg.scene, cfg.camera
    lam = 0.6
    tile_m = sc.texture_ripple_periods * lam
    pixel_m = 2 * 1.5 * math.tan(math.radians(cam.fovx_deg) / 2) / cam.width_px
    assert tile_m / sc.texture_size_px <= pixel_m
    rip = RippleField(np.array([1.0, 0.0]), lam, 0.0, 0.015)
    g = sediment_texture(
        rip, sc.texture_ripple_periods, sc.texture_size_px, np.random.default_rng(0), (0.42, 0.39, 0.33)
    )
    g = g[..., 1].astype(float)
    hp = g - 0.25 * (np.roll(g, 1, 0) + np.roll(g, -1, 0) + np.roll(g, 1, 1) + np.roll(g, -1, 1))
    assert np.median(np.abs(hp)) > 0.01 * g.mean()  # texel-to-texel grain, not only sparse grit (0.0025 before)
    flat = sediment_texture(
        rip, sc.texture_ripple_periods, sc.texture_size_px, np.random.default_rng(0), (0.42, 0.39, 0.33), grain=0.0
    )
    hp0 = flat[..., 1].astype(float)
    hp0 = hp0 - 0.25 * (np.roll(hp0, 1, 0) + np.roll(hp0, -1, 0) + np.roll(hp0, 1, 1) + np.roll(hp0, -1, 1))
    assert np.median(np.abs(hp0)) < 0.3 * np.median(np.abs(hp))  # the knob turns the grain off
    again = sediment_texture(
        rip, sc.texture_ripple_periods, sc.texture_size_px, np.random.default_rng(0), (0.42, 0.39, 0.33)
    )
    assert np.array_equal(again[..., 1], g.astype(np.uint8))  # seeded: the same texture


@pytest.mark.parametrize("setting", ["scene.texture_grain=-0.1", "scene.texture_grain=4", "scene.texture_grain=x"])
def test_bad_texture_grain_exits_2_with_one_line(tmp_path, capsys, setting):
    from auvsim.cli import main

    rc = main(["scene", "--path", "1", "--out", str(tmp_path / "o"), "--set", setting])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert "texture_grain" in err and len(err.splitlines()) == 1
