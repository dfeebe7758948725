"""Reports: summary CSV, Table III in the paper's layout beside the paper's numbers, and figures."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auvsim.experiments.grid import LEVELS, PATHS
from auvsim.experiments.store import ResultStore, atomic_write_json, atomic_write_text

# The paper's Table III ("Average observation efficiency (+- std. dev.) after the initial observation in five
# cable inspection simulations of the five prior paths at low, medium, and high cable displacement"):
# observation efficiency mean and std (%) by displacement level, paths 1-5; each cell is 5 trials
# ("Each test configuration is simulated five times", Sec. III).
PAPER_N_TRIALS = 5
PAPER_TABLE3_SOURCE = (
    "Table III of 'Subsea Cable Search and Path Estimation using Graph SLAM for AUV-based Inspection' "
    f"(mean +- std of eq. 3 over {PAPER_N_TRIALS} simulations per cell)"
)
PAPER_TABLE3: dict[str, tuple[tuple[float, float], ...]] = {
    "low": ((90.2, 4.6), (82.24, 11.0), (82.64, 3.4), (75.72, 1.9), (67.47, 2.5)),
    "medium": ((79.77, 8.3), (87.17, 5.9), (78.73, 4.0), (69.62, 2.0), (70.44, 2.0)),
    "high": ((82.12, 5.8), (78.89, 9.3), (76.97, 8.7), (72.86, 1.9), (67.42, 3.4)),
}

GRID_LABELS = ("path", "level", "trial")
RESULT_COLUMNS = (
    "observation_efficiency",
    "return_pass_efficiency",
    "coverage_exposed",
    "return_pass_coverage_exposed",
    "detected_coverage_exposed",
    "detected_efficiency",
    "efficiency_all_cable_frac",
    "efficiency_from_camera_find_frac",
    "first_detection_arc_frac",
    "time_to_first_detection_s",
    "distance_per_observed_m",
    "truth_in_band_frac",
    "truth_in_relative_band_frac",
    "truth_in_prior_band_frac",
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
# The metrics eq. (3) leaves out (definitions in auvsim/metrics.py): title, unit, scale from results.json.
EXTRA_METRICS: dict[str, tuple[str, str, float]] = {
    "efficiency_all_cable_frac": (
        "eq. (3) with all cable after the first find (buried too) as denominator",
        "%",
        100.0,
    ),
    "efficiency_from_camera_find_frac": (
        "eq. (3) counted from the camera's own first find (eq. 3: the first find by either sensor)",
        "%",
        100.0,
    ),
    "coverage_exposed": ("coverage of all exposed cable (footprint)", "%", 100.0),
    "detected_coverage_exposed": ("coverage of all exposed cable by detections", "%", 100.0),
    "return_pass_coverage_exposed": ("coverage of all exposed cable with the return pass", "%", 100.0),
    "first_detection_arc_frac": ("arc of the first detection, fraction of the route", "%", 100.0),
    "time_to_first_detection_s": ("time of the first detection", "s", 1.0),
    "distance_per_observed_m": ("distance travelled per metre of cable observed", "m/m", 1.0),
    "truth_in_band_frac": ("true cable inside the posterior (absolute) 3-sigma band at the end", "%", 100.0),
    "truth_in_relative_band_frac": (
        "true cable inside the planner's (vehicle-relative) 3-sigma bound at the end",
        "%",
        100.0,
    ),
    "truth_in_prior_band_frac": ("true cable inside the prior's 3-sigma band", "%", 100.0),
    "mission_time_s": ("mission time", "s", 1.0),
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


def cell_stats(
    records: list[dict[str, Any]], metric: str = "observation_efficiency", scale: float = 100.0
) -> dict[Variant, dict]:
    """{variant: {(level, path): CellStat}} over ok runs that report `metric`, times `scale` (100: % of a fraction)."""
    values: dict[Variant, dict[tuple[str, int], list[float]]] = {}
    failed: dict[Variant, dict[tuple[str, int], int]] = {}
    for rec in records:
        lab = rec.get("labels", {})
        if "path" not in lab or "level" not in lab:
            continue
        var, cell = variant_of(lab), (lab["level"], int(lab["path"]))
        res = rec.get("results") or {}
        if rec.get("status") == "ok" and isinstance(res.get(metric), (int, float)):
            values.setdefault(var, {}).setdefault(cell, []).append(scale * float(res[metric]))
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


def welch_test(
    mean_a: float, std_a: float, n_a: int, mean_b: float, std_b: float, n_b: int
) -> tuple[float | None, float | None]:
    """Welch's unequal-variance t-test from summary statistics: (t, two-sided p), None where undefined.

    Undefined with fewer than two trials on a side (no variance estimate) or with both standard
    deviations zero (no spread to test against).
    """
    from scipy.stats import ttest_ind_from_stats

    if n_a < 2 or n_b < 2 or (std_a <= 0 and std_b <= 0) or not (math.isfinite(mean_a) and math.isfinite(mean_b)):
        return None, None
    res = ttest_ind_from_stats(mean_a, std_a, n_a, mean_b, std_b, n_b, equal_var=False)
    return float(res.statistic), float(res.pvalue)


def paper_comparison_rows(cells: dict[tuple[str, int], CellStat]) -> list[dict[str, Any]]:
    """One row per Table III cell: paper mean +- sd (n = 5), ours mean +- sd (n), difference, Welch p, 2-sd flag.

    `within_2sd_of_paper`: |ours mean - paper mean| <= 2 x the paper's sd (the paper's spread, not ours,
    so the flag does not get easier to earn with noisier runs).
    """
    rows = []
    for lv in LEVELS:
        for p in PATHS:
            st = cells.get((lv, p))
            if st is None:
                continue
            pm, ps = paper_cell(lv, p)
            has = st.n > 0
            t, pval = welch_test(st.mean_pct, st.std_pct, st.n, pm, ps, PAPER_N_TRIALS) if has else (None, None)
            rows.append(
                {
                    "level": lv,
                    "path": p,
                    "paper_mean_pct": pm,
                    "paper_std_pct": ps,
                    "paper_n": PAPER_N_TRIALS,
                    "mean_pct": round(st.mean_pct, 3) if has else None,
                    "std_pct": round(st.std_pct, 3) if has else None,
                    "n": st.n,
                    "n_failed": st.n_failed,
                    "diff_pct": round(st.mean_pct - pm, 3) if has else None,
                    "welch_t": None if t is None else round(t, 4),
                    "welch_p": None if pval is None else float(f"{pval:.4g}"),
                    "within_2sd_of_paper": bool(has and abs(st.mean_pct - pm) <= 2.0 * ps),
                }
            )
    return rows


def paper_comparison_markdown(rows: list[dict[str, Any]], title: str) -> str:
    """Markdown table of `paper_comparison_rows` with a one-line count of the flagged cells."""
    lines = [
        f"#### {title}",
        "",
        f"Paper: {PAPER_TABLE3_SOURCE}. Ours: mean +- sample std (ddof 1) over n trials. p: Welch's t-test "
        "(scipy.stats.ttest_ind_from_stats, unequal variances, two-sided). Within 2 sd: |ours - paper| <= 2 x "
        "the paper's std.",
        "",
        "| displacement | path | paper % | ours % | n | ours − paper | Welch p | within 2 sd |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def f(v: Any, fmt: str) -> str:
        return "—" if v is None else format(v, fmt)

    for r in rows:
        ours = "—" if r["mean_pct"] is None else f"{r['mean_pct']:.2f} ± {r['std_pct']:.2f}"
        if r["n_failed"]:
            ours += f" ({r['n_failed']} failed)"
        lines.append(
            f"| {r['level'].capitalize()} | {r['path']} | {r['paper_mean_pct']:.2f} ± {r['paper_std_pct']:.1f} | "
            f"{ours} | {r['n']} | {f(r['diff_pct'], '+.2f')} | {f(r['welch_p'], '.3g')} | "
            f"{'yes' if r['within_2sd_of_paper'] else 'no'} |"
        )
    n_in = sum(r["within_2sd_of_paper"] for r in rows)
    n_cells = sum(1 for r in rows if r["mean_pct"] is not None)
    n_sig = sum(1 for r in rows if r["welch_p"] is not None and r["welch_p"] < 0.05)
    lines += [
        "",
        f"Cells within two of the paper's standard deviations of its mean: {n_in} / {n_cells}; "
        f"cells with Welch p < 0.05: {n_sig} / {n_cells}.",
        "",
    ]
    return "\n".join(lines)


def write_paper_comparison_csv(tables: list[dict[str, Any]], path: Path) -> Path:
    """All variants' comparison rows in one CSV (a `variant` column names the variant)."""
    import io

    buf = io.StringIO()
    rows = [{"variant": t["variant_name"], **r} for t in tables for r in t["rows"]]
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return atomic_write_text(path, buf.getvalue())


