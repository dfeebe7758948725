"""Benchmark: labelled 640x480 dataset frames per second vs bare RGB + depth + segmentation render, same scene, same run.

Each measurement runs in a fresh process, because Mesa reads llvmpipe's thread count (LP_NUM_THREADS) once,
when the process creates its first GL context. The bare render is measured both at Mesa's default thread
count and single-threaded (LP_NUM_THREADS=0, what the dataset workers use); the faster is the baseline.
Both sides draw the same scene: the route, the `--clutter` preset and a 0.025 m cable (the dataset's
per-block clutter and diameter draws are pinned to those), 640x480, the same poses.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
BARE_DIAMETER_M = 0.025  # cable diameter of every scene measured here (the dataset's is pinned to it)


def _cfg_dict(clutter: str) -> dict:
    from auvsim.config import load_config
    from auvsim.perception.evaluate import clutter_presets

    sets = ["camera.width_px=640", "camera.height_px=480"]
    if len(clutter_presets()) > 1:  # the tree has the scene.clutter knob
        sets.append(f"scene.clutter={clutter}")
    return load_config(None, sets).to_dict()


def bare_render_fps(cfg_dict: dict, route: int, frames: int, seed: int) -> float:
    """RGB + depth pass and segmentation pass only (no image formation, labels or files) at the dataset's poses."""
    import mujoco

    from auvsim.dataset.generate import build_context, route_poses
    from auvsim.dataset.trajectories import body_position_enu_m
    from auvsim.geometry.rotations import rpy_to_quat

    ctx = build_context(cfg_dict, route, BARE_DIAMETER_M, seed)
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
            ctx.scene.cull(p.camera_xy_enu_m, 1.5 * p.altitude_m + 1.0)
            ctx.renderer.render_raw(data)
            ctx.renderer.render_segmentation(data, update=False)
        return frames / (time.perf_counter() - t0)
    finally:
        ctx.close()


def steady_state(cfg_dict: dict, route: int, frames: int, seed: int) -> dict:
    """Per-frame cost without start-up: one context, `render_frame` (formation, labels, PNGs, record) and the
    bare RGB + depth + segmentation render timed alternately frame by frame at the same poses (CPU seconds
    of this process, which a loaded machine distorts less than wall time; both single-threaded)."""
    import mujoco

    from auvsim.dataset.generate import build_context, frame_randomization, render_frame, route_poses
    from auvsim.dataset.randomize import RandomizationRanges

    ctx = build_context(cfg_dict, route, BARE_DIAMETER_M, seed)
    poses = route_poses(ctx.cfg, ctx.route, frames, seed)
    ranges = RandomizationRanges()
    model, data = ctx.scene.model, ctx.scene.data
    t_ours = t_bare = 0.0
    try:
        for i, p in enumerate(poses):
            fr = frame_randomization(seed, i, ranges, len(ctx.base_lamps))
            t0 = time.process_time()
            render_frame(ctx, p, fr, index=i, split="train", shard=0, depth="none")
            t1 = time.process_time()
            mujoco.mj_forward(model, data)
            ctx.renderer.render_raw(data)
            ctx.renderer.render_segmentation(data, update=False)
            t2 = time.process_time()
            if i >= 2:  # warm-up frames (numba and GL first calls) not timed
                t_ours, t_bare = t_ours + t1 - t0, t_bare + t2 - t1
        n = max(len(poses) - 2, 1)
        return {"ours_ms": 1e3 * t_ours / n, "bare_ms": 1e3 * t_bare / n}
    finally:
        ctx.close()


def dataset_fps(cfg_dict: dict, route: int, frames: int, seed: int, workers: int, clutter: str) -> float:
    """Labelled frames/s of `auvsim dataset` end to end (worker start-up, scene builds, PNGs, labels, COCO, card).

    The dataset draws a clutter preset and a cable diameter per block of frames; here both are pinned to the
    bare render's (`clutter`, BARE_DIAMETER_M), so that both sides draw the same scene.
    """
    import dataclasses

    from auvsim.dataset.randomize import RandomizationRanges
    from auvsim.dataset.shards import DatasetSettings, generate_dataset

    ranges = dataclasses.replace(
        RandomizationRanges(), clutter_presets=(clutter,), cable_diameters_m=(BARE_DIAMETER_M,)
    )
    with tempfile.TemporaryDirectory() as tmp:
        s = DatasetSettings(
            out_dir=tmp,
            frames=frames,
            routes=(route,),
            split={"train": (route,)},
            seed=seed,
            config=cfg_dict,
            shard_size=50,
            ranges=ranges,
        )
        t0 = time.perf_counter()
        generate_dataset(s, workers=workers, progress=False)
        return frames / (time.perf_counter() - t0)


