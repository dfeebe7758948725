"""Experiment machinery: 75 Table III runs of a trivial mission (overhead), or the real oracle sweep (wall time).

Usage:
  python experiments/bench/bench_experiments.py                  # machinery overhead with a fake mission
  python experiments/bench/bench_experiments.py --table3-oracle [--trials 5] [--workers 1,2] [--run-fn FN]
The second form runs the real oracle Table III sweep (paths 1-5 x 3 displacements x trials) once per worker
count and prints each wall time and the speed-up of the largest worker count
over the smallest (issue 14 goal: the 75-run sweep <= 60 s wall with 2 workers on a quiet machine).
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

from auvsim.config import Config
from auvsim.experiments import run_sweep, table3_grid
from auvsim.experiments.store import ResultStore

FAKE = "test_experiments_fakes:fake_mission"


def machinery() -> None:
    specs = table3_grid(Config(), trials=5)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run_sweep(specs, Path(d) / "serial", run_fn=FAKE, workers=0, progress=False)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(specs, Path(d) / "pool", run_fn=FAKE, workers=2, progress=False)
        pool = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = run_sweep(specs, Path(d) / "pool", run_fn=FAKE, workers=2, progress=False)
        resume = time.perf_counter() - t0
    print(f"in-process: 75 runs {serial:.2f} s ({1000 * serial / 75:.1f} ms per run, baseline)")
    print(
        f"local pool (2 workers, incl. start): {pool:.2f} s ({1000 * pool / 75:.1f} ms per run), ratio {pool / serial:.2f}"
    )
    print(f"resume with all {s.skipped} done: {resume:.2f} s, ratio {resume / serial:.2f}")


def where_time_went(records: list[dict], wall_s: float, workers: int) -> str:
    """The runs' own wall time against the pool's: what start-up, hand-over and the idle tail cost."""
    per_run = sorted(r["wall_time_s"] for r in records if r.get("wall_time_s") is not None)
    if not per_run or workers < 1:
        return "no run records"
    busy = sum(per_run)
    by_pid: dict[int, float] = {}
    for r in records:
        by_pid[r.get("pid", 0)] = by_pid.get(r.get("pid", 0), 0.0) + (r.get("wall_time_s") or 0.0)
    spread = max(by_pid.values()) - min(by_pid.values()) if len(by_pid) > 1 else 0.0
    return (
        f"runs' own wall {busy:.1f} s = {100 * busy / (workers * wall_s):.0f} % of {workers} x wall "
        f"(the rest: pool start, hand-over, idle tail; a worker's imports fall in its first run); per run median "
        f"{per_run[len(per_run) // 2]:.2f} s, longest {per_run[-1]:.2f} s; busiest - idlest worker {spread:.1f} s"
    )


def table3_oracle(trials: int, workers: list[int], run_fn: str, planner: str) -> None:
    specs = table3_grid(Config(), trials=trials, detector="oracle", planner=planner)
    walls = {}
    with tempfile.TemporaryDirectory() as d:
        for w in workers:
            t0 = time.perf_counter()
            summary = run_sweep(specs, Path(d) / f"w{w}", run_fn=run_fn, workers=w, progress=False)
            walls[w] = time.perf_counter() - t0
            print(
                f"{len(specs)} oracle runs ({planner} planner), {w} worker(s): {walls[w]:.1f} s wall "
                f"({walls[w] / len(specs):.2f} s wall per run); failed {getattr(summary, 'failed', '?')}"
            )
            print("  " + where_time_went(ResultStore(Path(d) / f"w{w}").records(), walls[w], w))
    lo, hi = min(workers), max(workers)
    if lo != hi:
        print(f"speed-up {hi} over {lo} worker(s): {walls[lo] / walls[hi]:.2f}x")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--table3-oracle", action="store_true", help="run the real oracle Table III sweep")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts, one sweep each")
    ap.add_argument("--planner", default="paper", choices=("paper", "improved"))
    ap.add_argument(
        "--run-fn", default="auvsim.mission:run_mission", help="module:function run per spec (the CLI's default)"
    )
    args = ap.parse_args()
    if args.table3_oracle:
        table3_oracle(args.trials, [int(w) for w in args.workers.split(",")], args.run_fn, args.planner)
    else:
        machinery()