def plot_paper_comparison(tables: list[dict[str, Any]], png: str | Path) -> Path:
    """Ours against the paper per cell, both with std error bars; y = x and the 2-sd flags marked.

    A point on the diagonal matches the paper's mean; hollow markers are cells outside two of the
    paper's standard deviations. Axis ranges are the data's, so a wrong scale shows.
    """
    from auvsim.plots import _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 5.6), constrained_layout=True)
    lo, hi = 100.0, 0.0
    for i, t in enumerate(tables):
        rows = [r for r in t["rows"] if r["mean_pct"] is not None]
        if not rows:
            continue
        color = f"C{i % 10}"
        for r in rows:
            filled = r["within_2sd_of_paper"]
            ax.errorbar(
                r["paper_mean_pct"], r["mean_pct"], xerr=r["paper_std_pct"], yerr=r["std_pct"], fmt="o",
                color=color, mfc=color if filled else "white", capsize=2, lw=0.8,
            )  # fmt: skip
            ax.annotate(f"{r['level'][0].upper()}{r['path']}", (r["paper_mean_pct"], r["mean_pct"]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")  # fmt: skip
            lo = min(lo, r["paper_mean_pct"] - r["paper_std_pct"], r["mean_pct"] - r["std_pct"])
            hi = max(hi, r["paper_mean_pct"] + r["paper_std_pct"], r["mean_pct"] + r["std_pct"])
        ax.plot([], [], "o", color=color, label=t["variant_name"])
    lo, hi = max(0.0, lo - 3.0), min(105.0, hi + 3.0)
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="ours = paper")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("paper Table III observation efficiency (%)")
    ax.set_ylabel("ours (%)")
    ax.set_title("Table III per cell (L/M/H + path); hollow: outside 2 paper sd", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    out = Path(png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def extra_metric_markdown(cells: dict[tuple[str, int], CellStat], title: str, unit: str) -> str:
    """A metric without a paper value in Table III's layout: mean ± std (n) per cell."""
    paths = sorted({p for _, p in cells}) or list(PATHS)
    levels = [lv for lv in LEVELS if any(c[0] == lv for c in cells)]
    lines = [f"#### {title} ({unit})", "", "| displacement | " + " | ".join(f"path {p}" for p in paths) + " |"]
    lines.append("|---|" + "---|" * len(paths))
    for lv in levels:
        row = []
        for p in paths:
            st = cells.get((lv, p))
            row.append("—" if st is None or st.n == 0 else f"{st.mean_pct:.3g} ± {st.std_pct:.2g} ({st.n})")
        lines.append(f"| {lv.capitalize()} | " + " | ".join(row) + " |")
    vals = [st.mean_pct for st in cells.values() if st.n]
    if vals:
        lines += ["", f"Worst (lowest) cell mean: {min(vals):.3g} {unit}; best: {max(vals):.3g} {unit}."]
    lines.append("")
    return "\n".join(lines)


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
    comparisons: list[dict[str, Any]] = []
    for var, cells in cell_stats(records, "observation_efficiency").items():
        rows = paper_comparison_rows(cells)
        if rows:
            comparisons.append({"variant": dict(var), "variant_name": variant_name(var), "rows": rows})
    if comparisons:
        parts += ["## Table III side by side with the paper", ""]
        for c in comparisons:
            parts.append(paper_comparison_markdown(c["rows"], f"observation efficiency: {c['variant_name']}"))
        files["paper_comparison_md"] = str(
            atomic_write_text(
                rep_dir / "paper_comparison.md",
                "\n".join(paper_comparison_markdown(c["rows"], c["variant_name"]) for c in comparisons),
            )
        )
        files["paper_comparison_csv"] = str(write_paper_comparison_csv(comparisons, rep_dir / "paper_comparison.csv"))
        files["paper_comparison_json"] = str(
            atomic_write_json(rep_dir / "paper_comparison.json", {"source": PAPER_TABLE3_SOURCE, "tables": comparisons})
        )
        if figures:
            png = plot_paper_comparison(comparisons, rep_dir / "paper_comparison.png")
            files["paper_comparison_png"] = str(png)
            parts += [f"![ours against the paper]({png.name})", ""]
    extras: list[dict[str, Any]] = []
    for metric, (title, unit, scale) in EXTRA_METRICS.items():
        stats = {v: c for v, c in cell_stats(records, metric, scale).items() if any(st.n for st in c.values())}
        if not stats:
            continue
        if not extras:
            parts += ["## Metrics beyond eq. (3)", "", "Definitions: auvsim/metrics.py.", ""]
        for var, cells in stats.items():
            parts.append(extra_metric_markdown(cells, f"{title}: {variant_name(var)}", unit))
            extras.append({"metric": metric, "unit": unit, "variant": dict(var), "cells": _extra_cells_json(cells)})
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
    return {
        "files": files,
        "tables": tables,
        "paper_comparison": comparisons,
        "extra_metrics": extras,
        "timing": timing,
        "markdown": text,
    }


def _extra_cells_json(cells: dict[tuple[str, int], CellStat]) -> list[dict[str, Any]]:
    return [
        {
            "level": lv,
            "path": p,
            "mean": None if st.n == 0 else round(st.mean_pct, 4),
            "std": None if st.n == 0 else round(st.std_pct, 4),
            "n": st.n,
        }
        for (lv, p), st in sorted(cells.items(), key=lambda kv: (LEVELS.index(kv[0][0]), kv[0][1]))
    ]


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
