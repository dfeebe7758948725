"""Mission real-time factor: oracle path-3 mission, rendered OpenCV mission, against bare mj_step in the same run.

Usage: python experiments/bench/bench_mission.py [--path 3] [--opencv-seconds 600]
Goals (issue 7): oracle path-3 mission >= 500x real time on one core; rendering + OpenCV >= 20x.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from auvsim.config import load_config
from auvsim.sim import Mission


def bare_step_rtf(model: mujoco.MjModel, seconds: float = 5.0) -> float:
    """Real-time factor of plain mj_step on the same compiled model (no hydrodynamics, no Python per step)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n = int(seconds / model.opt.timestep)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n)
    return n * model.opt.timestep / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--path", type=int, default=3)
    ap.add_argument("--opencv-seconds", type=float, default=600.0, help="simulated seconds of the rendered mission")
    args = ap.parse_args()

    cfg = load_config(None, [f"route.path={args.path}"])
    t0 = time.perf_counter()
    mission = Mission(cfg)
    build_s = time.perf_counter() - t0
    res = mission.run()
    bare = bare_step_rtf(mission.scene.model)
    rtf = res["mission_time_s"] / res["wall_time_s"]
    print(
        f"oracle path {args.path}: {res['mission_time_s']:.0f} s simulated in {res['wall_time_s']:.2f} s wall "
        f"(build {build_s:.2f} s), efficiency {100 * res['observation_efficiency']:.1f} %, end {res['end_status']}"
    )
    print(
        f"  real-time factor {rtf:.0f}x (goal >= 500x); bare mj_step {bare:.0f}x; ratio mission/bare {rtf / bare:.3f}"
    )

    cfg_cv = load_config(
        None, [f"route.path={args.path}", "detector.kind=opencv", f"run.time_limit_s={args.opencv_seconds}"]
    )
    mission_cv = Mission(cfg_cv)
    res_cv = mission_cv.run()
    rtf_cv = res_cv["mission_time_s"] / res_cv["wall_time_s"]
    print(
        f"opencv path {args.path} ({res_cv['mission_time_s']:.0f} s segment, rendered 640x480 at 1 Hz): "
        f"real-time factor {rtf_cv:.1f}x (goal >= 20x); ratio to the oracle mission {rtf_cv / rtf:.3f}"
    )


if __name__ == "__main__":
    main()
