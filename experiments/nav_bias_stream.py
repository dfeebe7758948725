"""Cable-aided navigation on long routes, mapper alone: dead reckoning vs the graph's corrected vehicle position.

A kinematic AUV tracks the whole meander route of `experiments/bench/bench_scaling.py` (deep water: 775 m,
U = 77.5 m, the paper's prior displaced `high`) with dead reckoning corrupted as `auvsim.vehicle.navigation`
corrupts it: a constant AHRS heading bias and DVL scale error drawn per seed from the vehicle model's
split of the drift (`DriftModel`, models/auv.json), i.e. the track rotated and scaled about the start
(`auvsim.testing.synthetic.tracking_stream(heading_bias_rad=...)`). The improved planner's mapper runs
with `mapper.nav_bias_states` off (its drift-rate variable), heading and heading_dvl, on the same
stream; per run: the end and RMS horizontal error of dead reckoning and of `CableMapper.vehicle_position_enu`,
the true and estimated biases and the mapper update p50 / p95 (CPU time; a loaded machine inflates it).
No search legs (the stream tracks the cable): the mission grid `experiments/grids/nav_bias.toml` has them.

What would make it fail: a bias estimate that does not follow the drawn bias, or a corrected position no
better than dead reckoning where the route is long enough for the bias to outgrow the prior's rotation.

Usage: python experiments/nav_bias_stream.py [--lengths-km 0.3 10] [--seeds 0 1 2] [--out DIR] [--json]
Rows are written one file per run under DIR/rows/ (reruns resume); DIR/summary.md and summary.json at the end.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from auvsim.atomic import atomic_write_text
from auvsim.config import load_config
from auvsim.mapping import CableMapper
from auvsim.routes import make_prior, route_from_config
from auvsim.testing.synthetic import tracking_stream
from auvsim.vehicle import DriftModel, VehicleParams

sys.path.insert(0, str(Path(__file__).resolve().parent / "bench"))
from bench_scaling import meander_sets

MODES = ("off", "heading", "heading_dvl", "heading_pinned")
# mode -> mapper settings; heading_pinned: the bias states over the paper's pinned prior registration (no along
# shift or rotation variable for the prior), the model the rigid registration replaced
MODE_SETS = {
    "off": ["mapper.nav_bias_states=off"],
    "heading": ["mapper.nav_bias_states=heading"],
    "heading_dvl": ["mapper.nav_bias_states=heading_dvl"],
    "heading_pinned": ["mapper.nav_bias_states=heading", "mapper.prior_registration=pinned"],
}
REPO = Path(__file__).resolve().parents[1]


def run_one(length_km: float, seed: int, mode: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="nav_bias_") as tmp:
        cfg = load_config(None, [*meander_sets(Path(tmp), length_km), f"run.seed={seed}", *MODE_SETS[mode]])
        route = route_from_config(cfg.route)
    prior = make_prior(route, cfg.displacement, seed=seed)
    share = VehicleParams.load(REPO / cfg.vehicle.model).sensors.heading_share_of_drift
    drift = DriftModel.from_drift(cfg.vehicle.nav_drift_frac, share)
    rng = np.random.default_rng([seed, 0xB1A5])
    b_true = float(rng.normal(0.0, drift.heading_bias_sigma_rad))
    s_true = float(rng.normal(0.0, drift.scale_sigma))
    stream = tracking_stream(
        route,
        rng,
        speed_mps=cfg.vehicle.speed_mps,
        drift_frac=cfg.vehicle.nav_drift_frac,
        initial_sigma_m=cfg.vehicle.start_sigma_m,
        heading_bias_rad=b_true,
        scale_error=s_true,
    )
    mapper = CableMapper(prior, cfg.mapper)
    cpu_ms, dr2, fx2 = [], [], []
    for fr in stream:
        if fr.observation is not None:
            mapper.add_observation(fr.observation, fr.nav)
        t = time.process_time()
        mapper.update(fr.nav)
        cpu_ms.append(1e3 * (time.process_time() - t))
        truth = fr.nav.position_enu_m[:2] - fr.nav_error_enu_m
        dr2.append(float(np.sum(fr.nav_error_enu_m**2)))
        fx2.append(float(np.sum((mapper.vehicle_position_enu(fr.nav) - truth) ** 2)))
    beta, sigma = mapper.nav_bias
    u = np.array(cpu_ms)
    return {
        "length_km": length_km,
        "seed": seed,
        "mode": mode,
        "frames": len(stream),
        "distance_m": float(stream[-1].nav.distance_travelled_m),
        "nav_error_end_m": float(np.sqrt(dr2[-1])),
        "nav_error_rms_m": float(np.sqrt(np.mean(dr2))),
        "nav_error_mapper_end_m": float(np.sqrt(fx2[-1])),
        "nav_error_mapper_rms_m": float(np.sqrt(np.mean(fx2))),
        "heading_bias_rad": b_true,
        "heading_bias_est_rad": float(beta[0]),
        "heading_bias_sigma_rad": float(sigma[0]),
        "dvl_scale_error": s_true,
        "dvl_scale_error_est": float(beta[1]),
        "dvl_scale_error_sigma": float(sigma[1]),
        "mapper_p50_ms": float(np.percentile(u, 50)),
        "mapper_p95_ms": float(np.percentile(u, 95)),
    }


def summary_markdown(rows: list[dict]) -> str:
    lines = [
        "| route | seed | mode | DR end m | DR RMS m | mapper end m | mapper RMS m | b true mrad | b est mrad "
        "(1-sigma) | s true % | s est % | update p95 ms |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["length_km"], r["seed"], MODES.index(r["mode"]))):
        lines.append(
            f"| {r['length_km']:g} km | {r['seed']} | {r['mode']} | {r['nav_error_end_m']:.2f} | "
            f"{r['nav_error_rms_m']:.2f} | {r['nav_error_mapper_end_m']:.2f} | {r['nav_error_mapper_rms_m']:.2f} | "
            f"{1e3 * r['heading_bias_rad']:+.2f} | {1e3 * r['heading_bias_est_rad']:+.2f} "
            f"({1e3 * r['heading_bias_sigma_rad']:.2f}) | {100 * r['dvl_scale_error']:+.3f} | "
            f"{100 * r['dvl_scale_error_est']:+.3f} | {r['mapper_p95_ms']:.2f} |"
        )
    lines += [
        "",
        "Heading-bias calibration per route and mode (|b est - b| / sigma over seeds; calibrated: ~0.95 within 2):",
        "",
    ]
    lines += ["| route | mode | runs | within 1 sigma | within 2 sigma | mean abs z |", "|---|---|---|---|---|---|"]
    for km in sorted({r["length_km"] for r in rows}):
        for mode in MODES:
            rs = [r for r in rows if r["length_km"] == km and r["mode"] == mode and r["heading_bias_sigma_rad"] > 0]
            if not rs or mode == "off":
                continue
            z = np.array(
                [abs(r["heading_bias_est_rad"] - r["heading_bias_rad"]) / r["heading_bias_sigma_rad"] for r in rs]
            )
            lines.append(
                f"| {km:g} km | {mode} | {len(z)} | {np.mean(z <= 1):.2f} | {np.mean(z <= 2):.2f} | {z.mean():.2f} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lengths-km", type=float, nargs="+", default=[0.3, 10.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES[:3]))
    ap.add_argument("--out", type=Path, default=REPO / "experiments/results/nav-bias/stream")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    args = ap.parse_args()
    rows_dir = args.out / "rows"
    rows_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for km in args.lengths_km:
        for seed in args.seeds:
            for mode in args.modes:
                f = rows_dir / f"{km:g}km-s{seed}-{mode}.json"
                if f.is_file():
                    rows.append(json.loads(f.read_text()))
                    continue
                row = run_one(km, seed, mode)
                atomic_write_text(f, json.dumps(row, indent=1))
                rows.append(row)
                print(f"done {f.name}", file=sys.stderr)
    all_rows = [json.loads(p.read_text()) for p in sorted(rows_dir.glob("*.json"))]
    atomic_write_text(args.out / "summary.json", json.dumps(all_rows, indent=1))
    atomic_write_text(args.out / "summary.md", summary_markdown(all_rows))
    print(json.dumps(rows, indent=1) if args.json else summary_markdown(rows))


if __name__ == "__main__":
    main()
