"""Benchmark: OpenCV detector ms per 640x480 frame on one core; camera pipeline fps vs bare mujoco.Renderer."""

from __future__ import annotations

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


def _fps(fn, poses, scene) -> float:
    for xy, hd in poses[:3]:  # warm-up
        scene.place_vehicle(xy, 1.5, hd)
        fn()
    t0 = time.perf_counter()
    for xy, hd in poses:
        scene.place_vehicle(xy, 1.5, hd)
        fn()
    return len(poses) / (time.perf_counter() - t0)


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=__doc__).parse_args()
    cfg = load_config(None, ["route.path=1"])
    scene = build_scene(route_from_config(cfg.route), cfg)
    rng = np.random.default_rng(0)
    poses = _poses(scene, 60, rng)
    m, d, cam_name = scene.model, scene.data, scene.camera_name
    print(f"scene: path 1, {m.ngeom} geoms, camera {cfg.camera.width_px}x{cfg.camera.height_px}")

    with CameraRenderer(m, cfg.camera, cam_name, water=cfg.water, segmentation=False) as cam:
        ours = _fps(lambda: cam.render(d, 0.0), poses, scene)
        print(f"backend: {cam.backend}")
        # Post-processing alone on one frame (the part this package adds to the GL pass).
        rgb, depth = cam.render_raw(d)
        t0 = time.perf_counter()
        for _ in range(50):
            cam.water.apply(rgb, depth)
        post_ms = (time.perf_counter() - t0) / 50 * 1e3
    with CameraRenderer(m, cfg.camera, cam_name, water=cfg.water, segmentation=True) as cam:
        ours_seg = _fps(lambda: cam.render(d, 0.0), poses, scene)
    bare_r = mujoco.Renderer(m, cfg.camera.height_px, cfg.camera.width_px)

    def bare() -> None:
        bare_r.update_scene(d, camera=cam_name)
        bare_r.render()

    base = _fps(bare, poses, scene)
    bare_r.close()
    print(f"bare mujoco.Renderer.render (rgb)                 : {base:7.1f} fps  (baseline)")
    print(f"CameraRenderer.render rgb+depth+image formation   : {ours:7.1f} fps  ratio {ours / base:.2f} (goal >= 0.7)")
    print(f"  ... plus segmentation labels                    : {ours_seg:7.1f} fps  ratio {ours_seg / base:.2f}")
    print(f"image formation post-processing alone             : {post_ms:7.2f} ms/frame")

    # Detector on one core.
    cv2.setNumThreads(1)
    intr = Intrinsics.from_config(cfg.camera)
    det = OpenCVDetector(intr, cfg.detector, cfg.scene.cable_diameter_m)
    frames = []
    with CameraRenderer(m, cfg.camera, cam_name, water=cfg.water, segmentation=False) as cam:
        for xy, hd in poses:
            scene.place_vehicle(xy, 1.5, hd)
            frames.append(cam.render(d, 0.0).rgb)
    times = []
    for k, rgb in enumerate(frames * 3):
        t0 = time.perf_counter()
        det.detect_line(rgb, 1.5)
        if k >= len(frames):  # first pass warms caches
            times.append(1e3 * (time.perf_counter() - t0))
    t = np.array(times)
    with_cable, without = t.reshape(2, len(frames))[:, 0::2].ravel(), t.reshape(2, len(frames))[:, 1::2].ravel()
    print(
        f"OpenCV detector, one core, 640x480: median {np.median(t):.2f} ms, mean {t.mean():.2f} ms, "
        f"p95 {np.percentile(t, 95):.2f} ms (goal <= 10 ms)"
    )
    print(f"  with cable median {np.median(with_cable):.2f} ms, cable-free median {np.median(without):.2f} ms")
    # Baseline in the same run: cv2.Canny alone on the same frames (the floor of any edge-based detector).
    t0 = time.perf_counter()
    for rgb in frames:
        cv2.Canny(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), 50, 100)
    canny_ms = (time.perf_counter() - t0) / len(frames) * 1e3
    print(
        f"  baseline cv2.Canny on the full frame: {canny_ms:.2f} ms; detector / Canny = {np.median(t) / canny_ms:.1f}x"
    )


if __name__ == "__main__":
    main()
