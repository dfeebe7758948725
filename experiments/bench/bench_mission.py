"""Mission real-time factor: oracle path-3 mission (compiled and Python tick) against bare mj_step in the same run.

Usage: python experiments/bench/bench_mission.py [--path 3] [--opencv-seconds 600] [--profile 25] [--json]
Goals (issue 14): the oracle path-3 mission >= 1000x real time and >= 0.25 of bare mj_step of the model it steps
(the vehicle-only physics model), both measured here in the same process. CPU seconds (process_time) are
printed beside wall seconds: on a shared, loaded machine the CPU figure is the one that compares across runs.
The rendered OpenCV mission (issue 7 goal >= 20x) runs when --opencv-seconds > 0.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from auvsim.config import load_config
from auvsim.mission import Mission


def bare_step_rtf(model: mujoco.MjModel, steps: int, repeats: int = 1) -> tuple[float, float]:
    """(wall, CPU) real-time factor of plain mj_step on `model` (no hydrodynamics, no Python per step).

    With `repeats` > 1 the fastest of that many runs (a stricter baseline on a shared machine).
    """
    best_wall = best_cpu = float("inf")
    for _ in range(repeats):
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        mujoco.mj_step(model, data, nstep=min(steps, 1000))  # warm the caches
        t0, c0 = time.perf_counter(), time.process_time()
        mujoco.mj_step(model, data, nstep=steps)
        best_wall = min(best_wall, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    sim_s = steps * model.opt.timestep
    return sim_s / best_wall, sim_s / max(best_cpu, 1e-9)


def run_oracle(path: int, tick: str, profile: int = 0) -> dict:
    cfg = load_config(None, [f"route.path={path}", f"vehicle.tick={tick}"])
    t0 = time.perf_counter()
    mission = Mission(cfg)
    build_s = time.perf_counter() - t0
    prof = cProfile.Profile() if profile else None
    c0 = time.process_time()
    if prof is not None:
        prof.enable()
    res = mission.run()
    if prof is not None:
        prof.disable()
    cpu = time.process_time() - c0
    out = {
        "tick": tick,
        "mission_time_s": res["mission_time_s"],
        "wall_s": res["wall_time_s"],
        "cpu_s": cpu,
        "build_s": build_s,
        "rtf_wall": res["mission_time_s"] / res["wall_time_s"],
        "rtf_cpu": res["mission_time_s"] / max(cpu, 1e-9),
        "observation_efficiency": res["observation_efficiency"],
        "end_status": res["end_status"],
        "physics_steps": mission.vehicle.step_count,
        "physics_geoms": mission.phys_model.ngeom,
        "render_geoms": mission.scene.model.ngeom,
        "_models": (mission.phys_model, mission.scene.model),
    }
    if prof is not None:
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(profile)
        out["profile"] = buf.getvalue()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--path", type=int, default=3)
    ap.add_argument("--opencv-seconds", type=float, default=600.0, help="simulated seconds of the rendered mission")
    ap.add_argument("--profile", type=int, default=0, help="print the top N cProfile rows of a third oracle run")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()

    # Every numba kernel (vehicle tick, frame loop, mapper envelope, ...) loads from numba's cache or compiles
    # (~20 s after a code change) outside the timed runs: a whole untimed mission reaches them all. A 2 s
    # warm-up left the mapper's kernels to compile inside the first timed run (0.11 instead of 0.24 in a
    # fresh checkout).
    Mission(load_config(None, [f"route.path={args.path}"])).run()
    runs = {tick: run_oracle(args.path, tick) for tick in ("compiled", "python")}
    phys, _ = runs["compiled"].pop("_models")
    runs["python"].pop("_models")
    # The baseline before the physics/render split: the whole scene with its clutter, as missions stepped it.
    from auvsim.routes import route_from_config
    from auvsim.scene import build_scene

    cfg = load_config(None, [f"route.path={args.path}"])
    render = build_scene(route_from_config(cfg.route), cfg).model
    # The same model object the mission stepped (its timestep and density set by VehicleSim) for the same number
    # of physics steps as the compiled mission took; the fastest of three runs.
    mission_steps = runs["compiled"]["physics_steps"]
    bare_phys = bare_step_rtf(phys, mission_steps, repeats=3)
    bare_render = bare_step_rtf(render, 20_000)
    c = runs["compiled"]
    summary = {
        "path": args.path,
        "runs": runs,
        "bare_physics_steps": mission_steps,
        "bare_physics_model_rtf_wall": bare_phys[0],
        "bare_physics_model_rtf_cpu": bare_phys[1],
        "bare_render_model_rtf_wall": bare_render[0],
        "bare_render_model_rtf_cpu": bare_render[1],
        "render_model_geoms_with_clutter": render.ngeom,
        "ratio_mission_to_bare_cpu": c["rtf_cpu"] / bare_phys[1],
        "ratio_mission_to_bare_wall": c["rtf_wall"] / bare_phys[0],
        "speedup_compiled_over_python_cpu": c["rtf_cpu"] / runs["python"]["rtf_cpu"],
        "goal_rtf_1000": c["rtf_cpu"] >= 1000.0,
        "goal_ratio_0_25": c["rtf_cpu"] / bare_phys[1] >= 0.25,
    }
    if args.profile:
        summary["profile"] = run_oracle(args.path, "compiled", args.profile)["profile"]
    if args.opencv_seconds > 0:
        cfg_cv = load_config(
            None, [f"route.path={args.path}", "detector.kind=opencv", f"run.time_limit_s={args.opencv_seconds}"]
        )
        with Mission(cfg_cv) as mission_cv:
            c0 = time.process_time()
            res_cv = mission_cv.run()
            cpu_cv = time.process_time() - c0
        summary["opencv_rtf_wall"] = res_cv["mission_time_s"] / res_cv["wall_time_s"]
        summary["opencv_rtf_cpu"] = res_cv["mission_time_s"] / cpu_cv
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "profile"}, indent=2))
        return
    print(f"oracle path {args.path} ({c['mission_time_s']:.0f} s simulated; physics model {c['physics_geoms']} geoms, "
          f"render model {c['render_geoms']}):")  # fmt: skip
    print(f"  {'tick':<9} {'wall s':>7} {'CPU s':>7} {'RTF wall':>9} {'RTF CPU':>8} {'build s':>8}  efficiency  end")
    for r in runs.values():
        print(
            f"  {r['tick']:<9} {r['wall_s']:7.2f} {r['cpu_s']:7.2f} {r['rtf_wall']:9.0f} {r['rtf_cpu']:8.0f} "
            f"{r['build_s']:8.2f}  {100 * r['observation_efficiency']:9.1f} %  {r['end_status']}"
        )
    print(
        f"  bare mj_step, physics model ({mission_steps} steps, best of 3): {bare_phys[0]:.0f}x wall, {bare_phys[1]:.0f}x CPU; "
        f"whole scene with clutter ({render.ngeom} geoms, what missions stepped before): {bare_render[0]:.0f}x wall, "
        f"{bare_render[1]:.0f}x CPU"
    )
    print(
        f"  compiled mission / bare physics mj_step: {summary['ratio_mission_to_bare_cpu']:.3f} CPU, "
        f"{summary['ratio_mission_to_bare_wall']:.3f} wall (goal >= 0.25: "
        f"{'met' if summary['goal_ratio_0_25'] else 'NOT met'}); RTF goal >= 1000x (CPU): "
        f"{'met' if summary['goal_rtf_1000'] else 'NOT met'}; compiled / python tick "
        f"{summary['speedup_compiled_over_python_cpu']:.2f}x"
    )
    if "opencv_rtf_cpu" in summary:
        print(
            f"opencv path {args.path} ({args.opencv_seconds:.0f} s segment, rendered): "
            f"{summary['opencv_rtf_wall']:.1f}x wall, {summary['opencv_rtf_cpu']:.1f}x CPU (goal >= 20x)"
        )
    if args.profile:
        print(summary["profile"])


if __name__ == "__main__":
    main()
