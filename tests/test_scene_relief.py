"""Seabed relief: sand ripples as geometry near the cable, scour pits before burial transitions, the knobs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from auvsim.camera import CameraRenderer
from auvsim.cli import main
from auvsim.config import load_config
from auvsim.errors import ConfigError
from auvsim.routes import Route, resample_polyline
from auvsim.scene import build_scene
from auvsim.scene.build import HIDDEN_GROUP, TERRAIN_GROUP
from auvsim.scene.burial import burial_distance_m
from auvsim.scene.classes import CLASS_ID
from auvsim.scene.relief import scour_along
from auvsim.scene.terrain import build_terrain
from auvsim.seabed import Seabed

SMALL = [
    "scene.clutter=none",
    "scene.terrain_margin_m=2",
    "scene.terrain_halfwidth_uncertainties=1",
    "scene.terrain_max_triangles=2000",
    "camera.width_px=80",
    "camera.height_px=60",
]
BURIED = (9.0, 12.0)  # arc-length interval of the tiny route that is under the sediment


def _route(seed: int = 3) -> Route:
    """An 18 m cable running north-east, buried over BURIED, on a rippled seabed."""
    d = np.array([np.cos(0.6), np.sin(0.6), 0.0])
    pts = resample_polyline(np.array([[0.0, 0.0, 0.0], 18.0 * d]), 0.1)
    return Route("tiny_relief", pts, np.array([BURIED]), 775.0, 3.0, seabed=Seabed(seed=seed))


def _cfg(*sets: str):
    return load_config(overrides=[*SMALL, *sets])


def scene_cfg():
    return _cfg().scene


@pytest.fixture(scope="module")
def scene():
    return build_scene(_route(), _cfg(), cache_dir=None, clutter=False)


def _along_cable(route: Route, arc_m: float, offset_m: float, n: int = 1) -> np.ndarray:
    """(n, 2) points beside the cable at `arc_m`, `offset_m` to its left (n points spread 1.2 m along it)."""
    pts, arc = route.points_enu_m[:, :2], route.arc_m
    tan = (pts[-1] - pts[0]) / np.linalg.norm(pts[-1] - pts[0])
    left = np.array([-tan[1], tan[0]])
    s = arc_m + np.linspace(-0.6, 0.6, n) if n > 1 else np.array([arc_m])
    centre = np.column_stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])])
    return centre + offset_m * left


def test_ripples_are_geometry_with_the_seabed_amplitude_along_the_wave_vector(scene):
    t, sb = scene.terrain, scene.route.seabed
    assert t.relief is not None and t.relief.k >= 2
    # A line 1 m beside the cable (inside the band, clear of the cable's flat strip), along the ripple wave vector.
    p0 = _along_cable(scene.route, 4.0, 1.0)[0]
    lam = sb.ripple_wavelength_m
    g = np.array(
        [
            sb.ripples_m(p0[0] + 1e-4, p0[1]) - sb.ripples_m(p0[0] - 1e-4, p0[1]),
            sb.ripples_m(p0[0], p0[1] + 1e-4) - sb.ripples_m(p0[0], p0[1] - 1e-4),
        ]
    )
    wave = g / np.linalg.norm(g)
    w = np.linspace(-lam, lam, 241)
    xy = p0 + w[:, None] * wave
    relief = t.height_m(xy[:, 0], xy[:, 1]) - t.base_height_m(xy[:, 0], xy[:, 1])
    amp = sb.ripple_amplitude_m
    assert np.ptp(relief) == pytest.approx(2 * amp, rel=0.15)  # crest to trough: twice the amplitude
    # The drawn facets follow the seabed's own sinusoid to within the piecewise-linear error (a few mm).
    assert np.max(np.abs(relief - sb.ripples_m(xy[:, 0], xy[:, 1]))) < 0.2 * amp


def _fine_vertices_xy(t) -> tuple[np.ndarray, np.ndarray]:
    """(ENU xy (M, 2), pit depth (M,)) of every fine vertex of the terrain's relief."""
    rel = t.relief
    k = rel.k
    fine = rel.fine(np.arange(len(rel.cells_ij)))
    u = np.arange(k + 1) / k
    a = t.a0_m + (rel.cells_ij[:, 0, None, None] + u[None, :, None]) * t.da_m
    n = t.n0_m + (rel.cells_ij[:, 1, None, None] + u[None, None, :]) * t.dn_m
    a, n = np.broadcast_arrays(a, n)
    return t.frame.to_world(np.column_stack([a.ravel(), n.ravel()])), fine.pit_m.ravel()


