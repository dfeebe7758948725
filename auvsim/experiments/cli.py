"""`auvsim experiment table3 | robustness | ablation | sweep | report`: grids run locally or on Dask, then reported."""

from __future__ import annotations

import argparse
import copy
import json
import math
import shlex
import sys
from pathlib import Path
from typing import Any

from auvsim.cli import command, print_table
from auvsim.config import Config
from auvsim.errors import UserError
from auvsim.experiments import ablation as A
from auvsim.experiments import grid as G
from auvsim.experiments.executors import DEFAULT_RUN_FN, environment_info, run_sweep
from auvsim.experiments.report import build_report
from auvsim.experiments.store import ResultStore
from auvsim.outdir import OutputFolder, add_existing_args, existing_mode

CASES = ("nominal", "shape", "drift")


def _int_list(text: str) -> list[int]:
    try:
        vals = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated path numbers, e.g. 1,3,5") from None
    if not vals or any(v not in G.PATHS for v in vals):
        raise argparse.ArgumentTypeError(f"{text!r}: expected path numbers from 1, 2, 3, 4, 5, e.g. 1,3,5")
    return vals


def _choice_list(choices: tuple[str, ...]) -> Any:
    def parse(text: str) -> list[str]:
        vals = [v.strip() for v in text.split(",") if v.strip()]
        if not vals or any(v not in choices for v in vals):
            raise argparse.ArgumentTypeError(f"{text!r}: expected a comma-separated subset of {', '.join(choices)}")
        return vals

    return parse


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1")
    return v


def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a time in seconds > 0")
    return v


def _workers(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 0 (run in this process) or a number of processes")
    return v


def _common(p: argparse.ArgumentParser) -> None:
    # Accepted after the experiment name too; SUPPRESS keeps values given before it.
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS, help="base TOML config")
    p.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=argparse.SUPPRESS)
    p.add_argument("--json", action="store_true", default=argparse.SUPPRESS, help="print the summary as JSON")


def _exec_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", help="result folder (default: <run.out_dir>/<experiment name>)")
    p.add_argument(
        "--workers", type=_workers, metavar="N", help="local processes (default: CPU count; 0: this process)"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://10.0.0.5:8786, or 'local': a Dask LocalCluster of --workers "
        "processes here (they die with this process)",
    )
    p.add_argument(
        "--connect-timeout",
        type=_positive_seconds,
        default=10.0,
        metavar="S",
        help="Dask scheduler connect timeout in seconds (default 10)",
    )
    p.add_argument("--run-fn", default=DEFAULT_RUN_FN, metavar="MODULE:FUNC", help="mission function to call")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-retry-failed", action="store_true", help="keep failed runs failed instead of retrying")
    p.add_argument("--no-figures", action="store_true", help="report tables only")
    p.add_argument(
        "--run-figures",
        action="store_true",
        help="also write each run's figures (run.figures; off in sweeps: the report draws its own)",
    )
    add_existing_args(p)


def _axes_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=_positive_int, default=5, metavar="N", help="trials per cell (default 5)")
    p.add_argument("--paths", type=_int_list, default=list(G.PATHS), metavar="1,2,...", help="paths (default all)")
    p.add_argument(
        "--levels", type=_choice_list(G.LEVELS), default=list(G.LEVELS), metavar="low,...", help="displacement levels"
    )


def _method_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planner", choices=("paper", "improved"), help="planner.kind (default: from the config)")
    p.add_argument("--detector", choices=("oracle", "opencv"), help="detector.kind (default: from the config)")
    p.add_argument("--return-pass", action="store_true", help="planner.return_pass = true; reported as its own table")


def _experiment_args(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="exp_command", metavar="EXPERIMENT", required=True, parser_class=type(p))
    t = sub.add_parser("table3", help="paths 1-5 x low/medium/high x trials (the paper's Table III)")
    r = sub.add_parser("robustness", help="Table III grid with off-envelope prior shape errors and 2 %% nav drift")
    for q in (t, r):
        _common(q)
        _method_args(q)
        _axes_args(q)
        _exec_args(q)
    r.add_argument("--cases", type=_choice_list(CASES), default=["shape", "drift"], metavar="shape,drift")
    r.add_argument("--slope", type=float, default=G.ROBUST_SLOPE, help="RMS lateral slope of the prior shape error")
    r.add_argument("--drift", type=float, default=G.ROBUST_NAV_DRIFT_FRAC, help="vehicle.nav_drift_frac of case drift")
    a = sub.add_parser(
        "ablation", help="paper planner: Table III grid with each unstated behaviour and the angle scale flipped alone"
    )
    _common(a)
    a.add_argument("--detector", choices=("oracle", "opencv"), help="detector.kind (default: from the config)")
    a.add_argument(
        "--scales",
        type=A.parse_scales,
        default=list(A.DEFAULT_SCALES),
        metavar="0.5U,2,10",
        help="angle scales besides the baseline's auto = U: fractions of U (suffix U) or metres",
    )
    a.add_argument("--leave-one-out", action="store_true", help="also every switch left out of all switches on")
    _axes_args(a)
    _exec_args(a)
    s = sub.add_parser("sweep", help="any config keys swept over values, from a grid file")
    _common(s)
    s.add_argument("--grid", required=True, metavar="FILE.toml", help="grid file (see experiments/README.md)")
    _exec_args(s)
    rep = sub.add_parser("report", help="summary CSV, tables and figures of a result folder")
    _common(rep)
    rep.add_argument("dir", metavar="DIR", help="result folder of a sweep")
    rep.add_argument("--no-figures", action="store_true", help="tables only")


