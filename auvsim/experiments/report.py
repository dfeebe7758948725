"""Reports: summary CSV, Table III in the paper's layout beside the paper's numbers, and figures."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auvsim.experiments.grid import LEVELS, PATHS
from auvsim.experiments.store import ResultStore, atomic_write_text

# The paper's Table III: observation efficiency mean and std (%) by displacement level, paths 1-5.
PAPER_TABLE3: dict[str, tuple[tuple[float, float], ...]] = {
    "low": ((90.2, 4.6), (82.24, 11.0), (82.64, 3.4), (75.72, 1.9), (67.47, 2.5)),
    "medium": ((79.77, 8.3), (87.17, 5.9), (78.73, 4.0), (69.62, 2.0), (70.44, 2.0)),
    "high": ((82.12, 5.8), (78.89, 9.3), (76.97, 8.7), (72.86, 1.9), (67.42, 3.4)),
}

GRID_LABELS = ("path", "level", "trial")
RESULT_COLUMNS = (
    "observation_efficiency",
    "return_pass_efficiency",
    "time_to_first_detection_s",
    "distance_m",
    "n_observations",
    "mission_time_s",
    "wall_time_s",
    "end_status",
)
METRIC_TITLES = {
    "observation_efficiency": "observation efficiency",
    "return_pass_efficiency": "observation efficiency with the return pass",
}


def paper_cell(level: str, path: int) -> tuple[float, float]:
    return PAPER_TABLE3[level][path - 1]


@dataclass
class CellStat:
    """Mean and sample std (ddof 1) of a metric in percent over the trials of one cell."""

    mean_pct: float
    std_pct: float
    n: int
    n_failed: int


Variant = tuple[tuple[str, Any], ...]


def variant_of(labels: dict[str, Any]) -> Variant:
    """The labels that are not Table III's axes (case, swept values): one table per variant."""
    return tuple(sorted((k, v) for k, v in labels.items() if k not in GRID_LABELS))


def variant_name(variant: Variant) -> str:
    return ", ".join(f"{k} = {v}" for k, v in variant) or "all runs"


def load_records(out: str | Path) -> list[dict[str, Any]]:
    return ResultStore(out).records()


def cell_stats(records: list[dict[str, Any]], metric: str = "observation_efficiency") -> dict[Variant, dict]:
    """{variant: {(level, path): CellStat}} over ok runs that report `metric` (a 0..1 fraction)."""
    values: dict[Variant, dict[tuple[str, int], list[float]]] = {}
    failed: dict[Variant, dict[tuple[str, int], int]] = {}
    for rec in records:
        lab = rec.get("labels", {})
        if "path" not in lab or "level" not in lab:
            continue
        var, cell = variant_of(lab), (lab["level"], int(lab["path"]))
        res = rec.get("results") or {}
        if rec.get("status") == "ok" and isinstance(res.get(metric), (int, float)):
            values.setdefault(var, {}).setdefault(cell, []).append(100.0 * float(res[metric]))
        elif rec.get("status") != "ok":
            failed.setdefault(var, {})[cell] = failed.get(var, {}).get(cell, 0) + 1
    out: dict[Variant, dict] = {}
    for var in sorted(set(values) | set(failed), key=repr):
        cells = {}
        for cell in set(values.get(var, {})) | set(failed.get(var, {})):
            v = values.get(var, {}).get(cell, [])
            n = len(v)
            mean = sum(v) / n if n else math.nan
            std = math.sqrt(sum((x - mean) ** 2 for x in v) / (n - 1)) if n > 1 else 0.0 if n else math.nan
            cells[cell] = CellStat(mean, std, n, failed.get(var, {}).get(cell, 0))
        out[var] = cells
    return out


def _fmt_cell(stat: CellStat | None, paper: tuple[float, float] | None) -> str:
    if stat is None or stat.n == 0:
        txt = "—" if stat is None else f"failed x{stat.n_failed}"
        return txt + (f" · paper {paper[0]:.2f} ± {paper[1]:.1f}" if paper else "")
    s = f"{stat.mean_pct:.2f} ± {stat.std_pct:.1f}"
    if paper:
        d = stat.mean_pct - paper[0]
        s += f" · paper {paper[0]:.2f} ± {paper[1]:.1f} · **{d:+.2f}**"
    if stat.n_failed:
        s += f" ({stat.n_failed} failed)"
    return s