def test_ripples_run_up_to_and_under_the_cable_and_stop_beyond_the_band(scene):
    t, r, sb = scene.terrain, scene.route, scene.route.seabed
    amp = sb.ripple_amplitude_m
    # Every fine vertex within 0.3 m of the axis and clear of a scour pit: the bed is the ripple function itself
    # (no flattened strip along the cable that a detector could learn as a line).
    xy, pit = _fine_vertices_xy(t)
    an = r.truth_frame.to_cable(xy)
    axis_n = np.interp(an[:, 0], *r.truth_frame.to_cable(r.points_enu_m[:, :2]).T)
    near = (np.abs(an[:, 1] - axis_n) < 0.3) & (pit == 0) & (an[:, 0] > 0.5) & (an[:, 0] < 17.5)
    assert near.sum() > 300
    relief = t.height_m(xy[near, 0], xy[near, 1]) - t.base_height_m(xy[near, 0], xy[near, 1])
    assert np.max(np.abs(relief - sb.ripples_m(xy[near, 0], xy[near, 1]))) < 1e-9
    assert np.ptp(relief) > 1.8 * amp  # crests and troughs both reach the cable
    # On the axis itself, between the vertices: the seabed's sinusoid within the facets' piecewise-linear error.
    exposed = np.concatenate([np.linspace(0.5, 6.0, 50), np.linspace(14.3, 17.5, 40)])  # clear of any scour pit
    on = np.array([_along_cable(r, float(s), 0.0)[0] for s in exposed])
    rel_on = t.height_m(on[:, 0], on[:, 1]) - t.base_height_m(on[:, 0], on[:, 1])
    assert np.max(np.abs(rel_on - sb.ripples_m(on[:, 0], on[:, 1]))) < 0.2 * amp
    assert np.ptp(rel_on) > amp
    far = _along_cable(r, 5.0, scene_cfg().relief_halfwidth_m + 0.05, 60)
    assert np.allclose(t.height_m(far[:, 0], far[:, 1]), t.base_height_m(far[:, 0], far[:, 1]), rtol=0, atol=1e-12)
    near = _along_cable(r, 5.0, 1.0, 60)
    assert np.ptp(t.height_m(near[:, 0], near[:, 1]) - t.base_height_m(near[:, 0], near[:, 1])) > 0.01


def test_height_m_is_the_surface_mujoco_draws_on_the_relief_and_one_point_lookups_agree(scene):
    m, d, t = scene.model, scene.data, scene.terrain
    scene.cull_clutter(scene.route.points_enu_m[0, :2], np.inf)  # every relief tile drawn
    rng = np.random.default_rng(0)
    arc = rng.uniform(0.5, 17.5, 200)
    off = rng.uniform(-2.0, 2.0, 200)
    xy = np.array([_along_cable(scene.route, a, o)[0] for a, o in zip(arc, off, strict=True)])
    z = t.height_m(xy[:, 0], xy[:, 1])
    assert np.array_equal(z, [float(t.height_m(x, y)) for x, y in xy])
    geomid = np.zeros(1, np.int32)
    ids = set(scene.terrain_geom_ids.tolist())
    mask = np.array([1, 0, 0, 0, 0, 0], np.uint8)
    m.geom_group[scene.cable_geom_ids] = HIDDEN_GROUP
    hit = []
    for (x, y), zz in zip(xy, z, strict=True):
        dist = mujoco.mj_ray(m, d, np.array([x, y, zz + 0.5]), np.array([0.0, 0.0, -1.0]), mask, 1, -1, geomid)
        assert int(geomid[0]) in ids
        hit.append(zz + 0.5 - dist)
    m.geom_group[scene.cable_geom_ids] = 0
    assert np.max(np.abs(np.array(hit) - z)) < 2e-4  # float32 mesh vertices