def _command_line() -> str | None:
    if Path(sys.argv[0]).name in ("auvsim", "__main__.py"):
        return shlex.join(["auvsim", *sys.argv[1:]])
    return None


def _method_suffix(args: argparse.Namespace, cfg: Config) -> str:
    planner = args.planner or cfg.planner.kind
    detector = args.detector or cfg.detector.kind
    return f"{planner}-{detector}" + ("-return-pass" if args.return_pass else "")


def _build(args: argparse.Namespace, cfg: Config) -> tuple[str, list[G.RunSpec], Path, dict[str, Any]]:
    extra: dict[str, Any] = {}
    if args.exp_command == "table3":
        name = f"table3-{_method_suffix(args, cfg)}"
        specs = G.table3_grid(
            cfg,
            trials=args.trials,
            paths=args.paths,
            levels=args.levels,
            planner=args.planner,
            detector=args.detector,
            return_pass=args.return_pass,
        )
        extra["grid"] = {"trials": args.trials, "paths": args.paths, "levels": args.levels}
        default_out = Path(cfg.run.out_dir) / name
    elif args.exp_command == "robustness":
        name = f"robustness-{_method_suffix(args, cfg)}"
        all_cases = G.robustness_cases(slope=args.slope, nav_drift_frac=args.drift, include_nominal=True)
        cases = {c: all_cases[c] for c in args.cases}
        fixed = G.table3_fixed(args.planner, args.detector, args.return_pass)
        specs = G.sweep_grid(
            cfg, cases=cases, fixed=fixed, trials=args.trials, paths=args.paths, levels=args.levels, source="robustness"
        )
        extra["grid"] = {"trials": args.trials, "paths": args.paths, "levels": args.levels, "cases": cases}
        if "shape" in cases and not cfg.route.file:
            shaped = G.make_spec(cfg, {**fixed, **cases["shape"]}, {})
            extra["shape_error_slopes"] = G.measured_shape_slopes(G.config_from_dict(shaped.config), args.paths)
        default_out = Path(cfg.run.out_dir) / name
    elif args.exp_command == "ablation":
        name = "ablation-paper" + (f"-{args.detector}" if args.detector and args.detector != "oracle" else "")
        cases = A.ablation_cases(scales=args.scales, leave_one_out=args.leave_one_out)
        fixed = G.table3_fixed("paper", args.detector)
        specs = G.sweep_grid(
            cfg, cases=cases, fixed=fixed, trials=args.trials, paths=args.paths, levels=args.levels, source="ablation"
        )
        extra["grid"] = {"trials": args.trials, "paths": args.paths, "levels": args.levels, "cases": cases}
        extra["ablation_cases"] = list(cases)
        default_out = Path(cfg.run.out_dir) / name
    else:
        gf = G.load_grid_file(args.grid, cfg)
        name, specs = gf.name, gf.specs
        extra["grid"] = gf.definition
        default_out = Path(gf.out) if gf.out else Path(cfg.run.out_dir) / f"sweep-{name}"
    return name, specs, Path(args.out) if args.out else default_out, extra


def _ablation_report(out: Path, report: dict[str, Any]) -> None:
    """Add the ablation table to a report when the result folder holds an ablation."""
    manifest = ResultStore(out).read_manifest() or {}
    if "ablation_cases" not in manifest:
        return
    grid = manifest.get("grid", {})
    records = [r for r in ResultStore(out).records() if A.in_grid(r.get("labels", {}), grid)]
    ab = A.write_ablation(out, records, manifest["ablation_cases"], manifest.get("command"))
    report["files"].update(ablation_csv=ab["ablation_csv"], ablation_md=ab["ablation_md"])
    report["ablation"] = ab["rows"]


