"""Seabed clutter: presets, seeded reproducibility, resting on the terrain, class ids in segmentation, culling."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

from auvsim.camera import CameraRenderer
from auvsim.camera.labels import CLASS_ID, SEG_CLASSES, cable_mask, class_map
from auvsim.config import load_config
from auvsim.routes import reference_route
from auvsim.scene import build_scene
from auvsim.scene.clutter import resolve_densities, rock_diameters
from auvsim.scene.clutter_presets import PRESETS, preset_densities

# Tests of the clutter cache and budget leave the ripple relief out (clutter still lies on the terrain): ~1.4 s a
# build of route 4 instead of ~2.5 s.
NO_RELIEF = ["scene.relief_halfwidth_m=0"]


@pytest.fixture(scope="module")
def heavy():
    return build_scene(reference_route(1), load_config(overrides=["scene.clutter=heavy"]), cache_dir=None)


def _classes_of(scene) -> set[int]:
    return {int(c) for c in scene.clutter.geom_class}


def test_class_table_is_one_consistent_table():
    ids = [c.id for c in SEG_CLASSES]
    assert ids == list(range(len(ids)))
    assert CLASS_ID["seabed"] == 0 and CLASS_ID["cable"] == 1
    assert len({c.name for c in SEG_CLASSES}) == len(ids)


def test_presets_grow_from_none_to_heavy_at_both_sites():
    for shallow in (False, True):
        d = [preset_densities(p, shallow) for p in PRESETS]
        assert all(v == 0 for v in vars(d[0]).values())
        for a, b in itertools.pairwise(d):
            assert all(getattr(b, k) >= getattr(a, k) for k in vars(a)), (a, b)
    # Plymouth's shelf carries more gravel and shell than the Hydrate Ridge mud.
    assert preset_densities("typical", True).gravel_cover > preset_densities("typical", False).gravel_cover


def test_density_knob_overrides_the_preset_and_minus_one_keeps_it():
    sc = load_config(overrides=["scene.clutter=light", "scene.clutter_debris_per_ha=7.5"]).scene
    d = resolve_densities(sc, shallow=False)
    assert d.debris_per_ha == 7.5
    assert d.rock_cover == preset_densities("light", False).rock_cover


def test_rock_sizes_follow_golombek_rapp_more_big_rocks_when_rockier():
    rng = np.random.default_rng(0)
    sparse = rock_diameters(rng, 0.02, 0.05, 1.2, 20000)
    rocky = rock_diameters(rng, 0.2, 0.05, 1.2, 20000)
    assert sparse.min() >= 0.05 and sparse.max() <= 1.2
    assert np.mean(rocky > 0.2) > 2 * np.mean(sparse > 0.2)


def test_none_has_no_clutter_and_heavy_has_every_distractor_kind(heavy):
    none = build_scene(reference_route(1), load_config(overrides=["scene.clutter=none"]), cache_dir=None)
    assert len(none.clutter_geom_ids) == 0
    want = {CLASS_ID[k] for k in ("rock", "linear_debris", "trawl_scar", "gravel_shell", "biota")}
    assert want <= _classes_of(heavy)
    assert len(heavy.clutter_geom_ids) > len(none.clutter_geom_ids)


def test_same_seed_same_clutter_other_seed_other_clutter(heavy):
    cfg = load_config(overrides=["scene.clutter=heavy"])
    again = build_scene(reference_route(1), cfg, cache_dir=None)
    assert np.array_equal(heavy.model.geom_pos, again.model.geom_pos)
    assert np.array_equal(heavy.model.mesh_vert, again.model.mesh_vert)
    assert np.array_equal(heavy.geom_class, again.geom_class)
    other = build_scene(
        reference_route(1), load_config(overrides=["scene.clutter=heavy", "scene.seed=3"]), cache_dir=None
    )
    n = min(len(other.clutter.geom_pos), len(heavy.clutter.geom_pos))
    assert not np.allclose(other.clutter.geom_pos[:n], heavy.clutter.geom_pos[:n])


def test_some_linear_debris_crosses_or_lies_beside_the_route(heavy):
    c = heavy.clutter
    deb = c.geom_class == CLASS_ID["linear_debris"]
    from scipy.spatial import cKDTree

    tree = cKDTree(heavy.route.points_enu_m[:, :2])
    near = 0
    for g in np.flatnonzero(deb):
        v = c.meshes[c.geom_mesh[g]].vertices
        near += int(tree.query(v[:, :2])[0].min() < 1.0)
    assert near >= 2


def _ray_down(scene, xy, geom_ids, group):
    """Height of the first hit among `geom_ids` (others moved to a hidden group) straight down at xy."""
    m, d = scene.model, scene.data
    saved = m.geom_group.copy()
    m.geom_group[:] = 5
    m.geom_group[geom_ids] = group
    gid = np.zeros(1, np.int32)
    top = np.array([xy[0], xy[1], float(scene.terrain_height_m(xy[0], xy[1])) + 2.0])
    groups = np.zeros(6, np.uint8)
    groups[group] = 1
    dist = mujoco.mj_ray(m, d, top, np.array([0.0, 0.0, -1.0]), groups, 1, -1, gid)
    m.geom_group[:] = saved
    return (top[2] - dist) if dist >= 0 else None, int(gid[0])


def test_clutter_rests_on_the_terrain(heavy):
    """Rays on the compiled model: every sampled clutter object's lowest point lies within a few cm of the terrain,
    none floats (its base is at or below the surface)."""
    s = heavy
    mujoco.mj_forward(s.model, s.data)
    rng = np.random.default_rng(0)
    gaps = []
    for g in rng.choice(len(s.clutter_geom_ids), 120, replace=False):
        gid = int(s.clutter_geom_ids[g])
        mid = int(s.model.geom_dataid[gid])  # the compiled mesh (MuJoCo recentres it on its own frame)
        a = int(s.model.mesh_vertadr[mid])
        v_local = s.model.mesh_vert[a : a + int(s.model.mesh_vertnum[mid])].astype(float)
        r = s.data.geom_xmat[gid].reshape(3, 3)
        v = v_local @ r.T + s.data.geom_xpos[gid]
        low = v[np.argsort(v[:, 2])[:1]]  # the lowest vertex
        ground = float(s.terrain_height_m(low[0, 0], low[0, 1]))
        gaps.append(low[0, 2] - ground)
        # And a ray at the object's centre hits it, above the terrain (it is drawn, not sunk out of sight).
        hit, hit_id = _ray_down(s, v.mean(axis=0)[:2], [gid], 1)
        if hit is not None:
            assert hit_id == gid and hit >= ground - 0.02
    gaps = np.asarray(gaps)
    assert gaps.max() < 0.01, gaps.max()  # nothing floats more than 1 cm above the terrain
    assert gaps.min() > -0.3, gaps.min()  # and nothing is swallowed (at most a third of a boulder sunk)


def test_segmentation_class_ids_match_the_geoms_and_cable_mask_is_exact(heavy):
    s = heavy
    cfg = load_config().camera
    cfg.width_px, cfg.height_px = 64, 48
    found = set()
    with CameraRenderer(s.model, cfg, s.camera_name, water=None, segmentation=True) as cam:
        rng = np.random.default_rng(2)
        for g in rng.choice(len(s.clutter_geom_ids), 25, replace=False):
            xy = s.clutter.geom_centre_xy[g]
            s.place_vehicle(xy, 1.5, 0.0)
            seg = cam.render_segmentation(s.data)
            cls = class_map(seg, s.geom_class)
            ids = seg[..., 0]
            geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
            assert np.array_equal(cls[geom], s.geom_class[ids[geom]].astype(np.uint8))
            assert np.all(cls[~geom] == 0)
            assert np.array_equal(cls == CLASS_ID["cable"], cable_mask(seg, s.cable_geom_ids))
            found |= set(np.unique(cls).tolist())
    assert CLASS_ID["seabed"] in found and len(found - {0, 1}) >= 2


def test_segmentation_decodes_ids_beyond_255_geoms(heavy):
    """With every clutter geom shown the scene holds > 255 geoms: ids must still decode to the right geoms."""
    s = heavy
    cfg = load_config().camera
    cfg.width_px, cfg.height_px = 64, 48
    with CameraRenderer(s.model, cfg, s.camera_name, water=None, segmentation=True) as cam:
        g = int(np.argmax(s.clutter_geom_ids))  # the last clutter geom: a high id
        s.place_vehicle(s.clutter.geom_centre_xy[g], 1.5, 0.0)
        s.cull_clutter(s.clutter.geom_centre_xy[g], np.inf)
        seg = cam.render_segmentation(s.data)
        assert cam._scene.ngeom > 255
        assert int(s.clutter_geom_ids[g]) in set(np.unique(seg[..., 0]).tolist())
        assert seg[..., 0].max() < s.model.ngeom


def test_cull_clutter_shows_only_nearby_geoms(heavy):
    s = heavy
    xy = s.clutter.geom_centre_xy[0]
    shown = s.cull_clutter(xy, 3.0)
    assert 1 <= shown < len(s.clutter_geom_ids)
    groups = s.model.geom_group[s.clutter_geom_ids]
    assert groups[0] == 1 and np.sum(groups == 1) == shown
    assert s.cull_clutter(xy, np.inf) == len(s.clutter_geom_ids)


def test_bad_clutter_preset_is_one_line_exit_2(tmp_path, capsys):
    from auvsim.cli import main

    rc = main(["scene", "--path", "1", "--out", str(tmp_path / "o"), "--set", "scene.clutter=extreme"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "scene.clutter" in err and "extreme" in err and "typical" in err


def test_mounds_rise_over_burial_transitions_and_leave_exposed_cable_alone():
    s = build_scene(reference_route(1), load_config(), cache_dir=None)
    cfg = load_config().scene
    prof = s.profile
    d = cfg.cable_diameter_m
    assert len(s.mound_geom_ids) >= 1
    u = np.full(prof.arc_m.shape, -np.inf)
    for a, b in s.route.buried_intervals_m:
        u = np.maximum(u, np.minimum(prof.arc_m - a, b - prof.arc_m))
    t = cfg.transition_length_m
    at_edge = np.abs(u - 0.5 * t) < 0.05  # where the cable has just gone fully under
    far_out = u < -0.5 * t - cfg.scour_length_m - 0.1
    assert prof.mound_m[at_edge].min() == pytest.approx(cfg.mound_height_diameters * d, rel=0.05)
    assert np.all(prof.mound_m[far_out] == 0) and np.all(prof.berm_m[far_out] == 0)
    # Berms flank the exposed cable just before each transition.
    before = (u > -0.5 * t - 0.3) & (u < -0.5 * t - 0.05)
    assert prof.berm_m[before].min() > 0
    # The render: a ray down the axis where the mound stands hits the mound geom at the mound's crest.
    m, data = s.model, s.data
    i = int(np.flatnonzero(at_edge)[0])
    x, y = prof.centre_enu_m[i, :2]
    hit, gid = _ray_down(s, (x, y), list(s.mound_geom_ids), 1)
    assert gid in set(s.mound_geom_ids.tolist())
    assert hit == pytest.approx(float(s.terrain_height_m(x, y)) + prof.mound_m[i], abs=2e-3)
    # The cable's visible share above terrain + mound is still the exposure (render and oracle agree).
    top = prof.centre_enu_m[:, 2] + 0.5 * d
    visible = np.clip((top - prof.surface_z_m - prof.mound_m) / d, 0.0, 1.0)
    assert np.allclose(visible, prof.exposure, atol=1e-9)
    del m, data


def test_no_mound_when_its_height_is_zero():
    s = build_scene(
        reference_route(1),
        load_config(overrides=["scene.mound_height_diameters=0", "scene.scour_berm_diameters=0"]),
        cache_dir=None,
    )
    assert len(s.mound_geom_ids) == 0
    assert np.all(s.profile.mound_m == 0)


@pytest.mark.parametrize("preset", ["none", "light", "heavy"])
@pytest.mark.parametrize("path", [1, 4])
def test_every_preset_compiles_and_steps_one_second_without_warnings(preset, path, request):
    """The default preset is stepped on every route in test_scene_build; here the others, deep and shallow."""
    if (preset, path) == ("heavy", 1):  # the module's heavy scene is this build: step fresh data of its model
        model = request.getfixturevalue("heavy").model
    else:
        model = build_scene(
            reference_route(path), load_config(overrides=[f"scene.clutter={preset}"]), cache_dir=None
        ).model
    data = mujoco.MjData(model)  # as mj_resetData: the model's initial state
    mujoco.mj_step(model, data, nstep=int(round(1.0 / model.opt.timestep)))
    assert all(int(w.number) == 0 for w in data.warning)
    assert np.isfinite(data.qpos).all()


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["none", "light", "heavy"])
@pytest.mark.parametrize("path", [2, 3, 5])
def test_every_preset_steps_on_the_other_routes(preset, path):
    test_every_preset_compiles_and_steps_one_second_without_warnings(preset, path, None)


def test_cable_fouling_changes_the_cable_texture_only():
    from auvsim.scene.build import cable_texture

    sc = load_config().scene
    clean = cable_texture(sc, 0.0, np.random.default_rng(0))
    half = cable_texture(sc, 0.5, np.random.default_rng(0))
    full = cable_texture(sc, 1.0, np.random.default_rng(0))
    jacket = np.asarray(sc.cable_rgba[:3]) * 255
    foul = np.asarray(sc.cable_fouling_rgb) * 255
    assert np.abs(clean.reshape(-1, 3).mean(axis=0) - jacket).max() < 6
    assert np.abs(full.reshape(-1, 3).mean(axis=0) - foul).max() < 10
    fouled_share = np.mean(np.abs(half.astype(float) - jacket).max(axis=-1) > 40)
    assert 0.4 < fouled_share < 0.6


def test_clutter_cache_hits_with_the_same_scene_and_misses_on_a_knob(tmp_path):
    route = reference_route(4)
    cfg = load_config(overrides=NO_RELIEF)
    a = build_scene(route, cfg, cache_dir=tmp_path)
    b = build_scene(route, cfg, cache_dir=tmp_path)
    assert not a.clutter_cache_hit and b.clutter_cache_hit
    assert np.array_equal(a.model.mesh_vert, b.model.mesh_vert)
    assert np.array_equal(a.model.geom_pos, b.model.geom_pos)
    assert np.array_equal(a.geom_class, b.geom_class)
    assert np.array_equal(a.model.tex_data, b.model.tex_data)
    c = build_scene(route, load_config(overrides=[*NO_RELIEF, "scene.cable_fouling=0.9"]), cache_dir=tmp_path)
    assert not c.clutter_cache_hit
    assert not np.array_equal(c.model.tex_data, a.model.tex_data)


@pytest.fixture(scope="module")
def good_clutter_cache(tmp_path_factory):
    """A cache folder (cable and clutter entries) of route 4 and the geom positions of the scene built with it."""
    d = tmp_path_factory.mktemp("good_cache")
    good = build_scene(reference_route(4), load_config(overrides=NO_RELIEF), cache_dir=d)
    return d, good.model.geom_pos.copy()


@pytest.mark.parametrize("damage", ["truncate", "flipped"])
def test_corrupt_clutter_cache_is_rebuilt_with_a_warning(good_clutter_cache, tmp_path, damage):
    import shutil
    import warnings

    from auvsim.scene import CableCacheWarning

    route = reference_route(4)
    cfg = load_config(overrides=NO_RELIEF)
    src, good_geom_pos = good_clutter_cache
    tmp_path = tmp_path / "cache"
    shutil.copytree(src, tmp_path)  # each case damages its own copy
    (path,) = sorted((tmp_path / "clutter").glob("*.npz"))
    raw = path.read_bytes()
    mid = len(raw) // 2
    path.write_bytes(raw[:mid] if damage == "truncate" else raw[:mid] + bytes([raw[mid] ^ 0xFF]) + raw[mid + 1 :])
    with pytest.warns(CableCacheWarning, match="clutter cache .* corrupt"):
        again = build_scene(route, cfg, cache_dir=tmp_path)
    assert not again.clutter_cache_hit
    assert np.array_equal(again.model.geom_pos, good_geom_pos)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CableCacheWarning)
        assert build_scene(route, cfg, cache_dir=tmp_path).clutter_cache_hit


def test_rippled_sand_patches_carry_the_seabed_ripples_as_relief():
    s = build_scene(reference_route(4), load_config(overrides=["scene.clutter_ripple_cover=0.3"]), cache_dir=None)
    c = s.clutter
    idx = [g for g in range(len(c.geom_mesh)) if c.meshes[c.geom_mesh[g]].name.startswith("clutter_ripples")]
    assert len(idx) >= 3
    assert np.all(c.geom_class[idx] == CLASS_ID["seabed"])
    g = idx[0]
    gid = int(s.clutter_geom_ids[g])
    cx, cy = c.geom_centre_xy[g]
    heights = []
    for dx in np.linspace(-0.5, 0.5, 11):  # across the inner, full-relief part of the patch
        hit, hid = _ray_down(s, (cx + dx, cy), [gid], 1)
        assert hid == gid
        ground = float(s.terrain_height_m(cx + dx, cy))
        heights.append(hit - ground)
    seabed = s.route.seabed
    want = seabed.ripples_m(cx + np.linspace(-0.5, 0.5, 11), np.full(11, cy)) + seabed.ripple_amplitude_m
    assert np.max(np.abs(np.asarray(heights) - want)) < 4e-3  # the sampled sinusoid, to the grid's chord error
    assert np.ptp(heights) > seabed.ripple_amplitude_m  # real relief, not a flat decal


def test_palette_colours_are_physical_reflectances():
    from auvsim.scene import clutter, linear

    tables = [clutter._ROCK_RGB, clutter._GRAVEL_RGB, clutter._BIOTA_RGB, linear._DEBRIS_RGB]
    for table in tables:
        for rgb in table.values():
            assert np.all((rgb > 0.0) & (rgb <= 1.0))


def test_placed_cover_matches_the_requested_densities(heavy):
    """Area fractions actually placed on the terrain: within 35 % of what the densities ask for."""
    sc = load_config(overrides=["scene.clutter=heavy"]).scene
    d = resolve_densities(sc, shallow=False)
    q = 1.79 + 0.152 / d.rock_cover
    want = {
        "rock": d.rock_cover * np.exp(-q * sc.clutter_rock_min_m),
        "gravel": d.gravel_cover,
        "biota": d.biota_cover,
    }
    for kind, target in want.items():
        got = heavy.clutter.stats[f"{kind}_area_fraction"]
        assert got == pytest.approx(target, rel=0.35), (kind, got, target)


def test_triangle_budget_thins_the_gravel():
    route = reference_route(4)
    free = build_scene(
        route,
        load_config(overrides=[*NO_RELIEF, "scene.clutter=heavy", "scene.clutter_triangles_per_m2=1e6"]),
        cache_dir=None,
    )
    tight = build_scene(
        route,
        load_config(overrides=[*NO_RELIEF, "scene.clutter=heavy", "scene.clutter_triangles_per_m2=400"]),
        cache_dir=None,
    )
    assert free.clutter.stats["gravel_grain_share"] == 1.0
    assert tight.clutter.stats["gravel_grain_share"] < 0.5
    assert tight.clutter.stats["triangles_per_m2"] < 0.6 * free.clutter.stats["triangles_per_m2"]
    assert tight.clutter.stats["triangles_per_m2"] <= 400 * 1.35


def test_stones_lie_flat_within_their_nominal_size():
    from auvsim.scene.clutter import _icosphere, _stone

    rng = np.random.default_rng(0)
    uv, _ = _icosphere(1)
    for d in (0.05, 0.2, 0.8):
        for _ in range(20):
            v = _stone(rng, d, uv, 0.2, (0.3, 0.65), 2)
            width = np.ptp(v[:, :2], axis=0).max()
            height = np.ptp(v[:, 2])
            assert width <= 1.25 * d and height < width  # resting on its largest face
            assert v[:, 2].min() < 0 < v[:, 2].max()  # partly sunk, mostly above the sediment


def test_cull_bounds_cover_each_clutter_geom_tightly(heavy):
    """Each geom's cull circle holds all its vertices (no popping while in view) and is not much larger."""
    s = heavy
    m, d = s.model, s.data
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(1)
    for g in rng.choice(len(s.clutter_geom_ids), 150, replace=False):
        gid = int(s.clutter_geom_ids[g])
        mid = int(m.geom_dataid[gid])
        a = int(m.mesh_vertadr[mid])
        v = m.mesh_vert[a : a + int(m.mesh_vertnum[mid])] @ d.geom_xmat[gid].reshape(3, 3).T + d.geom_xpos[gid]
        reach = np.linalg.norm(v[:, :2] - s.clutter.geom_centre_xy[g], axis=1).max()
        assert reach <= s.clutter.geom_radius_m[g] + 1e-3
        assert s.clutter.geom_radius_m[g] <= reach + 0.05


