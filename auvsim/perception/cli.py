"""`auvsim eval-detector`: detector precision / recall / errors per water type x altitude x clutter; contact sheet."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from auvsim.cli import command, figure_path, print_table
from auvsim.config import Config, check_detector_kind
from auvsim.errors import UserError


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frames", type=int, default=20, help="frames per water x altitude x clutter cell (default 20)")
    p.add_argument("--water", default="I,II,1C,5C,9C", help="comma-separated Jerlov types (default I,II,1C,5C,9C)")
    p.add_argument(
        "--altitude",
        default="1:4",
        metavar="A|A,B,..|A:B",
        help="camera altitude(s) in metres: one, a list, or a range A:B in --altitude-step steps (default 1:4)",
    )
    p.add_argument("--altitude-step", type=float, default=0.5, metavar="M", help="step of an A:B range (default 0.5)")
    p.add_argument(
        "--clutter", default="all", metavar="P|P,Q|all", help="scene.clutter preset(s), or all (default all)"
    )
    p.add_argument("--paths", default="", help="comma-separated reference paths 1-5 (default: route.path / route.file)")
    p.add_argument(
        "--detector",
        default="opencv",
        metavar="KIND",
        help="detector to evaluate: opencv (default), oracle, a plug-in package.module:Class or an auvsim.detectors "
        "entry-point name (the plug-in's model: --set detector.plugin_model=PATH)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sampled poses, navigation errors and sensor noise")
    p.add_argument(
        "--nav-distance",
        type=float,
        default=1000.0,
        metavar="M",
        help="distance since the last position fix, drawn per frame in [0, M] (navigation drift; default 1000)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        type=figure_path,
        help="figure: recall and precision vs altitude, a curve per water type",
    )
    p.add_argument("--out", metavar="FILE.json", help="keep finished cells here (atomic); a rerun resumes from it")
    p.add_argument(
        "--contact-sheet",
        metavar="FILE.png",
        type=_png_path,
        help="instead of the grid: 16 captioned frames across water, clutter, altitude and burial, detection drawn",
    )


def _png_path(text: str) -> str:
    """argparse type of the contact sheet's path: it is always written as PNG."""
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"{text!r}: the contact sheet is a PNG; expected a FILE.png path")
    return text


def _prepare_outputs(args: argparse.Namespace) -> None:
    """Create the output files' folders now, so a path that cannot be written fails before any frame renders."""
    for flag, value in (("--out", args.out), ("--plot", args.plot), ("--contact-sheet", args.contact_sheet)):
        if not value:
            continue
        path = Path(value)
        if path.is_dir():
            raise UserError(f"{flag} {value!r}: is a folder; expected a file path")
        path.parent.mkdir(parents=True, exist_ok=True)  # an OSError here is one line, exit 2 (cli.main)


def _parse_paths(text: str) -> tuple[int, ...]:
    if not text.strip():
        return ()
    try:
        paths = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise UserError(f"--paths {text!r}: expected comma-separated integers 1-5, e.g. 1,4") from None
    bad = [p for p in paths if p not in (1, 2, 3, 4, 5)]
    if bad:
        raise UserError(f"--paths {text!r}: {bad[0]} is not a reference path; expected 1-5")
    return paths


def _fmt_row(r: dict) -> dict:
    out = {}
    for k, v in r.items():
        if isinstance(v, dict):
            continue  # per-look recall: --json only
        out[k] = f"{v:.3f}" if k.endswith("_m") and k != "altitude_m" and isinstance(v, float) else v
    return out


@command("eval-detector", "evaluate the cable detector on rendered frames (estimated pose in, scored on truth)", _args)
def _eval(args: argparse.Namespace, cfg: Config) -> int:
    from auvsim.perception.evaluate import (
        DEFINITIONS,
        EvalSpec,
        clean_for_json,
        evaluate_detector,
        parse_altitudes,
        parse_clutter,
        parse_waters,
        plot_evaluation,
    )

    if args.frames < 1:
        raise UserError(f"--frames {args.frames}: expected a positive integer")
    check_detector_kind(args.detector, "--detector")
    if args.detector not in ("opencv", "oracle"):  # a bad plug-in or model fails now, before any frame is rendered
        import dataclasses

        from auvsim.camera.intrinsics import Intrinsics
        from auvsim.perception.plugins import make_plugin_detector

        make_plugin_detector(dataclasses.replace(cfg.detector, kind=args.detector), Intrinsics.from_config(cfg.camera))
    if not args.nav_distance >= 0:
        raise UserError(f"--nav-distance {args.nav_distance:g}: expected a distance >= 0 in metres")
    spec = EvalSpec(
        waters=parse_waters(args.water),
        altitudes_m=parse_altitudes(args.altitude, args.altitude_step, cfg),
        clutters=parse_clutter(args.clutter),
        frames=args.frames,
        kind=args.detector,
        seed=args.seed,
        paths=_parse_paths(args.paths),
        nav_distance_m=args.nav_distance,
    )
    _prepare_outputs(args)
    if args.contact_sheet:
        from auvsim.perception.contact_sheet import write_contact_sheet

        rows = write_contact_sheet(cfg, spec, args.contact_sheet)
        if args.json:
            print(json.dumps(clean_for_json(rows), indent=2))
        else:
            print_table(rows)
            print(f"contact sheet: {args.contact_sheet}")
        return 0
    progress = None if args.json else (lambda msg: print(msg, file=sys.stderr, flush=True))
    result = evaluate_detector(cfg, spec, out_path=args.out, progress=progress)
    if args.plot:
        plot_evaluation(result, args.plot)
    if args.json:
        print(json.dumps(clean_for_json(result), indent=2))
    else:
        print_table([_fmt_row(r) for r in result["rows"]])
        print(DEFINITIONS)
        if args.plot:
            print(f"figure: {args.plot}")
    return 0
