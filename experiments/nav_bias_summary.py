"""Navigation error with and without the joint vehicle-and-cable estimate, from a sweep of experiments/grids/nav_bias.toml.

Groups the runs by planner, mapper.nav_bias_states and displacement level and writes mean +- std over trials of
the end and RMS horizontal navigation error of dead reckoning and of the mapper's corrected position
(`CableMapper.vehicle_position_enu`), its cable-normal end component, the heading-bias estimate's error and
the observation efficiency, plus the heading-bias calibration: the fraction of runs whose estimate lies within
2 (and 1) reported sigmas of the truth (a calibrated sigma gives ~0.95 and ~0.68; the group's mean |z| too).
Usage: python experiments/nav_bias_summary.py DIR [--json]   (DIR: the sweep's out folder; writes DIR/summary.md, .json)
"""

from __future__ import annotations

import argparse
import json
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np

from auvsim.atomic import atomic_write_text

COLUMNS = (
    ("nav_error_end_m", "DR end m"),
    ("nav_error_mapper_end_m", "mapper end m"),
    ("nav_error_normal_end_m", "DR normal end m"),
    ("nav_error_mapper_normal_end_m", "mapper normal end m"),
    ("nav_error_rms_m", "DR RMS m"),
    ("nav_error_mapper_rms_m", "mapper RMS m"),
    ("heading_bias_error_mrad", "|b est - b| mrad"),
    ("observation_efficiency", "efficiency"),
)


def load_runs(out: Path) -> list[dict]:
    rows = []
    for res_file in sorted(out.glob("runs/*/results.json")):
        cfg = tomllib.loads((res_file.parent / "config.toml").read_text())
        r = json.loads(res_file.read_text())
        if "nav_error_end_m" not in r:
            continue
        r["heading_bias_error_mrad"] = 1e3 * abs(r["nav_heading_bias_est_rad"] - r["nav_heading_bias_rad"])
        r["heading_bias_z"] = heading_bias_z(r)
        r["group"] = (cfg["planner"]["kind"], cfg["mapper"]["nav_bias_states"], cfg["displacement"]["level"])
        rows.append(r)
    return rows


def heading_bias_z(r: dict) -> float | None:
    """|estimate - truth| of the heading bias in reported sigmas (None without a sigma)."""
    sig = r.get("nav_heading_bias_sigma_rad")
    if not sig or sig <= 0:
        return None
    return abs(r["nav_heading_bias_est_rad"] - r["nav_heading_bias_rad"]) / sig


def calibration(zs: list[float | None]) -> dict | None:
    """Fractions of |z| within 1 and 2 and the mean |z| over the runs that report a sigma."""
    z = np.array([v for v in zs if v is not None], float)
    if not len(z):
        return None
    return {
        "within_1_sigma": float(np.mean(z <= 1.0)),
        "within_2_sigma": float(np.mean(z <= 2.0)),
        "mean_abs_z": float(z.mean()),
    }


def summarise(rows: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[r["group"]].append(r)
    out = []
    for (planner, mode, level), rs in sorted(groups.items()):
        row = {"planner": planner, "nav_bias_states": mode, "level": level, "n": len(rs)}
        for key, _ in COLUMNS:
            v = np.array([r[key] for r in rs if r.get(key) is not None], float)
            row[key] = [float(v.mean()), float(v.std())] if len(v) else None
        row["calibration"] = calibration([r.get("heading_bias_z") for r in rs])
        out.append(row)
    return out


def markdown(summary: list[dict]) -> str:
    head = "| planner | nav_bias_states | level | n | " + " | ".join(t for _, t in COLUMNS)
    head += " | within 1 / 2 sigma | mean abs z |"
    lines = [head, "|" + "---|" * (6 + len(COLUMNS))]
    for s in summary:
        cells = [f"{s[k][0]:.2f} ± {s[k][1]:.2f}" if s[k] is not None else "-" for k, _ in COLUMNS]
        cal = s.get("calibration")
        cells += (
            [f"{cal['within_1_sigma']:.2f} / {cal['within_2_sigma']:.2f}", f"{cal['mean_abs_z']:.2f}"]
            if cal
            else ["-", "-"]
        )
        lines.append(
            f"| {s['planner']} | {s['nav_bias_states']} | {s['level']} | {s['n']} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", type=Path)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    summary = summarise(load_runs(args.dir))
    atomic_write_text(args.dir / "summary.json", json.dumps(summary, indent=1))
    atomic_write_text(args.dir / "summary.md", markdown(summary))
    print(json.dumps(summary, indent=1) if args.json else markdown(summary))


if __name__ == "__main__":
    main()
