"""Per disagreeing frame of the oracle-vs-segmentation agreement test: arc, exposure, relief at the cable, pixels."""

from __future__ import annotations

import sys

import numpy as np

from auvsim.camera import CameraFrame, CameraRenderer, camera_pose_from_data, make_labels
from auvsim.config import load_config
from auvsim.metrics import points_in_quad
from auvsim.perception import make_detector
from auvsim.perception.projection import footprint_quad
from auvsim.routes import route_from_config
from auvsim.scene import build_scene
from auvsim.types import NavEstimate


def main(extra: list[str]) -> None:
    cfg = load_config(None, ["route.path=1", "camera.width_px=160", "camera.height_px=120", *extra])
    route = route_from_config(cfg.route)
    scene = build_scene(route, cfg, cache_dir=None)
    rng = np.random.default_rng(3)
    pts, n, agree = route.points_enu_m, 200, 0
    xy = route.points_enu_m[:, :2]
    prof = scene.profile
    mound = prof.mound_m if prof.mound_m is not None else np.zeros(len(xy))
    top_above_m = prof.centre_enu_m[:, 2] + 0.5 * cfg.scene.cable_diameter_m - prof.surface_z_m - mound
    relief_at = scene.terrain.height_m(xy[:, 0], xy[:, 1]) - scene.terrain.base_height_m(xy[:, 0], xy[:, 1])
    with CameraRenderer(scene.model, cfg.camera, scene.camera_name, water=None, segmentation=True) as cam:
        oracle = make_detector(cfg, route, cam.intr, scene=scene)
        for f in range(n):
            i = int(rng.integers(0, len(pts)))
            scene.place_vehicle(pts[i, :2] + rng.uniform(-1.2, 1.2, 2), rng.uniform(1.3, 1.8), rng.uniform(-3.1, 3.1))
            xyz = scene.data.camera(scene.camera_name).xpos
            alt = float(xyz[2] - scene.terrain_height_m(np.array(xyz[0]), np.array(xyz[1])))
            pose = camera_pose_from_data(scene.model, scene.data, scene.camera_name, alt)
            px = make_labels(cam.render_segmentation(scene.data), scene.cable_geom_ids).visible_px
            nav = NavEstimate(0.0, pose.position_enu_m, np.zeros(3), np.zeros(3), alt, 0.0, np.zeros((2, 2)))
            det = oracle.detect(CameraFrame(0.0, None, None, None, pose), pose, nav)
            ok = (px > 0) == (det is not None)
            agree += int(ok)
            if not ok:
                length, _ = oracle.visible_length_m(pose)
                inside = np.flatnonzero(points_in_quad(xy, footprint_quad(pose, cam.intr)))
                print(f"frame {f}: seg {px} px, oracle {length * 100:.1f} cm; samples in footprint {len(inside)}")
                for j in inside:
                    print(
                        f"   arc {route.arc_m[j]:8.2f} m  bookkeeping {scene.profile.exposure[j]:.2f}  "
                        f"scene {scene.cable_exposure(route.arc_m[j : j + 1])[0]:.2f}  relief {relief_at[j] * 100:+.2f} cm  "
                        f"mound {mound[j] * 100:.2f} cm  top above coarse bed+mound {top_above_m[j] * 100:+.2f} cm"
                    )
    print(f"agree {agree}/{n}")


if __name__ == "__main__":
    main(sys.argv[1:])