def table3_markdown(
    cells: dict[tuple[str, int], CellStat], title: str, compare_paper: bool = True
) -> tuple[str, dict[str, Any]]:
    """One Markdown table in Table III's layout; each cell: ours mean ± std · paper · difference."""
    paths = sorted({p for _, p in cells}) or list(PATHS)
    levels = [lv for lv in LEVELS if any(c[0] == lv for c in cells)]
    lines = [f"#### {title}", ""]
    head = "ours ± std · paper ± std · **ours − paper**" if compare_paper else "ours ± std"
    lines.append(f"Observation efficiency (%), cells: {head}; trials per cell: n.")
    lines.append("")
    lines.append("| displacement | " + " | ".join(f"path {p}" for p in paths) + " |")
    lines.append("|---|" + "---|" * len(paths))
    n_at, n_cells, worst = 0, 0, math.inf
    for lv in levels:
        row = []
        for p in paths:
            st = cells.get((lv, p))
            paper = paper_cell(lv, p) if compare_paper else None
            row.append(_fmt_cell(st, paper))
            if st is not None and st.n:
                n_cells += 1
                worst = min(worst, st.mean_pct)
                n_at += int(paper is not None and st.mean_pct >= paper[0])
        lines.append(f"| {lv.capitalize()} | " + " | ".join(row) + " |")
    ns = sorted({st.n for st in cells.values()})
    stats = {"cells": n_cells, "worst_cell_pct": None if worst == math.inf else round(worst, 2)}
    lines.append("")
    note = f"n = {', '.join(map(str, ns))} per cell; worst cell {stats['worst_cell_pct']} %"
    if compare_paper:
        stats["cells_at_or_above_paper"] = n_at
        note += f"; cells at or above the paper: {n_at} / {n_cells}"
    lines.append(note + ".")
    lines.append("")
    return "\n".join(lines), stats