def _depth_relief_mm(s) -> float:
    """Std (mm) of a rendered depth image after removing a quadratic (the view of the smooth bed)."""
    p = _along_cable(s.route, 4.0, 1.2)[0]
    s.place_vehicle(p, 1.0, 0.6)
    cfg = _cfg()
    with CameraRenderer(s.model, cfg.camera, s.camera_name, water=None, segmentation=False) as cam:
        _, depth = cam.render_raw(s.data)
    yy, xx = np.mgrid[: depth.shape[0], : depth.shape[1]]
    a = np.column_stack(
        [np.ones(depth.size), xx.ravel(), yy.ravel(), xx.ravel() ** 2, yy.ravel() ** 2, (xx * yy).ravel()]
    )
    res = depth.ravel() - a @ np.linalg.lstsq(a, depth.ravel(), rcond=None)[0]
    return 1e3 * float(res.std())


def test_depth_image_shows_the_ripples_and_the_knob_turns_them_off(scene):
    off = build_scene(_route(), _cfg("scene.relief_halfwidth_m=0"), cache_dir=None, clutter=False)
    on_mm, off_mm = _depth_relief_mm(scene), _depth_relief_mm(off)
    assert on_mm > 3.0  # a ripple of 15 mm amplitude seen from 1 m: several mm of depth relief
    assert off_mm < 0.3 * on_mm


def test_scour_pit_lowers_the_bed_beside_exposed_cable_before_a_transition_only(scene):
    r, t, sc = scene.route, scene.terrain, scene_cfg()
    pits_only = build_terrain(r, _cfg("scene.relief_halfwidth_m=0").scene)
    xy = scene.profile.centre_enu_m[:, :2]
    pit = pits_only.base_height_m(xy[:, 0], xy[:, 1]) - pits_only.height_m(xy[:, 0], xy[:, 1])
    u = burial_distance_m(r, r.arc_m)
    zone = (u > -0.5 * sc.transition_length_m - sc.scour_length_m) & (u < -0.5 * sc.transition_length_m)
    depth = sc.scour_depth_diameters * sc.cable_diameter_m
    assert pit[zone].max() == pytest.approx(depth, rel=0.1)  # the pit's depth under the cable
    # Nowhere else (beyond one fine triangle of the zone's ends): not in the transition, not under burial.
    near = (u > -0.5 * sc.transition_length_m - sc.scour_length_m - 0.15) & (u < -0.5 * sc.transition_length_m + 0.15)
    assert np.all(pit[~near] < 1e-9)
    assert np.all(pit >= -1e-12)  # a pit only lowers the bed
    # Both ends of the buried interval have one (exposed cable on both sides).
    assert (pit[zone & (r.arc_m < BURIED[0])].max() > 0.5 * depth) and (
        pit[zone & (r.arc_m > BURIED[1])].max() > 0.5 * depth
    )
    # Beside the pit the bed is lowered too, and beyond its half-width it is not.
    at = float(r.arc_m[zone & (r.arc_m < BURIED[0])][np.argmax(pit[zone & (r.arc_m < BURIED[0])])])
    beside = _along_cable(r, at, 0.25 * sc.scour_width_m)[0]
    fine_diag = float(np.hypot(t.da_m, t.dn_m)) / t.relief.k
    outside = _along_cable(r, at, 0.5 * sc.scour_width_m + fine_diag)[0]
    assert float(pits_only.base_height_m(*outside) - pits_only.height_m(*outside)) == pytest.approx(0.0, abs=1e-12)
    assert float(pits_only.base_height_m(*beside) - pits_only.height_m(*beside)) > 0.3 * depth
    # With the ripples: the pit's flow planes them, so its deepest floor is the ripple-free pit, and its fine
    # vertices' pit depths are the pits-only terrain's.
    pit_full = t.base_height_m(xy[:, 0], xy[:, 1]) - t.height_m(xy[:, 0], xy[:, 1])
    deep = zone & (pit > 0.95 * depth)
    assert deep.any() and np.max(np.abs(pit_full[deep] - pit[deep])) < 0.1 * sc.cable_diameter_m


