"""Mapper update latency with cable-tracker factors at 10 Hz on path 3, against the camera-only mission in the same run.

Each mission runs whole (improved planner, oracle camera); the mapper's own timer (`mapper.last_info.total_s`)
is read after every camera frame, so each sample covers the ISAM2 update with that frame's tracker records
(10 per frame at 10 Hz) and the camera's points. Goal (issue 17): p95 <= 10 ms with the tracker.
Usage: python experiments/bench/bench_tracker.py [--seconds 1200] [--rate-hz 10] [--set SECTION.KEY=VALUE ...] [--json]
(--set applies to both missions, e.g. mapper.nav_bias_states=heading.)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from auvsim.config import load_config
from auvsim.mission import Mission


def mapper_latencies(sets: list[str], seconds: float) -> dict:
    cfg = load_config(None, ["route.path=3", "planner.kind=improved", f"run.time_limit_s={seconds}", *sets])
    m = Mission(cfg)
    lat_ms, records = [], 0
    t0 = time.process_time()
    while not m.done:
        m.step()
        lat_ms.append(1e3 * m.mapper.last_info.total_s)
    cpu_s = time.process_time() - t0
    if m.tracker_rig is not None:
        records = m.tracker_rig.log.n_records
    a = np.array(lat_ms)
    return {
        "frames": len(a),
        "tracker_records": records,
        "p50_ms": float(np.percentile(a, 50)),
        "p95_ms": float(np.percentile(a, 95)),
        "max_ms": float(a.max()),
        "mission_cpu_s": cpu_s,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1200.0, help="simulated seconds per mission")
    ap.add_argument("--rate-hz", type=float, default=10.0, help="tracker record rate")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="for both missions")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    base = mapper_latencies(["scene.clutter=none", *a.set], a.seconds)
    trk = mapper_latencies(
        ["scene.clutter=typical", "tracker.use=both", f"tracker.rate_hz={a.rate_hz}", *a.set], a.seconds
    )
    out = {
        "camera_only": base,
        "camera_and_tracker": trk,
        "p95_ratio_tracker_vs_camera": trk["p95_ms"] / base["p95_ms"],
        "goal_p95_ms": 10.0,
        "goal_met": trk["p95_ms"] <= 10.0,
    }
    if a.json:
        print(json.dumps(out, indent=2))
        return
    for name, r in (("camera only", base), (f"camera + tracker {a.rate_hz:g} Hz", trk)):
        print(
            f"{name:24s} frames {r['frames']:5d}  records {r['tracker_records']:6d}  mapper update "
            f"p50 {r['p50_ms']:.2f} ms  p95 {r['p95_ms']:.2f} ms  max {r['max_ms']:.1f} ms  mission CPU {r['mission_cpu_s']:.1f} s"
        )
    print(
        f"p95 with tracker / camera only (same run): {out['p95_ratio_tracker_vs_camera']:.2f}x; "
        f"goal p95 <= 10 ms: {'met' if out['goal_met'] else 'not met'}"
    )


if __name__ == "__main__":
    main()
