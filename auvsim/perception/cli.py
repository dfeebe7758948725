"""`auvsim eval-detector`: detector precision / recall / errors over routes, water types and burial."""

from __future__ import annotations

import argparse
import json
import math

from auvsim.cli import command, print_table
from auvsim.config import Config
from auvsim.errors import UserError


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frames", type=int, default=20, help="frames per route x water type x condition (default 20)")
    p.add_argument("--water", default="I,II,1C,5C,9C", help="comma-separated Jerlov types (default I,II,1C,5C,9C)")
    p.add_argument("--paths", default="", help="comma-separated reference paths 1-5 (default: route.path / route.file)")
    p.add_argument("--detector", choices=("opencv", "oracle"), default="opencv", help="detector to evaluate")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampled poses and the sensor noise")
    p.add_argument("--plot", metavar="FILE.png", help="bar chart of the figures per water type")


def _parse_paths(text: str) -> list[int] | None:
    if not text.strip():
        return None
    try:
        paths = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UserError(f"--paths {text!r}: expected comma-separated integers 1-5, e.g. 1,4") from None
    bad = [p for p in paths if p not in (1, 2, 3, 4, 5)]
    if bad:
        raise UserError(f"--paths {text!r}: {bad[0]} is not a reference path; expected 1-5")
    return paths


@command("eval-detector", "evaluate the cable detector on rendered frames (precision, recall, errors, speed)", _args)
def _eval(args: argparse.Namespace, cfg: Config) -> int:
    from auvsim.perception.evaluate import evaluate_detector, plot_evaluation

    if args.frames < 1:
        raise UserError(f"--frames {args.frames}: expected a positive integer")
    waters = [w.strip() for w in args.water.split(",") if w.strip()]
    rows = evaluate_detector(cfg, _parse_paths(args.paths), waters, args.frames, args.detector, args.seed)
    if args.plot:
        plot_evaluation(rows, args.plot)
    if args.json:
        clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]
        print(json.dumps(clean, indent=2))
    else:
        # Centimetre errors would print as 0.00 m at two decimals.
        print_table(
            [{k: (f"{v:.3f}" if k.endswith("_m") and isinstance(v, float) else v) for k, v in r.items()} for r in rows]
        )
        if args.plot:
            print(f"figure: {args.plot}")
    return 0
