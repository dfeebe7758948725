"""Tiled scenes: tile meshes equal the whole route's, a tile draws the whole scene's frame, missions build lazily."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.routes import route_from_config
from auvsim.scene import build_scene
from auvsim.scene.build import CABLE_TEXTURE_TILE_M, terrain_blocks
from auvsim.scene.cable import build_cable_meshes, cable_texcoords
from auvsim.scene.classes import CLASS_ID
from auvsim.scene.tiles import TiledScene, cable_chunk_meshes

# A far clip of 5 m and 8 m tiles: each tile model holds ~24 m of the 40 m route, so a frame drawn from it
# is a real test of what the tile leaves out.
TILE_SETS = ["camera.zfar_m=5", "scene.tile_length_m=8", "camera.width_px=160", "camera.height_px=120"]


@pytest.fixture(scope="module")
def tiled_cfg(short_route_sets):
    return load_config(None, [*short_route_sets, *TILE_SETS, "scene.clutter=typical", "scene.chunk_length_m=2"])


def test_tile_chunk_meshes_equal_the_whole_route_sweep_bit_for_bit(tiled_cfg):
    route = route_from_config(tiled_cfg.route)
    ts = TiledScene(route, tiled_cfg, clutter=False)
    whole = build_cable_meshes(ts.profile, tiled_cfg.scene)
    tcs = cable_texcoords(ts.profile, tiled_cfg.scene, CABLE_TEXTURE_TILE_M)
    n = len(whole.vertices)
    assert n >= 10
    # Out of order and a subset: each chunk depends on its own samples and its neighbours' only.
    ids = [n - 1, 0, n // 2, 1]
    for i, v, nrm, tc, f in cable_chunk_meshes(ts.profile, tiled_cfg.scene, ids):
        assert np.array_equal(v, whole.vertices[i]) and np.array_equal(nrm, whole.normals[i])
        assert np.array_equal(f, whole.faces[i]) and np.array_equal(tc, tcs[i])


def test_oracle_scene_builds_no_render_model_until_asked(tiled_cfg):
    route = route_from_config(tiled_cfg.route)
    ts = TiledScene(route, tiled_cfg, clutter=False)
    assert not ts.has_render_model and ts.rebuilds == 0 and not ts.cache_hit
    ts.sync()  # nothing to sync without a render model
    assert not ts.has_render_model
    assert ts.model.nq == ts.physics_model.nq  # reading the model builds the camera's tile
    assert ts.has_render_model and ts.rebuilds == 1


def _place(whole, ts, xy, heading):
    whole.place_vehicle(xy, 1.5, heading)
    ts.physics_data.qpos[:] = whole.data.qpos
    mujoco.mj_forward(ts.physics_model, ts.physics_data)
    ts.sync() if ts.has_render_model else ts.ensure_tile()
    r = whole.clutter_radius_m(1.5)
    whole.cull(xy, r, r)
    ts.cull(xy, r, r)


def test_a_tile_draws_the_whole_scenes_frame_at_the_same_pose(tiled_cfg):
    from auvsim.camera import CameraRenderer

    route = route_from_config(tiled_cfg.route)
    whole = build_scene(route, tiled_cfg, cache_dir=None, clutter=True)
    ts = TiledScene(route, tiled_cfg, clutter=True)
    cam = tiled_cfg.camera
    rw = CameraRenderer(whole.model, cam, whole.camera_name, segmentation=True, water=None)
    rt = None
    pts = route.points_enu_m
    tiles = set()
    try:
        seen = {"cable": 0, "sediment_mound": 0}
        for arc in (3.0, 12.0, 16.0, 25.0, 31.0, 38.0):  # 16-22 m is buried: a mound at 16 m
            i = int(np.searchsorted(route.arc_m, arc))
            _place(whole, ts, pts[i, :2] + [0.2, -0.1], 0.3)
            tiles.add(ts._tile_index)
            if rt is None:
                rt = CameraRenderer(ts.model, cam, ts.camera_name, segmentation=True, water=None)
            elif rt.model is not ts.model:
                rt.set_model(ts.model)
            # The tile holds a strict subset of the scene, and still every cable chunk within zfar of the camera.
            assert ts.model.ngeom < whole.model.ngeom and len(ts.cable_geom_ids) < len(whole.cable_geom_ids)
            a, b = rw.render(whole.data, 0.0), rt.render(ts.data, 0.0)
            ca = np.where(a.segmentation[..., 0] >= 0, whole.geom_class[a.segmentation[..., 0]], -1)
            cb = np.where(b.segmentation[..., 0] >= 0, ts.geom_class[b.segmentation[..., 0]], -1)
            for cls in seen:
                seen[cls] += int((ca == CLASS_ID[cls]).sum())
            np.testing.assert_array_equal(ca, cb)  # labels: identical
            np.testing.assert_array_equal(a.depth_m, b.depth_m)
            # Colour: identical too.
            d = np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max(axis=2)
            assert d.max() == 0
        assert seen["cable"] > 1000 and seen["sediment_mound"] > 1000  # what the tile must keep was in view
    finally:
        rw.close()
        if rt is not None:
            rt.close()
    assert len(tiles) >= 3 and ts.rebuilds == len(tiles)


def test_tile_holds_everything_within_reach_of_its_core(tiled_cfg):
    route = route_from_config(tiled_cfg.route)
    ts = TiledScene(route, tiled_cfg, clutter=True)
    assert ts.reach_m == pytest.approx(5.0 + 1.0 + 2.0)  # zfar + lamp reach + hysteresis (a quarter tile)
    k = ts.tile_index(route.points_enu_m[len(route.arc_m) // 2, :2])
    tile = ts.build_tile(k)
    lo, hi = ts.tile_range_m(k)
    shown = {int(round(a0 * 1e6)) for a0 in tile.chunk_arc_m[:, 0]}
    frame = ts.terrain.frame
    # Every chunk with a sample in [lo, hi] along is in the tile; chunks wholly outside are not.
    for (i0, i1), (a0, _a1) in zip(ts._bounds, ts._chunk_arc, strict=True):
        along = frame.to_cable(ts.profile.centre_enu_m[i0 : i1 + 1, :2])[:, 0]
        inside = bool(np.any((along >= lo) & (along <= hi)))
        far = along.min() > hi + 0.5 or along.max() < lo - 0.5
        key = int(round(a0 * 1e6))
        assert (key in shown) if inside else True
        assert (key not in shown) if far else True
    # Clutter geoms: the tile's are exactly the whole scene's whose footprint reaches the range, in its order.
    whole = ts.clutter.whole()
    ca = frame.to_cable(whole.geom_centre_xy)[:, 0]
    want = np.flatnonzero((ca + whole.geom_radius_m >= lo) & (ca - whole.geom_radius_m <= hi))
    assert 0 < len(want) < len(ca)
    got = tile.clutter
    np.testing.assert_array_equal(got.geom_pos, whole.geom_pos[want])
    np.testing.assert_array_equal(got.geom_quat, whole.geom_quat[want])
    for gm, wm in zip(got.geom_mesh, whole.geom_mesh[want], strict=True):
        a, b = got.meshes[gm], whole.meshes[wm]
        assert a.name == b.name and np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


def test_tile_stays_while_the_camera_is_within_the_hysteresis(tiled_cfg):
    route = route_from_config(tiled_cfg.route)
    ts = TiledScene(route, tiled_cfg, clutter=False)
    frame = ts.terrain.frame
    a0 = ts.terrain.a0_m + 2 * ts.tile_length_m
    xy = lambda a: frame.to_world(np.array([[a, 0.0]]))[0]  # noqa: E731
    ts.ensure_tile(xy(a0 + 1.0))
    assert ts._tile_index == 2
    ts.ensure_tile(xy(a0 - 0.9 * ts.hysteresis_m))  # just behind the core: kept
    ts.ensure_tile(xy(a0 + ts.tile_length_m + 0.9 * ts.hysteresis_m))  # just ahead: kept
    assert ts.rebuilds == 1
    ts.ensure_tile(xy(a0 + ts.tile_length_m + 1.1 * ts.hysteresis_m))
    assert ts._tile_index == 3 and ts.rebuilds == 2
    # Tile 2 holds its core [a0, a0 + L) and the reach either side.
    assert ts.tile_range_m(2) == pytest.approx((a0 - ts.reach_m, a0 + ts.tile_length_m + ts.reach_m))
    # Sub-metre tiles work the same way: half a metre on, the camera is in the next tile.
    tiny = TiledScene(route, tiled_cfg, clutter=False, tile_length_m=0.5)
    tiny.ensure_tile(xy(a0 + 0.1))
    tiny.ensure_tile(xy(a0 + 0.85))
    assert tiny.rebuilds == 2


def test_rendered_mission_on_tiles_matches_the_whole_scene_mission(short_route_sets):
    from auvsim.mission import Mission

    sets = [*short_route_sets, *TILE_SETS, "detector.kind=opencv", "run.time_limit_s=40", "scene.clutter=light"]
    runs = {}
    # 4 m tiles: the vehicle crosses tiles within 40 s whichever way the detector sends it.
    for tile in ("4", "0"):
        m = Mission(load_config(None, [*sets, f"scene.tile_length_m={tile}"]))
        res = m.run()
        runs[tile] = (m, res)
    tiled, whole = runs["4"][0], runs["0"][0]
    assert tiled.scene.rebuilds >= 2  # it crossed tiles
    assert not hasattr(whole.scene, "rebuilds")
    tr_t = tiled.log.trajectory_columns("true_x_m", "true_y_m")
    tr_w = whole.log.trajectory_columns("true_x_m", "true_y_m")
    np.testing.assert_allclose(tr_t, tr_w, atol=1e-9)
    assert runs["4"][1]["n_observations"] == runs["0"][1]["n_observations"] > 0


def test_oracle_mission_never_compiles_a_render_model(short_route_sets):
    from auvsim.mission import Mission

    m = Mission(load_config(None, [*short_route_sets, "run.time_limit_s=20"]))
    m.run()
    assert isinstance(m.scene, TiledScene) and not m.scene.has_render_model
    m.reset(3)
    assert not m.scene.has_render_model


def test_bad_tile_length_is_a_one_line_error(auvsim_cli):
    rc, err = auvsim_cli(["routes", "--set", "scene.tile_length_m=-5"])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "scene.tile_length_m" in lines[0]


def test_tile_meshes_only_the_relief_blocks_within_its_reach(tiled_cfg):
    from auvsim.scene.relief import relief_tiles

    route = route_from_config(tiled_cfg.route)
    ts = TiledScene(route, tiled_cfg, clutter=False)
    rel = ts.terrain.relief
    assert rel is not None
    k = ts.tile_index(route.points_enu_m[len(route.arc_m) // 2, :2])
    tile = ts.build_tile(k)
    lo, hi = ts.tile_range_m(k)
    frame = ts.terrain.frame
    whole = relief_tiles(ts.terrain, tiled_cfg.scene.relief_tile_m)
    along = [frame.to_cable(t.vertices[:, :2])[:, 0] for t in whole]
    # The relief tiles of the terrain blocks the tile holds: every one reaching into its range, and those sharing
    # a held block (never beyond the held blocks' rows).
    blocks = terrain_blocks(ts.terrain, tiled_cfg.scene, 0.5 * tiled_cfg.camera.zfar_m)
    a0, da = ts.terrain.a0_m, ts.terrain.da_m
    held = [(i0, i1) for i0, i1 in blocks if a0 + i1 * da >= lo and a0 + i0 * da <= hi]
    assert 0 < len(held) < len(blocks)
    b_lo, b_hi = a0 + held[0][0] * da, a0 + held[-1][1] * da
    want = [t for t, a in zip(whole, along, strict=True) if a.min() >= b_lo - 1e-9 and a.max() <= b_hi + 1e-9]
    reach = [t for t, a in zip(whole, along, strict=True) if a.max() >= lo - 1e-9 and a.min() <= hi + 1e-9]
    assert 0 < len(reach) <= len(want) < len(whole)
    got = sorted(map(tuple, np.round(tile.relief.centre_xy, 9)))
    assert got == sorted(tuple(np.round(t.centre_xy, 9)) for t in want)
    assert set(map(tuple, np.round([t.centre_xy for t in reach], 9))) <= set(got)
    # Each held block is the whole scene's mesh: the same vertex count in the compiled model.
    for t in want:
        name = next(
            tile.model.geom(int(g)).name
            for g, ti in zip(tile.relief.fine_ids, tile.relief.fine_tile, strict=True)
            if np.allclose(tile.relief.centre_xy[ti], t.centre_xy)
        )
        mesh = tile.model.mesh(int(tile.model.geom(name).dataid[0]))
        assert int(mesh.vertnum[0]) == len(t.vertices)
    # Only the cells something looked at were computed: far fewer than the route's.
    ts2 = TiledScene(route, tiled_cfg, clutter=False)
    ts2.build_tile(k)
    assert 0 < ts2.terrain.relief.cached_cells < len(rel.cells_ij)


def test_relief_budget_applies_to_one_tile_not_the_route(tiled_cfg, short_route_sets):
    from auvsim.errors import ConfigError

    route = route_from_config(tiled_cfg.route)
    ts = TiledScene(route, tiled_cfg, clutter=False)
    k = ts.tile_index(route.points_enu_m[len(route.arc_m) // 2, :2])
    ts.build_tile(k)
    rel = ts.terrain.relief
    assert 0 < rel.cached_cells < len(rel.cells_ij)  # the tile meshed (and computed) a share of the route's cells
    cfg = load_config(
        None,
        [*short_route_sets, *TILE_SETS, "scene.chunk_length_m=2", f"scene.relief_max_triangles={rel.triangles - 1}"],
    )
    TiledScene(route, cfg, clutter=False).build_tile(k)  # the route's relief is over budget, one tile's is not
    with pytest.raises(ConfigError, match=r"relief_max_triangles = 1000: .* within one render tile's reach") as err:
        small = load_config(None, [*short_route_sets, *TILE_SETS, "scene.relief_max_triangles=1000"])
        TiledScene(route, small, clutter=False).build_tile(k)
    assert len(str(err.value).splitlines()) == 1


def test_a_long_routes_tile_draws_only_the_clutter_and_terrain_near_it(tmp_path):
    p = tmp_path / "long.csv"
    x = np.arange(0.0, 2000.0 + 1e-9, 2.0)
    p.write_text("x,y\n" + "\n".join(f"{a:.3f},{3.0 * np.sin(a / 70.0):.4f}" for a in x) + "\n")
    sets = [f"route.file={p}", "route.initial_uncertainty_m=5", "route.depth_m=775", "scene.clutter=typical"]
    cfg = load_config(None, sets)
    route = route_from_config(cfg.route)
    ts = TiledScene(route, cfg, clutter=True)
    assert ts.clutter.cells_drawn == 0  # nothing drawn until a tile asks
    k = ts.tile_index(route.points_enu_m[len(route.arc_m) // 2, :2])
    tile = ts.build_tile(k)
    lo, hi = ts.tile_range_m(k)
    assert 0 < ts.clutter.cells_drawn <= len(ts.clutter.cells_reaching(lo, hi)) < ts.clutter.n_cells / 4
    # The tile's terrain: its blocks near the range, a small share of the route's rows.
    verts = sum(int(tile.model.mesh_vertnum[int(tile.model.geom_dataid[g])]) for g in tile.terrain_block_ids)
    rows = ts.terrain.shape[0]
    assert verts < 0.25 * rows * ts.terrain.shape[1]
    # The same cells as a short route's: the budget spans scene.terrain_budget_length_m, not the route.
    la, ln = ts.terrain.extent_m
    budget_spacing = np.sqrt(2.0 * cfg.scene.terrain_budget_length_m * ln / cfg.scene.terrain_max_triangles)
    assert ts.terrain.da_m == pytest.approx(budget_spacing, rel=0.05) and la > 5 * cfg.scene.terrain_budget_length_m
