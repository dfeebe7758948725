"""CableSearch-v0 vector envs against separate oracle missions: aggregate camera frames per second.

Usage: python experiments/bench/bench_env.py [--envs 8] [--frames 200] [--configs a,b,...] [--set K=V ...] [--json]
Goal (issue 16): 8 vectorised environments step at >= 0.7x the aggregate frames/s of 8 separate oracle
missions. Every configuration runs the same configs (run.seed = 0..n-1) and flies the planner's legs (an env is
given `info["planner_action"]`); each is timed over the same number of frames per env after its scenes are
built. The baseline (8 missions, one process each) runs before the first configuration and after each one, and
each configuration's ratio is against the mean of the baselines on either side of it, so a machine whose load
drifts during the run shows as a spread between neighbouring baselines (printed) rather than as a bias.

Configurations (`--configs`, default all):
  batched        `gym.make_vec(ENV_ID, n)`: BatchedVectorEnv, the envs grouped into one worker per usable CPU
  batched_repeat4  the same with `action_repeat=4` (one leg held for 4 frames; a policy decides every 4 s)
  async          gymnasium AsyncVectorEnv (one process per env, shared-memory observations), fork
  async_maxconc  AsyncVectorEnv with max_concurrency = usable CPUs, fork
  async_forkserver  AsyncVectorEnv, forkserver start method
  missions_grouped  no env: the missions split into one process per usable CPU, each stepping its group in turn
                 (the same process count as `batched`: the most any batched env could reach)
On a machine other programs load, the scheduler shares CPU per process, so configurations with fewer processes
than the baseline's 8 get less of it: frames per CPU-second (all of a configuration's processes) is printed
beside the wall figure as the load-independent comparison; the goal is the wall ratio on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from auvsim.config import load_config
from auvsim.errors import UserError

CONFIGS = ("batched", "batched_repeat4", "async", "async_maxconc", "async_forkserver", "missions_grouped")


def usable_cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process (/proc/PID/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _missions_worker(sets: list[str], seeds: list[int], frames: int, barrier, queue) -> None:
    from auvsim.mission import Mission

    ms = [Mission(load_config(None, [*sets, f"run.seed={s}"])) for s in seeds]
    barrier.wait()
    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    for _ in range(frames):
        for m in ms:  # in turn, as a batched worker steps its group
            if not m.done:
                m.step()
                n += 1
    queue.put((n, t0, time.perf_counter(), time.process_time() - c0))
    for m in ms:
        m.close()


def missions_fps(sets: list[str], n: int, frames: int, n_procs: int | None = None) -> dict:
    """Aggregate frames/s of `n` missions in `n_procs` processes (default one each), from a common start."""
    groups = np.array_split(np.arange(n), n if n_procs is None else n_procs)
    ctx = mp.get_context("fork")
    barrier, queue = ctx.Barrier(len(groups)), ctx.Queue()
    procs = [
        ctx.Process(target=_missions_worker, args=(sets, [int(s) for s in g], frames, barrier, queue)) for g in groups
    ]
    for p in procs:
        p.start()
    got = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    total = sum(g[0] for g in got)
    # time.perf_counter is CLOCK_MONOTONIC on Linux: comparable across processes of one machine.
    wall = max(g[2] for g in got) - min(g[1] for g in got)
    cpu = sum(g[3] for g in got)
    return {
        "fps": total / wall,
        "frames": total,
        "cpu_s": cpu,
        "frames_per_cpu_s": total / cpu,
        "processes": len(groups),
    }


def make_vector(name: str, sets: list[str], n: int):
    import gymnasium as gym
    from gymnasium.vector import AsyncVectorEnv

    from auvsim.envs import ENV_ID, CableSearchEnv

    def fns():
        return [lambda: CableSearchEnv(sets=sets) for _ in range(n)]

    if name == "batched":
        return gym.make_vec(ENV_ID, num_envs=n, sets=sets)
    if name == "batched_repeat4":
        return gym.make_vec(ENV_ID, num_envs=n, sets=sets, action_repeat=4)
    if name == "async":
        return AsyncVectorEnv(fns(), context="fork")
    if name == "async_maxconc":
        return AsyncVectorEnv(fns(), context="fork", max_concurrency=usable_cpus())
    if name == "async_forkserver":
        return AsyncVectorEnv(fns(), context="forkserver")
    raise ValueError(name)


def vector_fps(name: str, sets: list[str], n: int, frames: int) -> dict:
    """Aggregate frames/s of `n` CableSearch-v0 envs in vector env `name`, planner-driven, `frames` each."""
    venv = make_vector(name, sets, n)
    _, info = venv.reset(seed=list(range(n)))
    pids = [p.pid for p in getattr(venv.unwrapped, "processes", [])]
    alive = np.ones(n, bool)
    done_frames = np.zeros(n, int)
    total = 0
    c0 = time.process_time() + sum(_cpu_s(p) for p in pids)
    t0 = time.perf_counter()
    while (alive & (done_frames < frames)).any():
        _, _, term, trunc, info = venv.step(info["planner_action"])
        got = info["frames"] if "frames" in info else np.ones(n, int)
        total += int(got[alive].sum())
        done_frames += np.where(alive, got, 0)
        alive &= ~(term | trunc)  # an ended env's next step is its reset, not a frame
    elapsed = time.perf_counter() - t0
    cpu = time.process_time() + sum(_cpu_s(p) for p in pids) - c0
    venv.close()
    return {
        "fps": total / elapsed,
        "frames": total,
        "cpu_s": cpu,
        "frames_per_cpu_s": total / cpu,
        "processes": len(pids),
    }


def run(configs: list[str], sets: list[str], n: int, frames: int) -> dict:
    """Baseline, then each configuration followed by a baseline; ratios against the two neighbouring baselines."""
    baselines = [missions_fps(sets, n, frames)]
    rows = []
    for name in configs:
        if name == "missions_grouped":
            res = missions_fps(sets, n, frames, n_procs=min(n, usable_cpus()))
        else:
            res = vector_fps(name, sets, n, frames)
        baselines.append(missions_fps(sets, n, frames))
        before, after = baselines[-2], baselines[-1]
        base_fps = 0.5 * (before["fps"] + after["fps"])
        base_cpu = 0.5 * (before["frames_per_cpu_s"] + after["frames_per_cpu_s"])
        rows.append(
            {
                "config": name,
                **res,
                "baseline_fps_before": before["fps"],
                "baseline_fps_after": after["fps"],
                "ratio": res["fps"] / base_fps,
                "ratio_per_cpu_s": res["frames_per_cpu_s"] / base_cpu,
            }
        )
    return {"baselines": baselines, "configs": rows}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump (as the auvsim CLI)
        print(f"{self.prog}: {message}", file=sys.stderr)
        sys.exit(2)


def main(argv: list[str] | None = None) -> None:
    ap = _Parser(prog="bench_env.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--envs", type=int, default=8, help="environments / missions (default 8)")
    ap.add_argument("--frames", type=int, default=200, help="camera frames each (default 200)")
    ap.add_argument("--configs", default=",".join(CONFIGS), help=f"comma-separated, of {', '.join(CONFIGS)}")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    if args.envs < 1:
        ap.error(f"--envs = {args.envs}: needs >= 1")
    if args.frames < 1:
        ap.error(f"--frames = {args.frames}: needs >= 1")
    configs = [c for c in args.configs.split(",") if c]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown or not configs:
        ap.error(f"--configs = {args.configs!r}: accepted are {', '.join(CONFIGS)}")
    sets = ["route.path=3", "detector.kind=oracle", *args.set]
    try:
        load_config(None, sets)  # a bad --set fails here, in one line, before any process starts
    except UserError as exc:
        ap.error(str(exc))
    out = {
        "envs": args.envs,
        "frames_each": args.frames,
        "sets": sets,
        "usable_cpus": usable_cpus(),
        "load_average_at_start": os.getloadavg(),
        "goal_ratio": 0.7,
        **run(configs, sets, args.envs, args.frames),
    }
    out["load_average_at_end"] = os.getloadavg()
    if args.json:
        print(json.dumps(out, indent=2))
        return
    b = ", ".join(f"{x['fps']:.0f}" for x in out["baselines"])
    print(
        f"baseline: {args.envs} separate oracle missions ({args.envs} processes), {args.frames} frames each; "
        f"frames/s aggregate per run: {b}"
    )
    print(f"{'configuration':18s} {'procs':>5s} {'frames/s':>9s} {'ratio':>6s} {'frames/CPU-s':>12s} {'ratio':>6s}")
    for r in out["configs"]:
        print(
            f"{r['config']:18s} {r['processes']:5d} {r['fps']:9.0f} {r['ratio']:6.3f} "
            f"{r['frames_per_cpu_s']:12.0f} {r['ratio_per_cpu_s']:6.3f}"
        )
    la0, la1 = out["load_average_at_start"][0], out["load_average_at_end"][0]
    print(
        f"goal: ratio >= 0.7 (wall, against the mean of the baselines before and after); {usable_cpus()} CPUs, "
        f"load average {la0:.1f} -> {la1:.1f} (a load above 0 means other programs shared the CPUs)"
    )


if __name__ == "__main__":
    main()