def test_debris_count_follows_its_densities(heavy):
    sc = load_config(overrides=["scene.clutter=heavy"]).scene
    dens = resolve_densities(sc, shallow=False)
    la, ln = heavy.terrain.extent_m
    expected = dens.debris_per_ha * la * ln / 1e4 + dens.debris_crossings_per_100m * heavy.route.length_m / 100
    n = heavy.clutter.stats["debris_items"]
    assert abs(n - expected) < 4 * np.sqrt(expected) + 2, (n, expected)


def test_patch_tilt_takes_up_onto_the_terrain_normal_and_keeps_the_yaw():
    from auvsim.scene.clutter import _tilt_yaw_quat

    n = np.array([[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [-0.5, 0.1, 1.0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    yaw = np.array([0.0, 1.0, -2.0])
    for q, ni, y in zip(_tilt_yaw_quat(n, yaw), n, yaw, strict=True):
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, q)
        r = r.reshape(3, 3)
        assert np.allclose(r @ [0, 0, 1], ni, atol=1e-9)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        x = r @ [1.0, 0.0, 0.0]
        if ni[2] == 1.0:
            assert np.arctan2(x[1], x[0]) == pytest.approx(y)


def test_clutter_never_hides_exposed_cable_from_above(heavy):
    """Rays straight down onto exposed cable, all clutter shown: the cable is the first hit (the oracle's
    exposure stays what the render shows); only a rope or chain laid across it may cover a few points."""
    s = heavy
    m, d = s.model, s.data
    s.cull_clutter(s.route.points_enu_m[0, :2], np.inf)
    mujoco.mj_forward(m, d)
    cable = set(s.cable_geom_ids.tolist())
    idx = np.flatnonzero(s.profile.exposure == 1.0)[::10]
    gid = np.zeros(1, np.int32)
    groups = np.array([1, 1, 0, 0, 0, 0], np.uint8)
    other = []
    for i in idx:
        top = s.profile.centre_enu_m[i] + [0.0, 0.0, 1.0]
        mujoco.mj_ray(m, d, top, np.array([0.0, 0.0, -1.0]), groups, 1, -1, gid)
        if int(gid[0]) not in cable:
            other.append(int(s.geom_class[gid[0]]))
    assert len(idx) > 50
    assert set(other) <= {CLASS_ID["linear_debris"]}, other
    assert len(other) <= 0.02 * len(idx)


def test_scour_berms_ramp_down_over_the_scour_length():
    from auvsim.scene.cable import mound_profile

    route = reference_route(1)
    sc = load_config().scene
    a = float(route.buried_intervals_m[0][0])
    t, length = sc.transition_length_m, sc.scour_length_m
    arcs = a - 0.5 * t - np.array([0.01, 0.5 * length, 0.99 * length, 1.2 * length])
    _, berm = mound_profile(route, sc, arcs)
    top = sc.scour_berm_diameters * sc.cable_diameter_m
    assert berm[0] == pytest.approx(top, rel=0.02)
    assert berm[1] == pytest.approx(0.5 * top, rel=0.05)
    assert 0 < berm[2] < 0.05 * top and berm[3] == 0


@pytest.fixture(scope="module")
def source_parts():
    from auvsim.scene.cable import cable_profile
    from auvsim.scene.terrain import build_terrain

    route = reference_route(4)
    sc = load_config(overrides=["scene.clutter=heavy"]).scene
    terrain = build_terrain(route, sc)
    return route, terrain, cable_profile(route, terrain, sc, sc.seed), sc


def _cell_arrays(cell):
    return [cell.geom_mesh, cell.geom_pos, cell.geom_quat, cell.geom_radius_m, *(m.vertices for m in cell.meshes)]


def test_a_clutter_cell_is_the_same_whatever_was_drawn_before_and_after_eviction(source_parts, monkeypatch):
    import auvsim.scene.clutter as clutter_mod

    a = clutter_mod.ClutterSource(*source_parts, shallow=False)
    b = clutter_mod.ClutterSource(*source_parts, shallow=False)
    assert a.n_cells >= 4
    first = {c: _cell_arrays(a.cell(c)) for c in (3, 0, 2)}
    monkeypatch.setattr(clutter_mod, "CELL_CACHE", 1)
    for c in (2, 0, 3, 0):  # the other order, cells evicted and drawn again
        got = _cell_arrays(b.cell(c))
        assert len(got) == len(first[c]) and all(np.array_equal(x, y) for x, y in zip(got, first[c], strict=True))
    assert b.cells_drawn == 4 and len(b._cells) == 1
    # Each cell draws its own: neighbours are different draws, not copies.
    assert not np.array_equal(first[0][1][:10], first[2][1][:10])


def test_cell_items_stay_within_reach_of_their_cell_and_gather_keeps_what_reaches_in(source_parts):
    from auvsim.scene.clutter import CLUTTER_REACH_M, ClutterSource

    src = ClutterSource(*source_parts, shallow=False)
    for c in range(src.n_cells):
        lo, hi = src.cell_range_m(c)
        along = src.cell(c).along_m
        assert along.min() >= lo - CLUTTER_REACH_M and along.max() <= hi + CLUTTER_REACH_M
    whole = src.whole()
    ca = src.terrain.frame.to_cable(whole.geom_centre_xy)[:, 0]
    lo, hi = src.cell_range_m(1)[0] + 7.0, src.cell_range_m(1)[0] + 19.0
    part = src.gather(lo, hi)
    want = np.flatnonzero((ca + whole.geom_radius_m >= lo) & (ca - whole.geom_radius_m <= hi))
    assert 0 < len(want) < len(ca)
    np.testing.assert_array_equal(part.geom_pos, whole.geom_pos[want])
    kinds = {whole.meshes[m].class_id for m in whole.geom_mesh[want]}
    assert len(kinds) >= 3  # patches and linear features alike


def test_the_tracker_senses_the_same_metal_from_lazy_and_whole_clutter(source_parts):
    from auvsim.scene.clutter import ClutterSource
    from auvsim.sensors.cable_tracker import metal_points_xy

    src = ClutterSource(*source_parts, shallow=False)
    lazy = metal_points_xy(src)
    assert len(lazy) > 0 and src.cells_drawn == 0  # debris only, drawn uncached
    np.testing.assert_array_equal(lazy, metal_points_xy(src.whole()))
