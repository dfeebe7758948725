"""Benchmark: OpenCV detector ms per 640x480 frame on one core; camera pipeline fps vs bare mujoco.Renderer."""

from __future__ import annotations

import dataclasses
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np

from auvsim.camera import CameraRenderer, Intrinsics
from auvsim.config import load_config
from auvsim.perception import OpenCVDetector
from auvsim.routes import route_from_config
from auvsim.scene import build_scene


def _poses(scene, n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    pts = scene.route.points_enu_m
    out = []
    for k in range(n):
        i = int(rng.integers(30, len(pts) - 30))
        d = pts[i + 5, :2] - pts[i - 5, :2]
        normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        offset = rng.uniform(-0.5, 0.5) if k % 2 == 0 else rng.uniform(4.0, 8.0)  # half with, half without cable
        out.append((pts[i, :2] + offset * normal, float(np.arctan2(d[1], d[0]) + rng.normal(0, 0.3))))
    return out


CPU_RATIO: dict[str, float] = {}


def _paired_fps(fn_a, fn_b, poses, scene, label: str = "") -> tuple[float, float]:
    """Frames per second of two pipelines timed alternately on the same poses (a shared machine's load
    drifts; alternating frame by frame exposes both to the same load). The ratio of their CPU seconds
    (all threads of this process) goes to CPU_RATIO[label]: what a loaded machine distorts least."""
    for xy, hd in poses[:3]:  # warm-up
        scene.place_vehicle(xy, 1.5, hd)
        fn_a()
        fn_b()
    ta = tb = ca = cb = 0.0
    for xy, hd in poses:
        scene.place_vehicle(xy, 1.5, hd)
        t0, c0 = time.perf_counter(), time.process_time()
        fn_a()
        t1, c1 = time.perf_counter(), time.process_time()
        fn_b()
        t2, c2 = time.perf_counter(), time.process_time()
        ta, tb = ta + t1 - t0, tb + t2 - t1
        ca, cb = ca + c1 - c0, cb + c2 - c1
    CPU_RATIO[label] = cb / max(ca, 1e-12)
    return len(poses) / ta, len(poses) / tb


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=40, help="poses per timed configuration")
    ap.add_argument("--set", action="append", default=[], help="config override, e.g. scene.clutter=typical")
    ap.add_argument("--detector-only", action="store_true", help="only the detector latency part")
    args = ap.parse_args()
    cfg = load_config(None, ["route.path=1", *args.set])
    scene = build_scene(route_from_config(cfg.route), cfg)
    rng = np.random.default_rng(0)
    poses = _poses(scene, args.frames, rng)
    m, d, cam_name = scene.model, scene.data, scene.camera_name
    print(
        f"scene: path 1, {m.ngeom} geoms, camera {cfg.camera.width_px}x{cfg.camera.height_px}, water {cfg.water.jerlov}"
    )
    if args.detector_only:
        detector_latency(cfg, scene, poses)
        return

    # Baseline: mujoco.Renderer.render (RGB) of the same scene under the model's own lights, no shadows,
    # timed alternately with ours. Ours: render + depth + image formation + backscatter + sensor, no labels.
    options = [
        ("default (no shadows, no MSAA)", {}),
        ("forward lamp shadow, 512 px map", {"lamp_shadows": "one", "shadow_map_px": 512}),
        ("forward lamp shadow, 1024 px map", {"lamp_shadows": "one", "shadow_map_px": 1024}),
        ("both lamps' shadows, 512 px map", {"lamp_shadows": "all", "shadow_map_px": 512}),
        ("MSAA 4x, no shadows", {"msaa_samples": 4}),
        ("default + segmentation labels", {"segmentation": True}),
    ]
    print(f"{'option':38s} {'ours fps':>9s} {'bare fps':>9s} {'ratio':>6s} {'CPU ratio':>9s}   (goal: default >= 0.5)")
    post_ms = float("nan")
    backend = "?"
    for label, over in options:
        over = {"segmentation": False, **over}
        cam_cfg = dataclasses.replace(cfg.camera, **over)
        with CameraRenderer(m, cam_cfg, cam_name, water=cfg.water) as cam:
            # The same multisampling for the baseline (it reads the model's setting when created).
            bare_r = mujoco.Renderer(m, cfg.camera.height_px, cfg.camera.width_px)

            def bare(bare_r=bare_r) -> None:
                bare_r.update_scene(d, camera=cam_name)
                bare_r.render()

            ours, base = _paired_fps(lambda cam=cam: cam.render(d, 0.0), bare, poses, scene, label)
            bare_r.close()
            if label.startswith("default ("):
                backend = cam.backend
                rgb, depth = cam.render_raw(d)
                up = cam.up_in_camera(d)
                t0 = time.perf_counter()
                for _ in range(30):
                    cam.water.apply(rgb, depth, up)
                post_ms = (time.perf_counter() - t0) / 30 * 1e3
        print(f"{label:38s} {ours:9.1f} {base:9.1f} {ours / base:6.2f} {CPU_RATIO[label]:9.2f}")
    m.vis.quality.offsamples = int(cfg.camera.msaa_samples)
    print(f"backend: {backend}; image formation + backscatter + sensor alone: {post_ms:.2f} ms/frame")

    detector_latency(cfg, scene, poses)


