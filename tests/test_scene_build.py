"""Seafloor scene: every route compiles and steps, cable visibility in segmentation, terrain contact, export."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.errors import ConfigError
from auvsim.routes import REFERENCE_ROUTES, reference_route
from auvsim.scene import build_scene
from auvsim.scene.burial import burial_distance_m
from auvsim.scene.relief import scour_along

SEG_W, SEG_H = 160, 120  # ~1 cm per pixel at 1.5 m: the 25 mm cable is a few pixels wide


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cable_meshes")
    cfg = load_config()
    return {p: build_scene(reference_route(p), cfg, cache_dir=cache) for p in REFERENCE_ROUTES}


@pytest.fixture(scope="module")
def seg_renderers(scenes):
    out = {}
    for p, s in scenes.items():
        r = mujoco.Renderer(s.model, SEG_H, SEG_W)
        r.enable_segmentation_rendering()
        out[p] = r
    yield out
    for r in out.values():
        r.close()


def _over_cable(scene, arc_m: float, altitude_m: float = 1.5) -> None:
    """Vehicle level above the cable at `arc_m`, heading along it."""
    pts = scene.route.points_enu_m
    i = int(np.clip(np.searchsorted(scene.route.arc_m, arc_m), 1, len(pts) - 2))
    tan = pts[min(i + 5, len(pts) - 1), :2] - pts[max(i - 5, 0), :2]
    scene.place_vehicle(pts[i, :2], altitude_m, float(np.arctan2(tan[1], tan[0])))


def _cable_pixels(scene, renderer) -> int:
    renderer.update_scene(scene.data, scene.camera_name)
    seg = renderer.render()
    is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    return int(np.sum(is_geom & np.isin(seg[..., 0], scene.cable_geom_ids)))


@pytest.mark.parametrize("path", sorted(REFERENCE_ROUTES))
def test_every_route_compiles_and_steps_one_second_without_warnings(scenes, path):
    s = scenes[path]
    mujoco.mj_resetData(s.model, s.data)
    steps = int(round(1.0 / s.model.opt.timestep))
    mujoco.mj_step(s.model, s.data, nstep=steps)
    assert s.data.time == pytest.approx(1.0)
    assert all(int(w.number) == 0 for w in s.data.warning), [int(w.number) for w in s.data.warning]
    assert np.isfinite(s.data.qpos).all()


def test_scene_elements_are_named_and_cable_chunks_are_meshes_without_contacts(scenes):
    s = scenes[3]
    assert s.model.body(s.vehicle_body).id > 0
    assert s.model.camera(s.camera_name).id >= 0
    n_chunks = int(np.ceil(s.route.length_m / 10.0))
    assert abs(len(s.cable_geom_ids) - n_chunks) <= 1
    for gid in s.cable_geom_ids:
        assert int(s.model.geom_type[gid]) == int(mujoco.mjtGeom.mjGEOM_MESH)
        assert s.model.geom_contype[gid] == 0 and s.model.geom_conaffinity[gid] == 0
    assert s.chunk_arc_m[0, 0] == 0.0 and s.chunk_arc_m[-1, 1] == pytest.approx(s.route.length_m)
    assert np.allclose(s.chunk_arc_m[1:, 0], s.chunk_arc_m[:-1, 1])
    assert np.all(np.diff(s.chunk_arc_m, axis=1) < 15.0)


def test_terrain_covers_the_search_area(scenes):
    for s in scenes.values():
        an = s.terrain.frame.to_cable(s.route.points_enu_m[:, :2])
        la, ln = s.terrain.extent_m
        assert s.terrain.a0_m < an[:, 0].min() and s.terrain.a0_m + la > an[:, 0].max()
        u = s.route.initial_uncertainty_m
        assert s.terrain.n0_m <= an[:, 1].min() - u and s.terrain.n0_m + ln >= an[:, 1].max() + u


def test_camera_clip_planes_are_absolute_and_buffer_fits_the_resolution(scenes):
    cfg = load_config()
    for s in scenes.values():
        m = s.model
        assert m.vis.map.znear * m.stat.extent == pytest.approx(cfg.camera.znear_m, rel=1e-5)
        assert m.vis.map.zfar * m.stat.extent == pytest.approx(cfg.camera.zfar_m, rel=1e-5)
        assert (m.vis.global_.offwidth, m.vis.global_.offheight) == (cfg.camera.width_px, cfg.camera.height_px)
        assert m.cam_fovy[m.camera(s.camera_name).id] == pytest.approx(cfg.camera.fovy_deg)


def test_deep_routes_have_only_vehicle_lamps_shallow_add_downwelling(scenes):
    deep, shallow = scenes[1].model, scenes[4].model
    assert deep.vis.headlight.active == 0 and deep.nlight == 2
    assert shallow.vis.headlight.active == 0 and shallow.nlight == 3
    assert shallow.light("downwelling").id >= 0


def test_vehicle_starts_above_the_terrain_at_the_set_altitude(scenes):
    cfg = load_config()
    for s in scenes.values():
        mujoco.mj_resetData(s.model, s.data)
        mujoco.mj_forward(s.model, s.data)
        dvl = s.data.site("auv/dvl").xpos
        ground = float(s.terrain_height_m(s.data.body(s.vehicle_body).xpos[0], s.data.body(s.vehicle_body).xpos[1]))
        assert dvl[2] - ground == pytest.approx(cfg.vehicle.altitude_m, abs=0.05)


@pytest.mark.parametrize("path", [1, 4])
def test_exposed_section_shows_cable_pixels(scenes, seg_renderers, path):
    s = scenes[path]
    ex = s.route.exposed_intervals_m
    a, b = ex[np.argmax(ex[:, 1] - ex[:, 0])]
    _over_cable(s, 0.5 * (a + b))
    assert _cable_pixels(s, seg_renderers[path]) > 100


@pytest.mark.parametrize("path", [1, 4])
def test_middle_of_buried_section_shows_no_cable(scenes, seg_renderers, path):
    s = scenes[path]
    bur = s.route.buried_intervals_m
    a, b = bur[np.argmax(bur[:, 1] - bur[:, 0])]
    assert b - a > 4.0
    _over_cable(s, 0.5 * (a + b))
    assert _cable_pixels(s, seg_renderers[path]) == 0
    assert s.cable_exposure(np.linspace(a + 1.0, b - 1.0, 50)).max() == 0.0


def test_visible_fraction_falls_across_a_transition_zone(scenes, seg_renderers):
    s = scenes[1]
    bur = s.route.buried_intervals_m
    a, _ = bur[np.argmax(bur[:, 1] - bur[:, 0])]
    counts = []
    for arc in (a - 1.3, a, a + 1.3):  # exposed, straddling the boundary, inside the buried part
        _over_cable(s, arc)
        counts.append(_cable_pixels(s, seg_renderers[1]))
    assert counts[0] > counts[1] > counts[2], counts
    assert counts[2] == 0
    t = load_config().scene.transition_length_m
    zone = np.linspace(a - 0.5 * t - 0.1, a + 0.5 * t + 0.1, 101)
    # The burial bookkeeping ramps 1 -> 0; the scene's exposure also follows the ripples (test_scene_exposure.py):
    # just past the zone, before the cover deepens, a trough still bares the cable.
    e = np.interp(zone, s.profile.arc_m, s.profile.exposure)
    assert e[0] == pytest.approx(1.0) and e[-1] == pytest.approx(0.0)
    assert e[:50].mean() > e[51:].mean()
    assert 0.0 < e[50] < 1.0  # half-sunk at the interval boundary


def test_exposed_cable_bottom_sits_on_the_rendered_terrain(scenes):
    """Rays on the compiled model: cable top minus the mean bed equals one diameter where exposed (off scour pits)."""
    s = scenes[3]
    m, d = s.model, s.data
    diameter = load_config().scene.cable_diameter_m
    xy = s.profile.centre_enu_m[:, :2]
    sc = load_config().scene
    pit = scour_along(burial_distance_m(s.route, s.profile.arc_m), sc.transition_length_m, sc.scour_length_m + 0.2)
    ex = (s.profile.exposure == 1.0) & (pit == 0)
    idx = np.flatnonzero(ex)[:: max(1, ex.sum() // 150)]
    s.cull_clutter(xy[0], np.inf)  # every relief tile drawn, as near the camera
    terrain_ids = s.terrain_geom_ids
    geomid = np.zeros(1, np.int32)
    down = np.array([0.0, 0.0, -1.0])
    gaps, model_err, ripple = [], [], []
    for i in idx:
        x, y, _ = s.profile.centre_enu_m[i]
        ground = float(s.terrain_height_m(x, y))
        top = np.array([x, y, ground + 0.5])
        # Terrain alone: hide the cable (group 5) for the first ray.
        m.geom_group[s.cable_geom_ids] = 5
        dist_t = mujoco.mj_ray(m, d, top, down, np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, geomid)
        assert geomid[0] in terrain_ids
        m.geom_group[s.cable_geom_ids] = 0
        saved = m.geom_group[terrain_ids].copy()
        m.geom_group[terrain_ids] = 5
        dist_c = mujoco.mj_ray(m, d, top, down, np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, geomid)
        m.geom_group[terrain_ids] = saved
        assert geomid[0] in s.cable_geom_ids
        model_err.append((top[2] - dist_t) - ground)
        gaps.append((top[2] - dist_c) - diameter - float(s.terrain.base_height_m(x, y)))
        ripple.append((top[2] - dist_t) - float(s.terrain.base_height_m(x, y)))
    assert np.max(np.abs(model_err)) < 1e-3  # terrain_height_m is the surface MuJoCo draws
    # The cable bottom lies on the mean bed within a few millimetres; the drawn sand ripples run on under
    # it, their crests partly covering it and their troughs passing below (no flattened strip along it).
    assert np.max(np.abs(gaps)) < 3e-3
    amp = s.route.seabed.ripple_amplitude_m
    assert np.max(np.abs(ripple)) < amp + 2e-3 and np.ptp(ripple) > amp


def test_buried_cable_lies_under_the_sediment(scenes):
    s = scenes[2]
    cfg = load_config().scene
    full = s.profile.exposure == 0.0
    top = s.profile.centre_enu_m[full, 2] + 0.5 * cfg.cable_diameter_m
    sediment = s.profile.surface_z_m[full] + s.profile.mound_m[full]  # terrain plus the mound over it
    assert np.all(top < sediment)
    deepest = sediment - top
    assert deepest.max() >= cfg.burial_cover_diameters * cfg.cable_diameter_m - 1e-9


def test_same_seed_builds_the_same_scene_and_another_seed_another_texture():
    route = reference_route(1)
    cfg = load_config()
    a = build_scene(route, cfg, cache_dir=None)
    b = build_scene(route, cfg, cache_dir=None)
    assert np.array_equal(a.model.mesh_vert, b.model.mesh_vert)
    assert np.array_equal(a.model.geom_pos, b.model.geom_pos)
    assert np.array_equal(a.texture_rgb, b.texture_rgb)
    assert np.array_equal(a.profile.exposure, b.profile.exposure)
    c = build_scene(route, load_config(overrides=["scene.seed=1"]), cache_dir=None)
    assert not np.array_equal(a.texture_rgb, c.texture_rgb)


def test_export_round_trips_through_mjcf(scenes, tmp_path):
    s = scenes[4]
    xml = s.export(tmp_path / "out")
    m = mujoco.MjModel.from_xml_path(str(xml))
    assert (m.ngeom, m.nmesh, m.nlight) == (s.model.ngeom, s.model.nmesh, s.model.nlight)
    assert np.allclose(m.mesh_vert, s.model.mesh_vert, atol=1e-4)
    assert m.vis.map.znear * m.stat.extent == pytest.approx(0.05, rel=1e-4)
    assert (tmp_path / "out" / "assets" / "sediment.png").is_file()


def test_cull_hides_far_chunks_and_restores_near_ones(scenes):
    s = scenes[3]
    shown = s.cull(s.profile.centre_enu_m[0, :2], 15.0)
    assert 1 <= shown < len(s.cable_geom_ids)
    assert s.model.geom_group[s.cable_geom_ids[0]] == 0 and s.model.geom_group[s.cable_geom_ids[-1]] == 5
    assert s.cull(s.profile.centre_enu_m[0, :2], 1e6) == len(s.cable_geom_ids)


def test_bad_cable_colour_is_a_one_line_config_error():
    with pytest.raises(ConfigError, match=r"scene\.cable_rgba"):
        build_scene(reference_route(1), load_config(overrides=["scene.cable_rgba=[0.1, 0.2]"]), cache_dir=None)


def test_physics_model_holds_the_vehicle_alone_whatever_the_route_length(scenes):
    # mj_step cost follows the geoms MuJoCo must place and the pairs its collision phase considers: the
    # physics model must have the same few vehicle geoms and no contact pairs on every route, short or long.
    n_vehicle = {int(np.sum(s.model.geom_bodyid != 0)) for s in scenes.values()}
    n_phys = {s.physics_model.ngeom for s in scenes.values()}
    assert len({s.model.ngeom for s in scenes.values()}) > 1  # the render models do grow with the route
    assert n_phys == n_vehicle and len(n_phys) == 1
    for s in scenes.values():
        m, d = s.physics_model, s.physics_data
        assert np.all(m.geom_bodyid != 0) and m.npair == 0 and m.nq == s.model.nq
        mujoco.mj_resetData(m, d)
        mujoco.mj_step(m, d, nstep=int(round(1.0 / m.opt.timestep)))
        assert d.ncon == 0 and np.isfinite(d.qpos).all()
        assert m.opt.timestep == s.model.opt.timestep and m.opt.density == 0.0


def test_physics_model_starts_where_the_render_model_does(scenes):
    for s in scenes.values():
        for m, d in ((s.model, s.data), (s.physics_model, s.physics_data)):
            mujoco.mj_resetData(m, d)
            mujoco.mj_forward(m, d)
        assert np.allclose(s.physics_data.qpos, s.data.qpos)
        assert np.allclose(s.physics_data.camera(s.camera_name).xpos, s.data.camera(s.camera_name).xpos)


def test_sync_puts_the_render_model_where_physics_is(scenes):
    s = scenes[2]
    pd = s.physics_data
    mujoco.mj_resetData(s.physics_model, pd)
    pd.qvel[:6] = [0.3, -0.1, 0.05, 0.2, -0.3, 0.4]
    mujoco.mj_step(s.physics_model, pd, nstep=150)
    s.sync()
    assert np.array_equal(s.data.qpos, pd.qpos) and s.data.time == pd.time
    mujoco.mj_forward(s.physics_model, pd)  # mj_step leaves the positions of the step's start in xpos
    for name in (s.camera_name,):
        assert np.allclose(s.data.camera(name).xpos, pd.camera(name).xpos, atol=1e-12)
        assert np.allclose(s.data.camera(name).xmat, pd.camera(name).xmat, atol=1e-12)
    lamp = s.physics_model.light(0).name
    assert np.allclose(s.data.light(lamp).xpos, pd.light(lamp).xpos, atol=1e-12)


def test_a_scene_without_clutter_has_no_clutter_geoms_and_the_same_cable(tmp_path):
    cfg = load_config()
    route = reference_route(1)
    full = build_scene(route, cfg, cache_dir=tmp_path)
    bare = build_scene(route, cfg, cache_dir=tmp_path, clutter=False)
    assert bare.clutter is None and len(bare.clutter_geom_ids) == 0 and len(full.clutter_geom_ids) > 0
    assert bare.model.ngeom == full.model.ngeom - len(full.clutter_geom_ids)
    assert bytes(bare.spec.texture("cable").data) == bytes(full.spec.texture("cable").data)
    assert np.array_equal(bare.cable_geom_ids, full.cable_geom_ids)
    assert bare.physics_model.ngeom == full.physics_model.ngeom


def test_vehicle_starts_level_heading_along_the_prior_in_both_models(scenes):
    from auvsim.scene.build import _start_pose

    cfg = load_config()
    for s in scenes.values():
        _, heading = _start_pose(s.route, cfg)
        for m in (s.model, s.physics_model):
            w, x, y, z = m.qpos0[3:7]
            assert abs(x) < 1e-12 and abs(y) < 1e-12
            assert np.cos(2 * np.arctan2(z, w) - heading) == pytest.approx(1.0, abs=1e-12)
