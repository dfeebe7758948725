"""Scene benchmark: build time per route (cold vs warm mesh cache) and 640x480 render fps vs a bare plane scene."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from auvsim.config import load_config
from auvsim.routes import REFERENCE_ROUTES, reference_route
from auvsim.scene import build_scene
from auvsim.scene.cable import cached_cable_meshes
from auvsim.scene.terrain import build_terrain

W, H, FRAMES = 640, 480, 120


def _fps(model: mujoco.MjModel, data: mujoco.MjData, camera: str) -> float:
    with mujoco.Renderer(model, H, W) as r:
        for _ in range(5):
            r.update_scene(data, camera)
            r.render()
        t0 = time.perf_counter()
        for _ in range(FRAMES):
            r.update_scene(data, camera)
            r.render()
        return FRAMES / (time.perf_counter() - t0)


def _plane_scene(cfg) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Baseline: the same vehicle, lamps and camera over a bare plane."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[200, 200, 1], rgba=[0.42, 0.39, 0.33, 1])
    veh = mujoco.MjSpec.from_file("models/auv.xml")
    spec.worldbody.add_frame().attach_body(veh.body("auv"), "auv/", "")
    spec.visual.headlight.active = 0
    spec.visual.quality.offsamples = 0
    spec.stat.extent = 200.0
    spec.visual.map.znear = cfg.camera.znear_m / 200.0
    spec.visual.map.zfar = cfg.camera.zfar_m / 200.0
    spec.visual.global_.offwidth, spec.visual.global_.offheight = W, H
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=__doc__).parse_args()
    cfg = load_config()
    cache = Path(tempfile.mkdtemp(prefix="bench_cable_meshes_"))
    try:
        print(
            f"{'route':>6} {'cold_s':>7} {'warm_s':>7} {'tris_terrain':>12} {'tris_cable':>10} {'fps_all':>8} {'fps_cull':>8}"
        )
        plane_m, plane_d = _plane_scene(cfg)
        plane_fps = _fps(plane_m, plane_d, "auv/camera")
        results = []
        for p in REFERENCE_ROUTES:
            route = reference_route(p)
            t0 = time.perf_counter()
            build_scene(route, cfg, cache_dir=cache)
            cold = time.perf_counter() - t0
            t0 = time.perf_counter()
            s = build_scene(route, cfg, cache_dir=cache)
            warm = time.perf_counter() - t0
            assert s.cache_hit
            terrain = build_terrain(route, cfg.scene)
            mesh_dir = cache / f"mesh{p}"
            t0 = time.perf_counter()
            cached_cable_meshes(route, terrain, cfg.scene, cfg.scene.seed, mesh_dir)
            mesh_cold = time.perf_counter() - t0
            t0 = time.perf_counter()
            cached_cable_meshes(route, terrain, cfg.scene, cfg.scene.seed, mesh_dir)
            mesh_warm = time.perf_counter() - t0
            ex = route.exposed_intervals_m
            a, b = ex[np.argmax(ex[:, 1] - ex[:, 0])]
            i = int(np.searchsorted(route.arc_m, 0.5 * (a + b)))
            tan = route.points_enu_m[i + 5, :2] - route.points_enu_m[i - 5, :2]
            s.place_vehicle(route.points_enu_m[i, :2], cfg.vehicle.altitude_m, float(np.arctan2(tan[1], tan[0])))
            fps_all = _fps(s.model, s.data, s.camera_name)
            s.cull(route.points_enu_m[i, :2], cfg.scene.cull_radius_m)
            fps_cull = _fps(s.model, s.data, s.camera_name)
            tri_t = int(s.model.mesh_facenum[s.model.geom_dataid[s.model.geom(s.terrain_geom).id]])
            tri_c = int(sum(s.model.mesh_facenum[s.model.geom_dataid[g]] for g in s.cable_geom_ids))
            results.append(fps_all)
            print(
                f"{route.name:>6} {cold:7.3f} {warm:7.3f} {tri_t:12d} {tri_c:10d} {fps_all:8.1f} {fps_cull:8.1f} {1e3 * mesh_cold:12.1f} {1e3 * mesh_warm:12.1f}"
            )
        print(f"plane baseline (same vehicle, lamps, camera) 640x480: {plane_fps:.1f} fps")
        print(
            f"scene/plane fps ratio over exposed cable (no culling): min {min(results) / plane_fps:.3f}, "
            f"mean {np.mean(results) / plane_fps:.3f}"
        )
    finally:
        shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