def detector_latency(cfg, scene, poses, reps: int = 3) -> None:
    """Detector latency at 1.5 m (the oriented bank at half scale) and 3 m (at processing scale)."""
    for altitude_m in (1.5, 3.0):
        _detector_latency(cfg, scene, poses, altitude_m, reps)


def _detector_latency(cfg, scene, poses, altitude_m: float, reps: int) -> None:
    """Per-frame latency of the OpenCV detector on one core, with the first (edge-pair) pipeline as baseline.

    Both run on the same rendered frames (half with cable, half cable-free), interleaved frame by frame so
    that a machine loaded by others slows both alike; the first pass warms caches and is not timed.
    """
    from auvsim.perception import EdgePairDetector

    cv2.setNumThreads(1)
    m, d, cam_name = scene.model, scene.data, scene.camera_name
    intr = Intrinsics.from_config(cfg.camera)
    hessian = dataclasses.replace(cfg.detector, ridge_along_widths=0.0)
    pipelines = {
        "ridge (default)": OpenCVDetector(intr, cfg.detector, cfg.scene.cable_diameter_m),
        # The ridge detector before the oriented bank (isotropic Hessian, single-sample profiles).
        "ridge, isotropic Hessian (along 0)": OpenCVDetector(intr, hessian, cfg.scene.cable_diameter_m),
        "edge_pair (first pipeline, baseline)": EdgePairDetector(intr, cfg.detector, cfg.scene.cable_diameter_m),
    }
    frames = []
    with CameraRenderer(m, cfg.camera, cam_name, water=cfg.water, segmentation=False) as cam:
        for xy, hd in poses:
            scene.place_vehicle(xy, altitude_m, hd)
            frames.append(cam.render(d, 0.0).rgb)
    times: dict[str, list[float]] = {k: [] for k in pipelines}
    for rep in range(reps + 1):
        for rgb in frames:
            order = list(pipelines.items()) if rep % 2 == 0 else list(pipelines.items())[::-1]
            for name, det in order:
                t0 = time.perf_counter()
                det.detect_line(rgb, altitude_m)
                if rep > 0:
                    times[name].append(1e3 * (time.perf_counter() - t0))
    clutter = getattr(cfg.scene, "clutter", "none")
    print(
        f"OpenCV detector, one core, {intr.width}x{intr.height}, {altitude_m:g} m, clutter {clutter}, {len(frames)} frames:"
    )
    base = np.median(times["edge_pair (first pipeline, baseline)"])
    for name, t in times.items():
        t = np.asarray(t)
        print(
            f"  {name:38s}: median {np.median(t):6.2f} ms, p95 {np.percentile(t, 95):6.2f} ms"
            f"  (median / baseline {np.median(t) / base:.2f}x)"
        )


if __name__ == "__main__":
    main()
