"""The `auvsim` command line: subcommands, config loading and one-line user errors (exit 2)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

from auvsim.config import Config, load_config
from auvsim.errors import UserError

COMMANDS: dict[
    str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace, Config], int]]
] = {}


def command(name: str, help_text: str, add_args: Callable[[argparse.ArgumentParser], None]) -> Callable:
    """Register a subcommand (modules add theirs at import time)."""

    def deco(fn: Callable[[argparse.Namespace, Config], int]) -> Callable[[argparse.Namespace, Config], int]:
        COMMANDS[name] = (help_text, add_args, fn)
        return fn

    return deco


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        raise UserError(f"{self.prog}: {message}")


def print_table(rows: list[dict[str, Any]], file: Any = None) -> None:
    """Print dict rows as an aligned text table."""
    out = file or sys.stdout
    if not rows:
        print("(no rows)", file=out)
        return
    cols = list(rows[0])
    cells = [[_fmt(r.get(c)) for c in cols] for r in rows]
    width = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    print("  ".join(c.rjust(w) for c, w in zip(cols, width, strict=True)), file=out)
    for row in cells:
        print("  ".join(v.rjust(w) for v, w in zip(row, width, strict=True)), file=out)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e-3 and v != 0 else f"{v:.2f}"
    return str(v)


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="TOML config file")
    p.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[], help="override a config value")
    p.add_argument("--json", action="store_true", help="print results as JSON")


def _routes_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plot", metavar="FILE.png", help="draw the five routes in the cable frame (like Fig. 6)")


@command("routes", "measured properties of the five reference routes (Tables I/II)", _routes_args)
def _routes(args: argparse.Namespace, cfg: Config) -> int:
    from auvsim.routes import route_table

    rows = route_table(cfg.route.seed, cfg.route.bend_radius_m)
    if args.plot:
        from auvsim.plots import plot_routes

        plot_routes(args.plot, seed=cfg.route.seed, bend_radius_m=cfg.route.bend_radius_m)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print_table(rows)
        if args.plot:
            print(f"figure: {args.plot}")
    return 0


def _load_commands() -> None:
    """Import the modules that register the other subcommands (each keeps its heavy imports lazy)."""
    import importlib

    for mod in (
        "auvsim.sim_cli",
        "auvsim.scene.cli",
        "auvsim.perception.cli",
        "auvsim.experiments.cli",
        "auvsim.dataset",
    ):
        importlib.import_module(mod)


def build_parser() -> argparse.ArgumentParser:
    _load_commands()
    parser = _Parser(prog="auvsim", description="AUV subsea cable search and inspection simulator")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (help_text, add_args, _) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        _add_common(p)
        add_args(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not args.command:
            parser.print_help()
            return 2
        cfg = load_config(args.config, args.set)
        return COMMANDS[args.command][2](args, cfg)
    except UserError as exc:
        print(f"auvsim: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output path the user gave cannot be written (a file, no permission, disk full)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"auvsim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("auvsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
