"""Benchmark: cost of the seabed relief (ripple geometry + scour pits): build time, triangles, bare render fps on vs off."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from auvsim.config import load_config
from auvsim.routes import route_from_config
from auvsim.scene import build_scene

OFF = ["scene.relief_halfwidth_m=0", "scene.scour_depth_diameters=0"]


def drawn_triangles(model: mujoco.MjModel) -> int:
    """Mesh triangles in the geom groups a default mjvOption draws (0-2): what the renderer rasterises."""
    shown = (model.geom_group < 3) & (model.geom_type == int(mujoco.mjtGeom.mjGEOM_MESH))
    return int(model.mesh_facenum[model.geom_dataid[shown]].sum())


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=40, help="poses per timed scene")
    ap.add_argument("--set", action="append", default=[], help="config override, e.g. scene.clutter=typical")
    args = ap.parse_args()
    scenes, cfgs = {}, {}
    for label, extra in (("relief on", []), ("relief off", OFF)):
        cfg = load_config(None, ["route.path=1", *args.set, *extra])
        route = route_from_config(cfg.route)
        t0 = time.perf_counter()
        scenes[label] = build_scene(route, cfg, cache_dir=None)
        cfgs[label] = (cfg, time.perf_counter() - t0)
    on, off = scenes["relief on"], scenes["relief off"]
    rng = np.random.default_rng(0)
    pts = on.route.points_enu_m
    poses = []
    for _ in range(args.frames):
        i = int(rng.integers(30, len(pts) - 30))
        d = pts[i + 5, :2] - pts[i - 5, :2]
        nrm = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        poses.append((pts[i, :2] + rng.uniform(-1.0, 1.0) * nrm, float(np.arctan2(d[1], d[0]))))
    cfg = cfgs["relief on"][0]
    renderers = {k: mujoco.Renderer(s.model, cfg.camera.height_px, cfg.camera.width_px) for k, s in scenes.items()}
    secs = dict.fromkeys(scenes, 0.0)
    tris = {k: [] for k in scenes}
    for n, (xy, hd) in enumerate(poses):
        # Alternate the two scenes frame by frame: a shared machine's drifting load hits both alike.
        for k, s in scenes.items():
            s.place_vehicle(xy, cfg.vehicle.altitude_m, hd)
            r = renderers[k]
            t0 = time.perf_counter()
            r.update_scene(s.data, camera=s.camera_name)
            r.render()
            if n >= 3:  # warm-up frames untimed
                secs[k] += time.perf_counter() - t0
            tris[k].append(drawn_triangles(s.model))
    for r in renderers.values():
        r.close()
    timed = len(poses) - 3
    print(f"path 1, {cfg.camera.width_px}x{cfg.camera.height_px}, altitude {cfg.vehicle.altitude_m} m, {timed} poses")
    print(f"{'scene':12s} {'build s':>8s} {'relief tris':>12s} {'drawn tris':>11s} {'bare fps':>9s}")
    for k, s in scenes.items():
        rel = s.terrain.relief.triangles if s.terrain.relief is not None else 0
        print(f"{k:12s} {cfgs[k][1]:8.2f} {rel:12d} {np.median(tris[k]):11.0f} {timed / secs[k]:9.1f}")
    print(
        f"relief on / off: build time {cfgs['relief on'][1] / cfgs['relief off'][1]:.2f}x, "
        f"bare render fps {secs['relief off'] / secs['relief on']:.2f}x"
    )
    del on, off


if __name__ == "__main__":
    main()
