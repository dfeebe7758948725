"""The `auvsim` command line: subcommands, config loading and one-line user errors (exit 2)."""

from __future__ import annotations

import argparse
import errno
import json
import math
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from auvsim.config import Config, load_config
from auvsim.errors import UserError
from auvsim.procs import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated, sigterm_as_interrupt

# Exit statuses, the same for every command (README "Exit status").
EXIT_OK = 0
EXIT_RUNS_FAILED = 1  # the command finished, but some of its runs failed (recorded; rerun with --resume retries)
EXIT_USAGE = 2  # bad input (config, arguments, files) or environment (disk full, folder locked, no permission)
EXIT_STATUS = {
    EXIT_OK: "success",
    EXIT_RUNS_FAILED: "finished, but some runs failed (their records say why; --resume retries them)",
    EXIT_USAGE: "bad input or environment: one line on stderr says what and how to fix it",
    EXIT_INTERRUPTED: "interrupted by Ctrl-C (SIGINT); finished work is kept, --resume continues",
    EXIT_TERMINATED: "terminated by SIGTERM; as Ctrl-C",
}
# Errors of the machine rather than the program: out of space, quota, read-only file system.
ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM})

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
    # A value that is undefined (precision with no detections) reads the same whether it was computed (NaN)
    # or loaded back from a resumed JSON file (null).
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        # Two decimals would print a 2.5 mrad heading bias or a 4 % share as 0.00 / 0.04: keep 3 digits there.
        return f"{v:.3g}" if abs(v) < 0.1 and v != 0 else f"{v:.2f}"
    return str(v)


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="TOML config file")
    p.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[], help="override a config value")
    p.add_argument("--json", action="store_true", help="print results as JSON")


def figure_path(text: str) -> str:
    """argparse type of a figure output path: its extension must be a format matplotlib writes."""
    from matplotlib.figure import Figure

    formats = sorted(Figure().canvas.get_supported_filetypes())
    ext = text.rsplit(".", 1)[-1].lower() if "." in text.rsplit("/", 1)[-1] else ""
    if ext not in formats:
        raise argparse.ArgumentTypeError(
            f"{text!r}: figure extension {('.' + ext) if ext else '(none)'} not supported; "
            f"expected one of {', '.join('.' + f for f in formats)}"
        )
    return text


def _routes_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        type=figure_path,
        help="draw the routes in the cable frame (like Fig. 6): the five reference routes, or route.file",
    )


def _route_file_row(cfg: Config) -> list[dict[str, Any]]:
    from auvsim.routes import route_from_config, route_properties

    r = route_from_config(cfg.route)
    return [route_properties(r, r.name)]


@command("routes", "measured properties of the five reference routes (Tables I/II) or of route.file", _routes_args)
def _routes(args: argparse.Namespace, cfg: Config) -> int:
    from auvsim.routes import route_table
    from auvsim.routes.io import check_reference_route_knobs

    check_reference_route_knobs(cfg.route)
    rows = _route_file_row(cfg) if cfg.route.file else route_table(cfg.route.seed, cfg.route.bend_radius_m)
    if args.plot:
        from auvsim.plots import plot_routes

        routes = None
        if cfg.route.file:
            from auvsim.routes import route_from_config

            routes = [route_from_config(cfg.route)]
        plot_routes(args.plot, seed=cfg.route.seed, bend_radius_m=cfg.route.bend_radius_m, routes=routes)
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
        "auvsim.mission.cli",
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


def one_line(text: object) -> str:
    """Collapse a message onto one line (exception texts may carry newlines)."""
    return " ".join(str(text).split())


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int, *_: Any) -> None:
    # One line per warning. auvsim's own warnings name the data file they are about; a library's warning
    # (numpy, matplotlib, ...) gets its category and the code location instead, still on one line.
    text = one_line(message)
    if not getattr(category, "__module__", "").startswith("auvsim") and category is not UserWarning:
        text = f"{category.__name__}: {text} ({filename}:{lineno})"
    print(f"auvsim: warning: {text}", file=sys.stderr)


def install_one_line_warnings() -> None:
    """Print every warning as one `auvsim: warning: ...` line (the CLI and its worker processes)."""
    warnings.showwarning = _show_warning


def os_error_line(exc: OSError, rerun_flag: str | None = "--resume") -> str:
    """One line for an OSError: the file, the reason and, for a full disk, the fix (rerun with `rerun_flag`)."""
    where = f"{exc.filename}: " if exc.filename else ""
    text = f"{where}{exc.strerror or one_line(exc)}"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        text += "; free space (or choose another --out) and rerun" + (f" with {rerun_flag}" if rerun_flag else "")
    return text


def rerun_flag(args: argparse.Namespace | None) -> str | None:
    """The flag that continues (or, for a command that cannot resume, redoes) a command's --out folder."""
    if args is None:
        return None
    if hasattr(args, "resume"):
        return "--resume"
    return "--overwrite" if hasattr(args, "overwrite") else None


def main(argv: Sequence[str] | None = None) -> int:
    old_show = warnings.showwarning
    install_one_line_warnings()
    args = None
    try:
        with sigterm_as_interrupt():
            parser = build_parser()
            args = parser.parse_args(argv)
            if not args.command:
                parser.print_help()
                return EXIT_USAGE
            cfg = load_config(args.config, args.set)
            return COMMANDS[args.command][2](args, cfg)
    except UserError as exc:
        print(f"auvsim: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output path the user gave cannot be written (a file, no permission, disk full)
        print(f"auvsim: error: {os_error_line(exc, rerun_flag(args))}", file=sys.stderr)
        return EXIT_USAGE
    except Terminated:
        print("auvsim: terminated (SIGTERM); finished work is kept", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("auvsim: interrupted; finished work is kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":
    sys.exit(main())