def test_cable_keeps_its_height_crests_cover_its_underside_and_it_free_spans_over_the_pit(scene):
    sc, amp = scene_cfg(), scene.route.seabed.ripple_amplitude_m
    for other in ("scene.scour_depth_diameters=0", "scene.relief_halfwidth_m=0"):
        flat = build_scene(_route(), _cfg(other), cache_dir=None, clutter=False)
        assert np.array_equal(scene.profile.centre_enu_m, flat.profile.centre_enu_m)  # the cable's own z unchanged
    r = scene.route
    xy = scene.profile.centre_enu_m[:, :2]
    bottom = scene.profile.centre_enu_m[:, 2] - 0.5 * sc.cable_diameter_m
    gap = bottom - scene.terrain.height_m(xy[:, 0], xy[:, 1])
    u = burial_distance_m(r, r.arc_m)
    t_half = 0.5 * sc.transition_length_m
    share = scour_along(u, sc.transition_length_m, sc.scour_length_m)
    free = (u < -t_half - sc.scour_length_m - 0.2) & (scene.profile.exposure == 1.0)  # rippled bed, no pit
    # The cable lies at the rippled bed's mean: crests bury its underside by up to one amplitude, troughs pass
    # under it by as much, and both happen along the route.
    assert gap[free].min() > -amp - 2e-3 and gap[free].max() < amp + 2e-3
    assert (gap[free] < -0.5 * amp).any() and (gap[free] > 0.5 * amp).any()
    # Over the deeper half of a scour pit the bed stays below the cable: a free span.
    span = share >= 0.5
    assert span.any() and gap[span].min() > -1e-9
    assert gap[span].max() > 0.5 * sc.scour_depth_diameters * sc.cable_diameter_m


def test_scour_geoms_are_labelled_sediment_mound_and_tiles_swap_with_coarse_patches(scene):
    m, rel = scene.model, scene.relief
    scour = [i for i in range(m.ngeom) if m.geom(i).name.startswith("scour_")]
    assert scour and all(scene.geom_class[i] == CLASS_ID["sediment_mound"] for i in scour)
    relief = [i for i in range(m.ngeom) if m.geom(i).name.startswith("relief_")]
    assert relief and all(scene.geom_class[i] == CLASS_ID["seabed"] for i in relief)
    # Near the camera the fine tile shows and its coarse patch hides; far away the other way round.
    start = scene.route.points_enu_m[0, :2]
    scene.cull_clutter(start, 1.0)
    near = np.linalg.norm(rel.centre_xy - start, axis=1) <= 1.0 + rel.radius_m
    assert near.any() and not near.all()
    fine_on = m.geom_group[rel.fine_ids] == TERRAIN_GROUP
    assert np.array_equal(fine_on, near[rel.fine_tile])
    assert np.array_equal(m.geom_group[rel.coarse_ids] == TERRAIN_GROUP, ~near)
    assert np.all(m.geom_group[rel.coarse_ids[near]] == HIDDEN_GROUP)


def test_knobs_off_give_the_old_surface_and_scene():
    route = _route()
    off = build_terrain(route, _cfg("scene.relief_halfwidth_m=0", "scene.scour_depth_diameters=0").scene)
    assert off.relief is None
    on = build_terrain(route, _cfg().scene)
    assert np.array_equal(off.z_m, on.z_m)  # the coarse grid itself is untouched by the relief
    rng = np.random.default_rng(1)
    xy = route.points_enu_m[0, :2] + rng.uniform(-3, 20, (500, 2))
    assert np.array_equal(off.height_m(xy[:, 0], xy[:, 1]), on.base_height_m(xy[:, 0], xy[:, 1]))
    s = build_scene(route, _cfg("scene.relief_halfwidth_m=0", "scene.scour_depth_diameters=0"), cache_dir=None)
    assert s.relief is None
    assert not any(
        s.model.geom(i).name.startswith(("relief_", "scour_", "terrain_base_")) for i in range(s.model.ngeom)
    )
    # Ripples off, pits on: only cells near the transitions are refined.
    pits = build_terrain(route, _cfg("scene.relief_halfwidth_m=0").scene)
    assert 0 < len(pits.relief.cells_ij) < len(on.relief.cells_ij)


def test_scour_along_is_zero_outside_the_exposed_stretch_before_the_transition():
    u = np.array([-5.0, -2.5, -1.75, -1.0, -0.5, 0.0, 1.0])
    a = scour_along(u, 1.0, 1.5)  # pit over u in [-2, -0.5]
    assert a[0] == a[1] == 0.0 and a[4] == 0.0 and a[5] == 0.0 and a[6] == 0.0
    assert a[2] == pytest.approx(np.sin(np.pi / 6) ** 2) and a[3] == pytest.approx(np.sin(np.pi * 2 / 3) ** 2)
    assert np.all(scour_along(u, 1.0, 0.0) == 0.0)


