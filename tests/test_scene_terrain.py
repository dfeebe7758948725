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


def test_a_block_of_rows_has_the_whole_grids_vertices_normals_and_faces_bit_for_bit():
    t = build_terrain(reference_route(4), load_config().scene)
    na, nn = t.shape
    v, n, f = t.vertices_enu_m(), t.normals_enu(), t.faces()
    n_cells = (na - 1) * (nn - 1)
    for i0, i1 in ((0, 3), (5, 9), (na - 4, na - 1), (0, na - 1)):
        rows = slice(i0 * nn, (i1 + 1) * nn)
        assert np.array_equal(t.vertices_enu_m((i0, i1)), v[rows])
        assert np.array_equal(t.normals_enu((i0, i1)), n[rows])  # central differences across the block's edges
        # The block's cells, lower triangles then upper, are the whole grid's, shifted to the block's vertices.
        cells = np.arange(i0 * (nn - 1), i1 * (nn - 1))
        want = np.concatenate([f[cells], f[cells + n_cells]]) - i0 * nn
        assert np.array_equal(t.faces((i0, i1)), want)
    assert not np.allclose(n[:, 2], 1.0)  # sloped: a normal formula that ignored the slope would not pass


def _straight_route(length_m: float, tmp_path):
    from auvsim.routes import route_from_config

    p = tmp_path / f"straight_{length_m:g}.csv"
    x = np.arange(0.0, length_m + 1e-9, 5.0)
    p.write_text("x,y\n" + "\n".join(f"{a:.3f},0.0" for a in x) + "\n")
    cfg = load_config(None, [f"route.file={p}", "route.initial_uncertainty_m=5", "scene.relief_halfwidth_m=0"])
    return route_from_config(cfg.route), cfg.scene


def test_terrain_spacing_stops_growing_with_route_length_beyond_the_budget_length(tmp_path):
    r_short, sc = _straight_route(100.0, tmp_path)
    r_mid, _ = _straight_route(sc.terrain_budget_length_m - 2 * sc.terrain_margin_m, tmp_path)
    r_long, _ = _straight_route(2000.0, tmp_path)
    t_short, t_mid, t_long = (build_terrain(r, sc) for r in (r_short, r_mid, r_long))
    # Within the budget length the whole grid spends the triangle budget; a longer route keeps that spacing.
    assert t_short.da_m < t_mid.da_m
    assert t_long.da_m == pytest.approx(t_mid.da_m, rel=0.02)
    assert 2 * np.prod(np.subtract(t_mid.shape, 1)) <= 1.1 * sc.terrain_max_triangles  # (cells rounded up)
    assert t_long.shape[0] > 5 * t_mid.shape[0]  # the long grid holds its length in rows, not coarser cells


def test_bad_terrain_budget_length_is_a_one_line_error(auvsim_cli):
    rc, err = auvsim_cli(["routes", "--set", "scene.terrain_budget_length_m=0"])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "scene.terrain_budget_length_m" in lines[0] and "0" in lines[0]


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