def summary_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat row per run: key, status, labels, the main results and the error."""
    label_keys: list[str] = [k for k in GRID_LABELS if any(k in r.get("labels", {}) for r in records)]
    for rec in records:
        for k in rec.get("labels", {}):
            if k not in label_keys:
                label_keys.append(k)
    rows = []
    for rec in sorted(records, key=_record_order):
        res = rec.get("results") or {}
        row: dict[str, Any] = {"key": rec["key"], "status": rec.get("status")}
        for k in label_keys:
            row[k] = rec.get("labels", {}).get(k)
        for k in RESULT_COLUMNS:
            row[k] = res.get(k)
        row["run_wall_time_s"] = rec.get("wall_time_s")
        row["error"] = rec.get("error")
        rows.append(row)
    return rows


def _record_order(rec: dict[str, Any]) -> tuple:
    lab = rec.get("labels", {})
    lv = LEVELS.index(lab["level"]) if lab.get("level") in LEVELS else -1
    return (repr(variant_of(lab)), lv, lab.get("path", 0), lab.get("trial", 0), rec["key"])


def write_summary_csv(records: list[dict[str, Any]], path: str | Path) -> Path:
    rows = summary_rows(records)
    import io

    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return atomic_write_text(Path(path), buf.getvalue())


def plot_efficiency(stats: dict[Variant, dict], png: str | Path, metric_title: str = "observation efficiency") -> Path:
    """Efficiency by path with std error bars, one panel per displacement level, against the paper."""
    from auvsim.plots import _pyplot

    plt = _pyplot()
    fig, axes = plt.subplots(1, len(LEVELS), figsize=(12, 3.8), sharey=True, constrained_layout=True)
    variants = list(stats)
    width = 0.7 / (len(variants) + 1)
    for ax, lv in zip(axes, LEVELS, strict=True):
        px = [p for p in PATHS]
        pm = [paper_cell(lv, p) for p in px]
        ax.errorbar(
            [p - 0.35 + width / 2 for p in px],
            [m for m, _ in pm],
            yerr=[s for _, s in pm],
            fmt="s",
            color="k",
            capsize=3,
            label="paper Table III",
        )
        for i, var in enumerate(variants):
            cells = stats[var]
            ps = [p for p in PATHS if (lv, p) in cells and cells[(lv, p)].n]
            ax.errorbar(
                [p - 0.35 + width * (i + 1.5) for p in ps],
                [cells[(lv, p)].mean_pct for p in ps],
                yerr=[cells[(lv, p)].std_pct for p in ps],
                fmt="o",
                capsize=3,
                label=variant_name(var) if var else "this run",
            )
        ax.set_title(f"{lv} displacement", fontsize=10)
        ax.set_xticks(list(PATHS))
        ax.set_xlabel("path")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"{metric_title} (%)")
    axes[0].set_ylim(0, 105)
    axes[-1].legend(loc="lower left", fontsize=7)
    out = Path(png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _timing(records: list[dict[str, Any]]) -> dict[str, Any]:
    walls = [r["wall_time_s"] for r in records if r.get("status") == "ok" and r.get("wall_time_s") is not None]
    return {
        "runs_ok": len(walls),
        "runs_failed": sum(1 for r in records if r.get("status") != "ok"),
        "run_wall_time_mean_s": round(sum(walls) / len(walls), 3) if walls else None,
        "run_wall_time_sum_s": round(sum(walls), 3),
    }


def build_report(out: str | Path, figures: bool = True) -> dict[str, Any]:
    """Write `<out>/report/`: summary.csv, tables.md, efficiency figure(s) and the routes figure."""
    out = Path(out)
    store = ResultStore(out)
    records = store.records()
    rep_dir = out / "report"
    rep_dir.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {"summary_csv": str(write_summary_csv(records, rep_dir / "summary.csv"))}
    manifest = store.read_manifest() or {}
    parts = [f"# {manifest.get('name', out.name)}", ""]
    if manifest.get("command"):
        parts += ["Produced by:", "", "```", manifest["command"], "```", ""]
    timing = _timing(records)
    parts.append(
        f"Runs: {timing['runs_ok']} ok, {timing['runs_failed']} failed; mean wall time per run "
        f"{timing['run_wall_time_mean_s']} s (sum {timing['run_wall_time_sum_s']} s)."
    )
    if manifest.get("sweep_wall_time_s") is not None:
        parts.append(
            f"Last sweep invocation: {manifest['sweep_wall_time_s']} s wall time ({manifest.get('executor')})."
        )
    parts.append("")
    tables: list[dict[str, Any]] = []
    for metric in ("observation_efficiency", "return_pass_efficiency"):
        stats = cell_stats(records, metric)
        stats = (
            {v: c for v, c in stats.items() if any(s.n for s in c.values())}
            if metric != "observation_efficiency"
            else stats
        )
        if not stats:
            continue
        parts += [f"## {METRIC_TITLES[metric].capitalize()}", ""]
        for var, cells in stats.items():
            md, st = table3_markdown(cells, f"{METRIC_TITLES[metric]}: {variant_name(var)}")
            parts.append(md)
            tables.append({"metric": metric, "variant": dict(var), **st, "cells": _cells_json(cells)})
        if figures:
            suffix = "" if metric == "observation_efficiency" else "_return_pass"
            png = plot_efficiency(stats, rep_dir / f"efficiency{suffix}.png", METRIC_TITLES[metric])
            files[f"efficiency{suffix}_png"] = str(png)
            parts += [f"![{METRIC_TITLES[metric]}]({png.name})", ""]
    failures = [r for r in records if r.get("status") != "ok"]
    if failures:
        parts += ["## Failed runs", "", "| key | error |", "|---|---|"]
        parts += [f"| {r['key']} | {str(r.get('error', '')).splitlines()[0][:200]} |" for r in failures]
        parts.append("")
    if manifest.get("shape_error_slopes"):
        parts += [
            "## Measured prior shape error (robustness case `shape`)",
            "",
            "| path | std m | RMS slope | max slope |",
        ]
        parts.append("|---|---|---|---|")
        parts += [
            f"| {r['path']} | {r['shape_std_m']} | {r['slope_rms']} | {r['slope_max']} |"
            for r in manifest["shape_error_slopes"]
        ]
        parts.append("")
    if figures and records:
        cfg = records[0].get("config") or {}
        route = cfg.get("route", {})
        if not route.get("file"):
            from auvsim.plots import plot_routes

            png = plot_routes(
                rep_dir / "routes.png", seed=route.get("seed", 0), bend_radius_m=route.get("bend_radius_m", 1.5)
            )
            files["routes_png"] = str(png)
            parts += ["## The five reference routes", "", f"![routes]({png.name})", ""]
    env = manifest.get("environment")
    if env:
        pk = ", ".join(f"{k} {v}" for k, v in env.get("packages", {}).items() if v)
        parts += [
            "## Environment",
            "",
            f"Python {env.get('python')} on {env.get('platform')}, {env.get('cpus')} CPUs; {pk}; git {env.get('git_commit')}.",
            "",
        ]
    text = "\n".join(parts)
    files["tables_md"] = str(atomic_write_text(rep_dir / "tables.md", text))
    return {"files": files, "tables": tables, "timing": timing, "markdown": text}


def _cells_json(cells: dict[tuple[str, int], CellStat]) -> list[dict[str, Any]]:
    rows = []
    for (lv, p), st in sorted(cells.items(), key=lambda kv: (LEVELS.index(kv[0][0]), kv[0][1])):
        pm, ps = paper_cell(lv, p)
        rows.append(
            {
                "level": lv,
                "path": p,
                "mean_pct": None if st.n == 0 else round(st.mean_pct, 3),
                "std_pct": None if st.n == 0 else round(st.std_pct, 3),
                "n": st.n,
                "n_failed": st.n_failed,
                "paper_mean_pct": pm,
                "paper_std_pct": ps,
                "diff_pct": None if st.n == 0 else round(st.mean_pct - pm, 3),
            }
        )
    return rows