def test_relief_over_its_triangle_budget_is_a_config_error():
    with pytest.raises(ConfigError, match="relief_max_triangles = 1000") as err:
        build_scene(_route(), _cfg("scene.relief_max_triangles=1000", "scene.tile_length_m=0"), cache_dir=None)
    assert len(str(err.value).splitlines()) == 1


@pytest.mark.parametrize(
    "setting, field",
    [
        ("scene.relief_spacing_m=0", "relief_spacing_m"),
        ("scene.relief_halfwidth_m=-1", "relief_halfwidth_m"),
        ("scene.scour_depth_diameters=9", "scour_depth_diameters"),
        ("scene.scour_width_m=0", "scour_width_m"),
        ("scene.relief_tile_m=abc", "relief_tile_m"),
    ],
)
def test_bad_relief_knobs_exit_2_with_one_line(tmp_path, capsys, setting, field):
    rc = main(["scene", "--path", "1", "--out", str(tmp_path / "o"), "--set", setting])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert field in err and len(err.splitlines()) == 1


def test_relief_normals_follow_the_drawn_slopes_of_ripples_and_pit_walls():
    # Fine spacing so the drawn facets' secant slopes stand for the surface's own slope.
    t = build_terrain(_route(), _cfg("scene.relief_halfwidth_m=1.0", "scene.relief_spacing_m=0.03").scene)
    rel = t.relief
    k = rel.k
    rng = np.random.default_rng(2)
    c = rng.integers(0, len(rel.cells_ij), 4000)
    p, q = rng.integers(1, k, 4000), rng.integers(1, k, 4000)  # inner vertices of their cell
    a = t.a0_m + (rel.cells_ij[c, 0] + p / k) * t.da_m
    n = t.n0_m + (rel.cells_ij[c, 1] + q / k) * t.dn_m
    xy = t.frame.to_world(np.column_stack([a, n]))
    h = t.da_m / k
    fd = np.column_stack(
        [
            t.height_m(xy[:, 0] + h, xy[:, 1]) - t.height_m(xy[:, 0] - h, xy[:, 1]),
            t.height_m(xy[:, 0], xy[:, 1] + h) - t.height_m(xy[:, 0], xy[:, 1] - h),
        ]
    ) / (2 * h)
    fine = rel.fine(c)
    nrm = fine.normals_enu[np.arange(len(c)), p, q]
    slope = -nrm[:, :2] / nrm[:, 2:3]
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0)
    err = np.linalg.norm(slope - fd, axis=1)
    relief_slope = np.linalg.norm(fd - (-np.asarray(t.normals_enu()).reshape(*t.shape, 3)[0, 0, :2]), axis=1)
    assert np.percentile(relief_slope, 90) > 0.1  # ripples and pit walls really tilt the surface
    assert np.percentile(err, 95) < 0.04  # normals agree with the facets the renderer draws
    in_pit = (
        fine.pit_m[np.arange(len(c)), p, q] > 0.2 * scene_cfg().scour_depth_diameters * scene_cfg().cable_diameter_m
    )
    assert in_pit.sum() > 5 and np.max(err[in_pit]) < 0.05


def test_scour_faces_are_exactly_the_pit_and_the_budget_counts_every_triangle():
    from auvsim.scene.relief import relief_tiles

    sc = scene_cfg()
    t = build_terrain(_route(), _cfg("scene.relief_halfwidth_m=0").scene)  # pits only: no ripple to tell apart
    n_faces = 0
    for tile in relief_tiles(t, sc.relief_tile_m):
        n_faces += len(tile.faces) + len(tile.scour_faces)
        v = tile.vertices
        below = t.base_height_m(v[:, 0], v[:, 1]) - v[:, 2] > 1e-9  # vertex lowered by a pit
        assert np.all(below[tile.scour_faces].any(axis=1))  # every scour face touches the pit
        assert not np.any(below[tile.faces])  # no other face does
    assert n_faces == t.relief.triangles > 0
    relief_tiles(
        t, sc.relief_tile_m, sc=_cfg("scene.relief_halfwidth_m=0", f"scene.relief_max_triangles={n_faces}").scene
    )
    with pytest.raises(ConfigError, match=f"needs {n_faces} triangles"):
        over = _cfg("scene.relief_halfwidth_m=0", f"scene.relief_max_triangles={n_faces - 1}").scene
        relief_tiles(t, sc.relief_tile_m, sc=over)


