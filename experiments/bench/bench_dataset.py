"""Benchmark: labelled 640x480 dataset frames per second vs bare RGB + segmentation render throughput, same scene, same run."""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from auvsim.config import load_config
from auvsim.dataset.generate import build_context, route_poses
from auvsim.dataset.shards import DatasetSettings, generate_dataset
from auvsim.dataset.trajectories import body_position_enu_m
from auvsim.rotations import rpy_to_quat


def bare_render_fps(cfg_dict: dict, route: int, frames: int, seed: int) -> float:
    """RGB + depth pass and segmentation pass only (no image formation, labels or files) at the dataset's poses."""
    ctx = build_context(cfg_dict, route, 0.025, seed)
    poses = route_poses(ctx.cfg, ctx.route, frames, seed)
    model, data = ctx.scene.model, ctx.scene.data
    adr = int(model.joint("auv/root").qposadr[0])
    try:
        ctx.renderer.render_raw(data)
        t0 = time.perf_counter()
        for p in poses:
            data.qpos[adr : adr + 7] = [
                *body_position_enu_m(p, ctx.camera_in_body_m, ctx.scene.terrain_height_m),
                *rpy_to_quat(p.rpy_rad),
            ]
            mujoco.mj_forward(model, data)
            ctx.renderer.render_raw(data)
            ctx.renderer.render_segmentation(data, update=False)
        return frames / (time.perf_counter() - t0)
    finally:
        ctx.close()


def dataset_fps(cfg_dict: dict, route: int, frames: int, seed: int, workers: int) -> float:
    """Labelled frames/s of `auvsim dataset` end to end (worker start-up, scene builds, PNGs, labels, COCO, card)."""
    with tempfile.TemporaryDirectory() as tmp:
        s = DatasetSettings(
            out_dir=tmp,
            frames=frames,
            routes=(route,),
            split={"train": (route,)},
            seed=seed,
            config=cfg_dict,
            shard_size=50,
        )
        t0 = time.perf_counter()
        generate_dataset(s, workers=workers, progress=False)
        return frames / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--route", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_config(None, ["camera.width_px=640", "camera.height_px=480"])
    d = cfg.to_dict()
    print(f"cores: {os.cpu_count()}, frames: {args.frames}, route: {args.route}, 640x480")
    bare = bare_render_fps(d, args.route, args.frames, args.seed)
    print(f"bare RGB+depth+segmentation render, 1 process: {bare:.1f} fps")
    for workers in (1, 2):
        fps = dataset_fps(d, args.route, args.frames, args.seed, workers)
        print(
            f"labelled dataset frames, {workers} worker(s) (incl. start-up, PNG, labels, metadata): {fps:.1f} fps"
            f"  ratio to bare render: {fps / bare:.2f}"
        )


if __name__ == "__main__":
    main()