def build_costs(cfg_dict: dict, route: int, seed: int, clutter: str) -> dict:
    """Wall seconds of the fixed cost a dataset pays per scene: the scene build (what a forking pool does once,
    in the parent) and the renderer (GL context, model upload, image formation: every worker's own)."""
    from auvsim.dataset.generate import build_context, build_scene_only

    t0 = time.perf_counter()
    built = build_scene_only(cfg_dict, route, BARE_DIAMETER_M, clutter)
    t1 = time.perf_counter()
    ctx = build_context(cfg_dict, route, BARE_DIAMETER_M, seed, clutter, built)
    t2 = time.perf_counter()
    ctx.close()
    return {"scene_s": t1 - t0, "renderer_s": t2 - t1}


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _child(args: argparse.Namespace) -> None:
    d = _cfg_dict(args.clutter)
    c0 = _cpu_s()
    if args.child == "steady":
        print(json.dumps(steady_state(d, args.route, min(args.frames, 60), args.seed)))
        return
    if args.child == "build":
        print(json.dumps(build_costs(d, args.route, args.seed, args.clutter)))
        return
    if args.child == "bare":
        fps = bare_render_fps(d, args.route, args.frames, args.seed)
    else:
        fps = dataset_fps(d, args.route, args.frames, args.seed, args.workers, args.clutter)
    # CPU seconds per frame (all threads, worker processes included): what a machine shared with other
    # jobs cannot distort, unlike wall-clock fps. (The bare figure includes its scene build.)
    print(json.dumps({"fps": fps, "cpu_fps": args.frames / max(_cpu_s() - c0, 1e-9)}))


def _run(kind: str, args: argparse.Namespace, threads: str | None, workers: int = 1) -> dict:
    env = dict(os.environ)
    env.pop("LP_NUM_THREADS", None)
    if threads is not None:
        env["LP_NUM_THREADS"] = threads
    cmd = [sys.executable, __file__, "--child", kind, "--workers", str(workers), "--clutter", args.clutter]
    cmd += ["--frames", str(args.frames), "--route", str(args.route), "--seed", str(args.seed)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--route", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--clutter", default="typical", help="scene.clutter preset (ignored where the knob is absent)")
    ap.add_argument("--child", choices=("bare", "dataset", "steady", "build"), help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args)
        return
    from auvsim.perception.evaluate import clutter_presets

    if args.clutter not in clutter_presets():
        print(f"(scene.clutter {args.clutter!r} not in this tree: {', '.join(clutter_presets())}; using none)")
        args.clutter = "none"
    print(f"cores: {os.cpu_count()}, frames: {args.frames}, route: {args.route}, 640x480, clutter: {args.clutter}")
    # Untimed warm-up: the first process after a code change compiles the numba kernels into their disk
    # cache (seconds) and may build the clutter mesh cache; whichever timed run came first would pay for it.
    _run("dataset", argparse.Namespace(**{**vars(args), "frames": 4}), None, 1)
    bare_default = _run("bare", args, None)
    bare_single = _run("bare", args, "0")
    base = max(bare_default["fps"], bare_single["fps"])
    base_cpu = max(bare_default["cpu_fps"], bare_single["cpu_fps"])
    print(f"uptime load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for name, r in (("Mesa default threads", bare_default), ("LP_NUM_THREADS=0    ", bare_single)):
        print(
            f"bare RGB+depth+segmentation render, 1 process, {name}: {r['fps']:.1f} fps wall, "
            f"{r['cpu_fps']:.1f} frames per CPU second"
        )
    print(f"baseline (the faster): {base:.1f} fps wall, {base_cpu:.1f} frames per CPU second")
    fps = {}
    for workers in (1, 2):
        fps[workers] = _run("dataset", args, None, workers)  # the dataset's own default (LP_NUM_THREADS=0)
        print(
            f"labelled dataset frames, {workers} worker(s) (incl. start-up, PNG, labels, metadata): "
            f"{fps[workers]['fps']:.1f} fps wall (ratio to bare {fps[workers]['fps'] / base:.2f}, goal >= 0.5), "
            f"{fps[workers]['cpu_fps']:.1f} per CPU second (ratio {fps[workers]['cpu_fps'] / base_cpu:.2f})"
        )
    print(f"2 workers / 1 worker, wall clock: {fps[2]['fps'] / fps[1]['fps']:.2f}x (goal >= 1.6x)")
    print(
        f"SUMMARY 1 worker {fps[1]['fps']:.1f} fps, 2 workers {fps[2]['fps']:.1f} fps, bare {base:.1f} fps; "
        f"ratios to bare {fps[1]['fps'] / base:.2f} / {fps[2]['fps'] / base:.2f} (goal >= 0.5); "
        f"2w/1w {fps[2]['fps'] / fps[1]['fps']:.2f}x (goal >= 1.6x)"
    )
    # Not the dataset's default: one worker whose llvmpipe rasterises on every core (what a lone worker could use).
    lp = _run("dataset", args, str(os.cpu_count()), 1)
    print(
        f"(1 worker with LP_NUM_THREADS={os.cpu_count()}, not the default: {lp['fps']:.1f} fps wall, ratio to bare "
        f"{lp['fps'] / base:.2f}; 2 default workers / this {fps[2]['fps'] / lp['fps']:.2f}x)"
    )
    st = _run("steady", args, "0")
    print(
        f"steady state (one scene, no start-up), CPU ms per frame: labelled frame {st['ours_ms']:.1f}, "
        f"bare RGB+depth+segmentation {st['bare_ms']:.1f}, ratio bare/labelled {st['bare_ms'] / st['ours_ms']:.2f}"
        " (goal >= 0.5)"
    )
    b = _run("build", args, "0")
    n1 = args.frames * st["ours_ms"] / 1e3
    print(
        f"fixed cost per scene, wall: scene build {b['scene_s']:.2f} s (a forking pool pays it once, before the "
        f"fork), renderer {b['renderer_s']:.2f} s (every worker); {args.frames} labelled frames at the steady "
        f"CPU cost: {n1:.1f} s of work"
    )


if __name__ == "__main__":
    main()