def test_lazy_cells_equal_the_eager_batch_bit_for_bit(monkeypatch):
    import auvsim.scene.relief as relief_mod
    from auvsim.scene.relief import eager_fine_cells

    monkeypatch.setattr(relief_mod, "CELLS_PER_QUERY", 8)  # so that the 300-point query below is a bulk query

    route = _route()
    t = build_terrain(route, _cfg().scene)
    rel = t.relief
    assert rel.cached_cells == 0  # nothing computed until something looks
    x, y = _along_cable(route, 4.0, 1.0)[0]
    t.height_m(x, y)
    assert rel.cached_cells == 1
    rng = np.random.default_rng(5)
    xy = route.points_enu_m[0, :2] + rng.uniform(-3, 20, (300, 2))
    lazy_h = t.height_m(xy[:, 0], xy[:, 1])
    assert rel.cached_cells == 1  # a bulk query over many cells computes its vertices only, caching nothing
    scalar_h = np.array([float(t.height_m(a, b)) for a, b in xy[:40]])
    # Then every cell one at a time, in reverse order, against one batch of them all through the same function.
    rows = np.arange(len(rel.cells_ij))
    lazy = [rel.fine(np.array([r])) for r in rows[::-1]][::-1]
    eager = eager_fine_cells(rel)
    for name in ("z_m", "pit_m", "normals_enu"):
        assert np.array_equal(np.concatenate([getattr(f, name) for f in lazy]), getattr(eager, name))
    # The heights interpolate those cells: a fresh terrain whose cache was filled in another order answers the same.
    t2 = build_terrain(route, _cfg().scene)
    t2.relief.fine(rows[::-1])
    assert np.array_equal(t2.height_m(xy[:, 0], xy[:, 1]), lazy_h)
    assert np.array_equal(scalar_h, lazy_h[:40])


def test_ten_km_route_builds_and_answers_heights_with_few_cells_computed():
    # Eager, this route's relief needed tens of millions of fine triangles and failed the default budget.
    s = np.linspace(0.0, 10_000.0, 201)
    pts = resample_polyline(np.column_stack([s, 30.0 * np.sin(s / 800.0), np.zeros_like(s)]), 0.1)
    route = Route("meander_10km", pts, np.array([[2000.0, 2600.0], [7000.0, 7100.0]]), 775.0, 3.0, seabed=Seabed(1))
    sc = load_config().scene
    t = build_terrain(route, sc)
    rel = t.relief
    assert rel is not None and rel.triangles > sc.relief_max_triangles
    assert rel.cached_cells == 0
    for arc in (100.0, 1990.0, 5000.0, 9900.0):  # one before a scour pit
        i = int(np.searchsorted(route.arc_m, arc))
        x, y = route.points_enu_m[i, :2]
        z = float(t.height_m(x, y + 1.0))
        zz = t.height_m(np.array([x, x + 0.5]), np.array([y + 1.0, y - 1.0]))
        assert np.isfinite(z) and np.all(np.isfinite(zz))
        assert z == zz[0]
        assert abs(z - float(t.base_height_m(x, y + 1.0))) < 0.2  # centimetre ripples / decimetre pits on the bed
    assert 0 < rel.cached_cells <= 8  # a handful of coarse cells, not the route's thousands
    assert len(rel.cells_ij) > 1000


def test_cell_cache_is_bounded_and_an_evicted_cell_comes_back_the_same():
    # Budget 0: the cache keeps two cells (two render models' worth at the budget, at least one cell each).
    t = build_terrain(_route(), _cfg("scene.relief_max_triangles=0").scene)
    rel = t.relief
    rows = np.arange(len(rel.cells_ij))
    assert len(rows) > 4
    first = rel.fine(rows[:1]).z_m.copy()
    everything = rel.fine(rows)  # a batch larger than the cache is still answered whole
    assert rel.cached_cells == 2 and len(everything.z_m) == len(rows)
    assert np.array_equal(rel.fine(rows[:1]).z_m, first)  # evicted, recomputed: the same floats
    assert rel.cache.computed == len(rows) + 1
