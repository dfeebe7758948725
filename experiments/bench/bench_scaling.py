"""Cost against route length: CPU per simulated second, mapper update p50/p95 and peak RSS on meander routes.

Each size runs in its own process (peak RSS is per process): a deterministic meander route of the given
length is written as a route file, the oracle mission runs for a fixed simulated time (the same for every
size, so the vehicle is at the same phase of its mission and only the route length differs), and the child
reports build and run CPU, the mapper's update times and peak RSS. The ratio is against the smallest size
measured in the same run.

Usage: python experiments/bench/bench_scaling.py [--sizes-km 0.3 1 3 10] [--sim-s 1200] [--long-km 100 --long-sim-s 3600]
       [--mapper-only]   (the mapper alone on a synthetic tracking stream of the same duration: its own share)
       [--render]        (OpenCV detector on rendered frames: the tiled render model and its rebuilds, ms each)
       [--tile-length-m 0]  (the whole scene in one render model, the pre-tiling build, for comparison)
       [--set SECTION.KEY=VALUE ...]   (extra config for every size, e.g. mapper.nav_bias_states=heading)
Goals (issue 14): CPU per simulated s at 10 km within 1.5x of 0.3 km; peak RSS at 10 km <= 1.5 GB and at
100 km (one simulated hour) <= 4 GB; mapper update p95 at 10 km <= 5 ms.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def meander_route_csv(path: Path, length_m: float, seed: int = 0) -> list[list[float]]:
    """A laid-cable-like meander along x (bends of 60-400 m wavelength, a few metres); returns burial intervals.

    Points every 1 m (the loader resamples to the truth spacing); a quarter of the length buried in
    sections of 5-30 m, as on the reference routes (Table II: 20-31 %).
    """
    rng = np.random.default_rng(seed)
    x = np.arange(0.0, length_m + 1e-9, 1.0)
    y = np.zeros_like(x)
    for lam, amp in ((400.0, 6.0), (150.0, 3.0), (60.0, 1.5)):
        y += amp * np.sin(2 * np.pi * x / lam + rng.uniform(0, 2 * np.pi))
    path.write_text("x,y\n" + "\n".join(f"{a:.3f},{b:.4f}" for a, b in zip(x, y, strict=True)) + "\n")
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    buried, pos = [], 20.0
    while pos < arc[-1] - 40.0:
        seg = float(rng.uniform(5.0, 30.0))
        buried.append([round(pos, 2), round(pos + seg, 2)])
        pos += seg / 0.25  # one quarter buried on average
    return buried


def meander_sets(workdir: Path, length_km: float) -> list[str]:
    """`--set` lines of the deep meander route used at every size: the route file written into `workdir`."""
    route_file = workdir / f"meander_{length_km:g}km.csv"
    buried = meander_route_csv(route_file, 1000.0 * length_km)
    return [
        f"route.file={route_file}",
        f"route.burial_intervals_m={json.dumps(buried)}",
        "route.depth_m=775",
        "route.initial_uncertainty_m=77.5",
        "planner.kind=improved",
    ]


def child(
    length_km: float,
    sim_s: float,
    workdir: Path,
    extra: list[str] = (),
    render: bool = False,
    tile_m: float | None = None,
) -> dict:
    from auvsim.config import load_config
    from auvsim.mission import Mission

    overrides = [
        *meander_sets(workdir, length_km),
        # --render: the OpenCV detector on rendered frames (the tiled render model is built and rebuilt).
        f"detector.kind={'opencv' if render else 'oracle'}",
        f"run.time_limit_s={sim_s}",
        *extra,
    ]
    overrides += [] if tile_m is None else [f"scene.tile_length_m={tile_m}"]
    cfg = load_config(None, overrides)
    c0, w0 = time.process_time(), time.perf_counter()
    mission = Mission(cfg)
    build_cpu, build_wall = time.process_time() - c0, time.perf_counter() - w0
    rss_build = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    update_s: list[float] = []
    inner = mission.mapper.update

    def timed_update(nav):
        t = time.perf_counter()
        out = inner(nav)
        update_s.append(time.perf_counter() - t)
        return out

    mission.mapper.update = timed_update
    advance_s: list[float] = []
    inner_adv = mission.vehicle.advance

    def timed_advance(dt):
        t = time.perf_counter()
        inner_adv(dt)
        advance_s.append(time.perf_counter() - t)

    mission.vehicle.advance = timed_advance
    c1 = time.process_time()
    res = mission.run()
    run_cpu = time.process_time() - c1
    sim = float(res["mission_time_s"])
    u = np.array(update_s) * 1e3
    scene = mission.scene
    rebuild_s = list(getattr(scene, "rebuild_s", []))
    return {
        "length_km": length_km,
        "render": render,
        # A tiled scene compiles a render model only when something renders (an oracle run: never).
        "render_model_built": bool(getattr(scene, "has_render_model", True)),
        "tile_rebuilds": len(rebuild_s),
        "tile_rebuild_ms_mean": 1e3 * float(np.mean(rebuild_s)) if rebuild_s else None,
        "tile_rebuild_ms_max": 1e3 * float(np.max(rebuild_s)) if rebuild_s else None,
        "tile_rebuild_cpu_ms_mean": 1e3 * float(np.mean(scene.rebuild_cpu_s)) if rebuild_s else None,
        # Plus the renderer's upload of each new tile (a new MjrContext: meshes and textures to GL).
        "tile_upload_ms_mean": 1e3 * float(np.mean(mission.renderer_rebind_s)) if mission.renderer_rebind_s else None,
        "route_length_m": float(mission.route.length_m),
        # The coarse terrain's cell (the seabed's resolution between relief bands): it must not grow with length.
        "terrain_cell_m": float(max(scene.terrain.da_m, scene.terrain.dn_m)),
        # Clutter cells drawn (lazily, near the tiles built): a handful whatever the route's length.
        "clutter_cells_drawn": int(getattr(getattr(scene, "clutter", None), "cells_drawn", 0)),
        "mapper_nodes": int(mission.mapper.n_nodes),
        "sim_s": sim,
        "build_cpu_s": build_cpu,
        "build_wall_s": build_wall,
        "run_cpu_s": run_cpu,
        "cpu_ms_per_sim_s": 1e3 * run_cpu / sim if sim > 0 else None,
        "mapper_share": float(u.sum() / 1e3 / run_cpu) if run_cpu > 0 else None,
        # Vehicle tick + mj_step (wall time, like the mapper's): the scene's share, issue 14 items 3 and 5.
        "vehicle_physics_share": float(sum(advance_s) / run_cpu) if run_cpu > 0 else None,
        "mapper_max_ms": float(u.max()) if len(u) else None,
        "mapper_p50_ms": float(np.percentile(u, 50)) if len(u) else None,
        "mapper_p95_ms": float(np.percentile(u, 95)) if len(u) else None,
        "observed_stations": int(mission.mapper.observed.sum()),
        "peak_rss_after_build_mb": rss_build,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "end_status": res["end_status"],
    }


def child_mapper(length_km: float, sim_s: float, workdir: Path, extra: list[str] = ()) -> dict:
    """The mapper alone on the same route, fed a synthetic tracking stream (`auvsim/testing/synthetic.py`)."""
    from auvsim.config import load_config
    from auvsim.mapping import CableMapper
    from auvsim.routes import make_prior, route_from_config
    from auvsim.testing.synthetic import tracking_stream

    cfg = load_config(
        None,
        [*meander_sets(workdir, length_km), *extra],
    )
    c0, w0 = time.process_time(), time.perf_counter()
    route = route_from_config(cfg.route)
    prior = make_prior(route, cfg.displacement, seed=cfg.run.seed)
    mapper = CableMapper(prior, cfg.mapper)
    build_cpu, build_wall = time.process_time() - c0, time.perf_counter() - w0
    rss_build = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    speed = cfg.vehicle.speed_mps
    # Tracking from the start for sim_s seconds: the same stretch of cable whatever the route's length.
    # The stream generator scans every route sample per frame: give it only the stretch it flies over.
    keep = route.arc_m <= speed * sim_s + 50.0
    near = dataclasses.replace(
        route, points_enu_m=route.points_enu_m[keep], buried_intervals_m=route.buried_intervals_m
    )
    stream = tracking_stream(near, np.random.default_rng(0), speed_mps=speed, end_arc_m=speed * sim_s)
    cpu: list[float] = []
    for fr in stream:
        if fr.observation is not None:
            mapper.add_observation(fr.observation, fr.nav)
        t = time.process_time()
        mapper.update(fr.nav)
        cpu.append(time.process_time() - t)
    u = np.array(cpu) * 1e3
    sim = len(stream) / cfg.camera.rate_hz
    return {
        "length_km": length_km,
        "route_length_m": float(route.length_m),
        "mapper_nodes": int(mapper.n_nodes),
        "sim_s": sim,
        "build_cpu_s": build_cpu,
        "build_wall_s": build_wall,
        "run_cpu_s": float(u.sum() / 1e3),
        "cpu_ms_per_sim_s": float(u.sum() / sim),
        "mapper_share": 1.0,
        "vehicle_physics_share": 0.0,
        "mapper_p50_ms": float(np.percentile(u, 50)),
        "mapper_p95_ms": float(np.percentile(u, 95)),
        "mapper_max_ms": float(u.max()),
        "observed_stations": int(mapper.observed.sum()),
        "built_stations": int(mapper.n_built),
        "peak_rss_after_build_mb": rss_build,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "end_status": "stream_end",
    }


def run_size(
    length_km: float,
    sim_s: float,
    timeout_s: float,
    mapper_only: bool = False,
    render: bool = False,
    tile_m: float | None = None,
    extra: list[str] = (),
) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_scaling_") as tmp:
        cmd = [sys.executable, __file__, "--child", str(length_km), "--sim-s", str(sim_s), "--workdir", tmp]
        cmd += ["--mapper-only"] if mapper_only else []
        cmd += ["--render"] if render else []
        cmd += [] if tile_m is None else ["--tile-length-m", str(tile_m)]
        cmd += [f"--set={s}" for s in extra]
        try:
            # cwd = tmp: the scene's cable-mesh cache goes there, not into the repository.
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, cwd=tmp)
        except subprocess.TimeoutExpired:
            return {"length_km": length_km, "error": f"timed out after {timeout_s:.0f} s"}
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or ["no output"]
        return {"length_km": length_km, "error": f"exit {p.returncode}: {tail[0]}"}
    return json.loads(lines[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes-km", type=float, nargs="+", default=[0.3, 1.0, 3.0, 10.0])
    ap.add_argument("--sim-s", type=float, default=1200.0, help="simulated seconds per size (the same for all)")
    ap.add_argument("--long-km", type=float, default=0.0, help="also a route this long (e.g. 100) ...")
    ap.add_argument("--long-sim-s", type=float, default=3600.0, help="... run for this many simulated seconds")
    ap.add_argument("--timeout-s", type=float, default=3600.0, help="per size")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    ap.add_argument(
        "--mapper-only",
        action="store_true",
        help="the mapper alone on a synthetic tracking stream (CPU time per update), not the whole mission",
    )
    ap.add_argument(
        "--render",
        action="store_true",
        help="render every frame for the OpenCV detector (the tiled render model, its rebuilds) instead of the oracle",
    )
    ap.add_argument(
        "--tile-length-m", type=float, default=None, help="scene.tile_length_m (default: the config's; 0: whole scene)"
    )
    ap.add_argument(
        "--no-warmup",
        action="store_true",
        help="skip the throw-away first child (it fills numba's on-disk cache, which would bill the first size)",
    )
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="extra config, every size")
    ap.add_argument("--child", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--workdir", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        if args.mapper_only:
            print(json.dumps(child_mapper(args.child, args.sim_s, args.workdir, args.set)))
        else:
            print(json.dumps(child(args.child, args.sim_s, args.workdir, args.set, args.render, args.tile_length_m)))
        return

    opts = {"mapper_only": args.mapper_only, "render": args.render, "tile_m": args.tile_length_m, "extra": args.set}
    if not args.no_warmup:
        run_size(min(args.sizes_km), 10.0, args.timeout_s, **opts)
    rows = [run_size(km, args.sim_s, args.timeout_s, **opts) for km in args.sizes_km]
    if args.long_km > 0:
        rows.append(run_size(args.long_km, args.long_sim_s, args.timeout_s, **opts))
    base = next((r for r in rows if "error" not in r), None)
    print(
        f"{'route':>8} {'nodes':>7} {'sim s':>6} {'build s':>8} {'CPU ms/sim s':>13} {'ratio':>6} "
        f"{'vehicle %':>9} {'mapper %':>8} {'p50 ms':>7} {'p95 ms':>7} {'RSS build MB':>12} {'peak RSS MB':>11} "
        f"{'tiles':>5} {'ms/tile':>7} {'CPU ms/tile':>11} {'cell m':>6}"
    )
    for r in rows:
        if "error" in r:
            print(f"{r['length_km']:>6g}km  {r['error']}")
            continue
        r["cpu_ratio_to_smallest"] = r["cpu_ms_per_sim_s"] / base["cpu_ms_per_sim_s"]
        print(
            f"{r['length_km']:>6g}km {r['mapper_nodes']:>7d} {r['sim_s']:>6.0f} {r['build_cpu_s']:>8.1f} "
            f"{r['cpu_ms_per_sim_s']:>13.2f} {r['cpu_ratio_to_smallest']:>6.2f} {100 * r['vehicle_physics_share']:>8.1f}% "
            f"{100 * r['mapper_share']:>7.1f}% "
            f"{r['mapper_p50_ms']:>7.2f} {r['mapper_p95_ms']:>7.2f} {r['peak_rss_after_build_mb']:>12.0f} "
            f"{r['peak_rss_mb']:>11.0f} {r.get('tile_rebuilds', 0):>5d} "
            f"{(r.get('tile_rebuild_ms_mean') or 0.0):>7.0f} {(r.get('tile_rebuild_cpu_ms_mean') or 0.0):>11.0f} "
            f"{r.get('terrain_cell_m', float('nan')):>6.2f}"
        )
    print(
        f"goals: CPU/sim s at 10 km <= 1.5x of {base['length_km'] if base else '?'} km; peak RSS 10 km <= 1500 MB, "
        "100 km <= 4000 MB; mapper p95 at 10 km <= 5 ms"
    )
    if args.json:
        from auvsim.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