def _print_summary(args: argparse.Namespace, out: Path, summary: dict[str, Any] | None, report: dict[str, Any]) -> None:
    if getattr(args, "json", False):
        keys = [
            k for k in ("files", "tables", "paper_comparison", "extra_metrics", "timing", "ablation") if k in report
        ]
        print(json.dumps({"out": str(out), "sweep": summary, **{k: report[k] for k in keys}}))
        return
    if "ablation" in report:
        print_table(report["ablation"])
        print()
    for t in [] if "ablation" in report else report["tables"]:
        print(f"{t['metric']}: {t['variant'] or 'all runs'}")
        print_table(
            [
                {
                    "level": c["level"],
                    "path": c["path"],
                    "mean_pct": c["mean_pct"],
                    "std_pct": c["std_pct"],
                    "n": c["n"],
                    "failed": c["n_failed"],
                    "paper_pct": c["paper_mean_pct"],
                    "diff_pct": c["diff_pct"],
                }
                for c in t["cells"]
            ]
        )
        print()
    for c in [] if "ablation" in report else report.get("paper_comparison", []):
        print(f"Table III side by side with the paper: {c['variant_name']}")
        print_table(
            [
                {
                    "level": r["level"],
                    "path": r["path"],
                    "paper_pct": f"{r['paper_mean_pct']:.2f} ± {r['paper_std_pct']:.1f}",
                    "ours_pct": "—" if r["mean_pct"] is None else f"{r['mean_pct']:.2f} ± {r['std_pct']:.2f}",
                    "n": r["n"],
                    "diff_pct": r["diff_pct"],
                    "welch_p": r["welch_p"],
                    "within_2sd": "yes" if r["within_2sd_of_paper"] else "no",
                }
                for r in c["rows"]
            ]
        )
        print()
    if summary is not None:
        print(
            f"{summary['ok']} ok, {summary['failed']} failed, {summary['skipped']} already done, of {summary['total']} "
            f"runs; {summary['wall_time_s']:.1f} s wall ({summary['wall_time_per_run_s']:.2f} s per run, "
            f"{summary['executor']})"
        )
    print(f"results: {out}/runs   report: {report['files']['tables_md']}")


@command("experiment", "run experiment grids (Table III, robustness, sweeps) and report them", _experiment_args)
def _experiment(args: argparse.Namespace, cfg: Config) -> int:
    if args.exp_command == "report":
        out = Path(args.dir)
        if not (out / "runs").is_dir():
            raise UserError(f"report {str(out)!r}: no runs/ folder there; expected the --out folder of a sweep")
        if not any((out / "runs").glob("*.json")):  # e.g. a folder of `auvsim run` run folders
            raise UserError(
                f"report {str(out)!r}: no run records (runs/*.json) there; expected the --out folder of a sweep"
            )
        with OutputFolder(out, existing="resume", flag="report"):  # a sweep writing there would race the report
            report = build_report(out, figures=not args.no_figures)
            _ablation_report(out, report)
        _print_summary(args, out, None, report)
        return 0
    explicit = any(str(v).replace(" ", "").startswith("run.figures=") for v in getattr(args, "set", None) or [])
    if not args.run_figures and not explicit:
        cfg = copy.deepcopy(cfg)
        cfg.run.figures = False  # per-run figures cost 1-2 s of a several-second run; the report draws its own
    name, specs, out, extra = _build(args, cfg)
    with OutputFolder(out, existing=existing_mode(args)):
        return _sweep(args, cfg, name, specs, out, extra)


def _sweep(
    args: argparse.Namespace, cfg: Config, name: str, specs: list[G.RunSpec], out: Path, extra: dict[str, Any]
) -> int:
    manifest = {
        "name": name,
        "command": _command_line(),
        "run_fn": args.run_fn,
        "n_runs": len(specs),
        "base_config": cfg.to_dict(),
        "environment": environment_info(),
        **extra,
    }
    store = ResultStore(out)
    old = store.read_manifest()
    if old is not None and old.get("name") != name:
        raise UserError(
            f"--out {str(out)!r}: holds experiment {old.get('name')!r}, not {name!r}; "
            "--resume continues the same experiment only (--overwrite replaces it)"
        )
    try:
        summary = run_sweep(
            specs,
            out,
            run_fn=args.run_fn,
            workers=args.workers,
            scheduler=args.scheduler,
            connect_timeout_s=args.connect_timeout,
            progress=not args.no_progress,
            retry_failed=not args.no_retry_failed,
            manifest=manifest,
        )
    except KeyboardInterrupt:
        done = sum(1 for r in store.records() if r.get("status") == "ok")
        print(
            f"auvsim: {done} completed runs are stored in {out}/runs; rerun the same command with --resume to continue",
            file=sys.stderr,
        )
        raise
    s = summary.to_dict()
    manifest.update(sweep_wall_time_s=s["wall_time_s"], executor=s["executor"], last_sweep=s)
    store.write_manifest(manifest)
    report = build_report(out, figures=not args.no_figures)
    _ablation_report(out, report)
    _print_summary(args, out, s, report)
    return 0 if summary.failed == 0 else 1
