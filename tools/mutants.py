"""Sampling mutation tester: mutate one module at a time and check that the tests named for it fail.

One module:   python tools/mutants.py auvsim/metrics.py [--max 30] [--seed 0] [--timeout 120] -- tests/test_metrics.py
Core modules: python tools/mutants.py --config tools/mutants.toml [--only auvsim/metrics.py ...]

Each mutant flips one operator or constant (comparison, arithmetic, boolean, a number, a `not`; not the
-1 of a reshape, which numpy reads as any negative number) and the module's pytest selection runs with -x; a mutant the tests do not kill is printed with its line so a
test can be added. Mutants are written into a scratch copy of the repository (auvsim/, tests/, tools/,
models/, pyproject.toml), never over the working tree, so editing or testing the tree meanwhile is safe
and the tests' subprocesses (`python -m auvsim ...`) see the mutant too. Before the mutants, the
unmutated module (as ast.unparse writes it) must pass its selection, or the module is reported as broken.

Each selection runs in a fresh interpreter. `--fork` instead forks it from a parent that has already
imported numpy, scipy and pytest (not auvsim, which the child imports fresh from the scratch copy): faster
for light selections, but the camera and mapper selections hung in the forked child here, so it is off by
default (a control run that hangs falls back to a fresh interpreter).
Bytecode caching is off in the children: a mutant of the same size written in the same second as the
previous one would otherwise be read from a stale .pyc. Numba kernels are compiled with bounds checking
there (NUMBA_BOUNDSCHECK=1): a mutant loop bound that runs past an array raises IndexError instead of
silently reading and writing memory beyond it.

With --config, the per-module kill-rate table is written (atomically, after each module, merged with
earlier entries of other modules) to <results>/kill_rates.json and kill_rates.md. Survivors that the
config lists as equivalent (same source line, same mutation, with a reason) are shown as such and
counted separately: the kill rate excluding them is killed / (sampled - equivalent).
mutmut and cosmic-ray do this more thoroughly but copy or instrument the whole tree and run every site,
which costs minutes per mutant with MuJoCo scenes on 2 cores; this samples a bounded number instead.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPIED = ("auvsim", "tests", "tools", "models", "pyproject.toml")
# Imported once in the fork parent; each is optional (a missing one only costs speed). Libraries with
# their own thread pools (OpenCV, GTSAM/TBB, MuJoCo) are left out: a child forked after they started threads
# can deadlock (seen here: camera and mapper selections hung in the forked child and passed in a fresh one).
PRELOAD = (
    "numpy", "scipy", "scipy.spatial", "scipy.stats", "scipy.optimize", "scipy.interpolate", "scipy.ndimage",
    "scipy.signal", "scipy.linalg", "PIL.Image", "filelock", "tqdm", "matplotlib", "pytest", "_pytest.python",
    "_pytest.assertion", "pytest_timeout",
)  # fmt: skip

_SWAPS: dict[type, type] = {
    ast.Lt: ast.GtE,
    ast.LtE: ast.Gt,
    ast.Gt: ast.LtE,
    ast.GtE: ast.Lt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.And: ast.Or,
    ast.Or: ast.And,
}


@dataclass
class Site:
    index: int  # node index in ast.walk order
    line: int
    mutation: str  # e.g. "Lt -> GtE"

    @property
    def what(self) -> str:
        return f"line {self.line}: {self.mutation}"


def _reshape_minus_ones(tree: ast.AST) -> set[int]:
    """ids of the 1 in `.reshape(-1, ...)`: numpy infers any negative dimension, so -2 is an equivalent mutant."""
    out = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or getattr(node.func, "attr", getattr(node.func, "id", None)) != "reshape":
            continue
        args = [x for a in node.args for x in (a.elts if isinstance(a, ast.Tuple) else [a])]
        for a in args:
            if isinstance(a, ast.UnaryOp) and isinstance(a.op, ast.USub) and isinstance(a.operand, ast.Constant):
                if a.operand.value == 1:
                    out.add(id(a.operand))
    return out


def _sites(tree: ast.AST) -> list[Site]:
    """Every mutable site of a parsed module, in ast.walk order (known-equivalent ones left out)."""
    out = []
    skip = _reshape_minus_ones(tree)
    for i, node in enumerate(ast.walk(tree)):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Compare) and type(node.ops[0]) in _SWAPS:
            out.append(Site(i, node.lineno, f"{type(node.ops[0]).__name__} -> {_SWAPS[type(node.ops[0])].__name__}"))
        elif isinstance(node, ast.BinOp) and type(node.op) in _SWAPS:
            out.append(Site(i, node.lineno, f"{type(node.op).__name__} -> {_SWAPS[type(node.op)].__name__}"))
        elif isinstance(node, ast.BoolOp):
            out.append(Site(i, node.lineno, f"{type(node.op).__name__} -> {_SWAPS[type(node.op)].__name__}"))
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float) and not isinstance(node.value, bool):
            out.append(Site(i, node.lineno, f"{node.value!r} -> {_bump(node.value)!r}"))
        elif isinstance(node, ast.Constant) and isinstance(node.value, bool):
            out.append(Site(i, node.lineno, f"{node.value} -> {not node.value}"))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            out.append(Site(i, node.lineno, "drop not"))
    return out


def _bump(v: int | float) -> int | float:
    return v + 1 if isinstance(v, int) else (v * 2.0 if v != 0 else 1.0)


def _mutate(source: str, index: int) -> str:
    tree = ast.parse(source)
    for i, node in enumerate(ast.walk(tree)):
        if i != index:
            continue
        if isinstance(node, ast.Compare):
            node.ops[0] = _SWAPS[type(node.ops[0])]()
        elif isinstance(node, ast.BinOp | ast.BoolOp):
            node.op = _SWAPS[type(node.op)]()
        elif isinstance(node, ast.Constant):
            node.value = (not node.value) if isinstance(node.value, bool) else _bump(node.value)
        elif isinstance(node, ast.UnaryOp):
            node.op = ast.UAdd()  # `+x` of a bool is its int: truthiness kept, `not` dropped
        break
    return ast.unparse(tree)


def sample_sites(source: str, n: int, seed: int) -> tuple[list[Site], int]:
    """`n` sites drawn without replacement with a fixed seed (sorted by position), and the number of sites."""
    sites = _sites(ast.parse(source))
    picked = random.Random(seed).sample(sites, min(n, len(sites)))
    return sorted(picked, key=lambda s: s.index), len(sites)


# --- running a pytest selection against a scratch copy ---------------------------------------------------


def make_scratch(root: Path = ROOT) -> Path:
    """A copy of the parts of the repository the tests need, without caches or generated files."""
    scratch = Path(tempfile.mkdtemp(prefix="auvsim-mutants-"))
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache", ".ruff_cache")
    for name in COPIED:
        src = root / name
        if src.is_dir():
            shutil.copytree(src, scratch / name, ignore=ignore)
        elif src.exists():
            shutil.copy2(src, scratch / name)
    return scratch


def _child_env(scratch: Path) -> dict[str, str]:
    keep = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and Path(p).resolve() != ROOT]
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(scratch), *keep]),
        "PYTHONDONTWRITEBYTECODE": "1",
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        # A mutant index past an array's end in a numba kernel raises instead of writing over memory.
        "NUMBA_BOUNDSCHECK": "1",
    }


def _pytest_args(tests: list[str]) -> list[str]:
    return ["-x", "-q", "-p", "no:cacheprovider", *tests]


def preload() -> None:
    """Import the heavy third-party packages once, in the parent that forks the test children."""
    import importlib

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except Exception:  # optional: only a speed-up
            pass
    assert not any(m == "auvsim" or m.startswith("auvsim.") for m in sys.modules), "auvsim imported before forking"


def run_selection(scratch: Path, tests: list[str], timeout_s: float, fork: bool) -> int:
    """Exit status of the pytest selection in the scratch copy; -1 when it ran past `timeout_s`."""
    env = _child_env(scratch)
    if not fork:
        try:
            return subprocess.run(
                [sys.executable, "-m", "pytest", *_pytest_args(tests)],
                cwd=scratch,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                timeout=timeout_s,
            ).returncode
        except subprocess.TimeoutExpired:
            return -1
    pid = os.fork()
    if pid == 0:  # child: its own process group, so a timeout kills what the tests started as well
        rc = 3
        try:
            os.setpgid(0, 0)
            os.chdir(scratch)
            os.environ.clear()
            os.environ.update(env)
            sys.dont_write_bytecode = True
            sys.path[:] = [str(scratch), *[p for p in sys.path if p and Path(p).resolve() != ROOT]]
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            import pytest

            rc = int(pytest.main(_pytest_args(tests)))
        except BaseException:  # any crash of the child counts as a failing run
            rc = 3
        finally:
            os._exit(rc)
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return os.waitstatus_to_exitcode(status)
            if time.monotonic() > deadline:
                _kill_child(pid)
                return -1
            time.sleep(0.05)
    except BaseException:  # Ctrl-C / SIGTERM: no test run outlives the tester
        _kill_child(pid)
        raise


def _kill_child(pid: int) -> None:
    for target in (lambda: os.killpg(pid, signal.SIGKILL), lambda: os.kill(pid, signal.SIGKILL)):
        try:
            target()
        except OSError:
            pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass


def mutate_module(
    scratch: Path,
    module: str,
    tests: list[str],
    *,
    n: int,
    seed: int,
    timeout_s: float,
    fork: bool,
    log=print,
) -> dict:
    """Run `n` sampled mutants of `module` (a path relative to the repository) against `tests`."""
    target = scratch / module
    original = target.read_text()  # the scratch snapshot: the tree may change (a merge) while this runs
    lines = original.splitlines()
    control = ast.unparse(ast.parse(original))
    picked, n_sites = sample_sites(original, n, seed)
    entry: dict = {"module": module, "tests": tests, "sites": n_sites, "sampled": len(picked), "seed": seed}
    cache = scratch / "cable_meshes"
    try:
        shutil.rmtree(cache, ignore_errors=True)
        target.write_text(control)
        t0 = time.monotonic()
        rc = run_selection(scratch, tests, timeout_s, fork)
        if rc == -1 and fork:  # hung in the forked child: this selection needs a fresh interpreter per run
            log(f"{module}: the unmutated selection hung in a forked child; using a fresh interpreter per mutant")
            fork = False
            t0 = time.monotonic()
            rc = run_selection(scratch, tests, timeout_s, fork)
        entry["control_s"] = round(time.monotonic() - t0, 2)
        entry["fork"] = fork
        if rc != 0:
            entry.update(broken=f"the unmutated module fails its tests (exit {rc})", killed=0, survivors=[])
            log(f"{module}: BROKEN: unmutated module fails {' '.join(tests)} (exit {rc})")
            return entry
        survivors = []
        timeouts = 0
        for k, site in enumerate(picked):
            shutil.rmtree(cache, ignore_errors=True)  # a mutant must not poison the mesh cache of the next
            target.write_text(_mutate(original, site.index))
            rc = run_selection(scratch, tests, timeout_s, fork)
            timeouts += rc == -1
            text = lines[site.line - 1].strip() if site.line <= len(lines) else ""
            if rc == 0:
                survivors.append({"line": site.line, "mutation": site.mutation, "source": text, "index": site.index})
            log(f"  [{k + 1}/{len(picked)}] {'killed' if rc else 'SURVIVED'}: {site.what}: {text[:90]}")
        entry.update(killed=len(picked) - len(survivors), timeouts=timeouts, survivors=survivors)
    finally:
        target.write_text(original)
    return entry


def recheck_survivors(scratch: Path, entry: dict, *, timeout_s: float, fork: bool, log=print) -> dict:
    """Run only the stored survivors of `entry` again (after tests were added): the sample stays the same.

    A survivor is found again by its source line and mutation (the nearest such site to its old line
    number); one whose line is gone stays a survivor, flagged `not_found` (rerun the whole module then).
    """
    module = entry["module"]
    target = scratch / module
    original = target.read_text()  # the scratch snapshot: the tree may change (a merge) while this runs
    lines = original.splitlines()
    sites = _sites(ast.parse(original))
    still = []
    try:
        for sv in entry.get("survivors", []):
            match = [x for x in sites if x.mutation == sv["mutation"] and lines[x.line - 1].strip() == sv["source"]]
            if not match:
                still.append({**sv, "not_found": True})
                log(f"  not found: line {sv['line']}: {sv['mutation']}: {sv['source'][:90]}")
                continue
            exact = [x for x in match if x.index == sv.get("index")]  # the sampled site itself, if unmoved
            # else the nearest site with that text (several on one line: recorded as ambiguous)
            site = exact[0] if exact else min(match, key=lambda x: abs(x.line - sv["line"]))
            shutil.rmtree(scratch / "cable_meshes", ignore_errors=True)
            target.write_text(_mutate(original, site.index))
            survived = run_selection(scratch, entry["tests"], timeout_s, fork) == 0
            if survived:
                still.append({k: v for k, v in sv.items() if k != "equivalent"} | {"line": site.line})
            log(f"  {'SURVIVED' if survived else 'killed'}: {sv['mutation']}: {sv['source'][:90]}")
    finally:
        target.write_text(original)
    entry = dict(entry)
    entry["killed"] = entry["sampled"] - len(still)
    entry["survivors"] = still
    return entry


# --- config mode -----------------------------------------------------------------------------------------


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return out.stdout.strip() + ("+dirty" if dirty else "") if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def load_config(path: Path) -> dict:
    """The TOML config: [defaults] (max, seed, timeout_s, results) and [[module]] (path, tests, equivalent)."""
    try:
        cfg = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SystemExit(f"mutants: {path}: cannot read the config ({exc})") from None
    modules = cfg.get("module")
    if not isinstance(modules, list) or not modules:
        raise SystemExit(f"mutants: {path}: no [[module]] tables")
    for m in modules:
        if not isinstance(m.get("path"), str) or not (ROOT / m["path"]).is_file():
            raise SystemExit(f"mutants: {path}: module path {m.get('path')!r} is not a file of the repository")
        if not isinstance(m.get("tests"), list) or not m["tests"]:
            raise SystemExit(f"mutants: {path}: module {m['path']}: tests must be a non-empty list")
    return cfg


def _classify(entry: dict, equivalents: list[dict]) -> dict:
    """Mark survivors the config judged equivalent (same stripped source line and mutation)."""
    n_eq = 0
    for s in entry.get("survivors", []):
        for e in equivalents:
            if e.get("mutation") == s["mutation"] and e.get("source", "").strip() == s["source"]:
                s["equivalent"] = e.get("reason", "")
                n_eq += 1
                break
    sampled = entry["sampled"]
    entry["equivalent"] = n_eq
    entry["kill_rate"] = round(entry["killed"] / sampled, 4) if sampled else None
    denom = sampled - n_eq
    entry["kill_rate_excl_equivalent"] = round(entry["killed"] / denom, 4) if denom else None
    return entry


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def markdown_table(doc: dict) -> str:
    rows = [
        "# Mutation kill rates of the core modules",
        "",
        f"Command: `{doc['command']}`. Seed {doc['seed']}; each module's mutants are a fixed-seed sample of its",
        "sites (comparison, arithmetic and boolean operators, numbers, `not`). Killed: the module's test",
        "selection fails (a run past the timeout counts as killed). Equivalent: survivors judged to change no",
        "behaviour, listed below with the reason.",
        "",
        "| module | sites | sampled | killed | equivalent | kill rate | kill rate excl. equivalent | commit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in doc["modules"]:
        if e.get("broken"):
            rows.append(f"| {e['module']} | {e['sites']} | {e['sampled']} | - | - | broken: {e['broken']} | - | - |")
            continue
        kr = f"{100 * e['kill_rate']:.0f} %" if e["kill_rate"] is not None else "-"
        kx = f"{100 * e['kill_rate_excl_equivalent']:.0f} %" if e["kill_rate_excl_equivalent"] is not None else "-"
        rows.append(
            f"| {e['module']} | {e['sites']} | {e['sampled']} | {e['killed']} | {e['equivalent']} | {kr} | {kx} | "
            f"{(e.get('commit') or '')[:12]} |"
        )
    measured = {e["module"] for e in doc["modules"]}
    for name in doc.get("config_modules", []):
        if name not in measured:
            rows.append(f"| {name} | - | - | - | - | not measured yet | - | - |")
    rows += ["", "## Survivors", ""]
    for e in doc["modules"]:
        for s in e.get("survivors", []):
            tag = f"equivalent: {s['equivalent']}" if "equivalent" in s else "not killed"
            rows.append(f"- `{e['module']}` line {s['line']}, {s['mutation']}: `{s['source']}` ({tag})")
    return "\n".join(rows) + "\n"


def _write_results(cfg_path: Path, command: str, seed: int, cfg: dict, entries: dict, results: Path) -> None:
    """Merge this run's module entries into the stored table (another run may have written other modules)."""
    order = [x["path"] for x in cfg["module"]]
    try:
        stored = {e["module"]: e for e in json.loads((results / "kill_rates.json").read_text())["modules"]}
    except (OSError, ValueError, KeyError, TypeError):
        stored = {}
    entries = {**stored, **{k: v for k, v in entries.items() if k in _touched}}
    doc = {
        "command": command,
        "config": str(cfg_path.relative_to(ROOT)) if cfg_path.is_relative_to(ROOT) else str(cfg_path),
        "seed": seed,
        "config_modules": order,
        "modules": sorted(entries.values(), key=lambda e: order.index(e["module"]) if e["module"] in order else 99),
    }
    _atomic_write(results / "kill_rates.json", json.dumps(doc, indent=2) + "\n")
    _atomic_write(results / "kill_rates.md", markdown_table(doc))


_touched: set[str] = set()  # modules this process measured or rechecked


def run_config(cfg_path: Path, only: list[str], fork: bool, recheck: bool = False) -> int:
    cfg = load_config(cfg_path)
    d = cfg.get("defaults", {})
    seed = int(d.get("seed", 0))
    results = ROOT / d.get("results", "experiments/results/mutation")
    modules = [m for m in cfg["module"] if not only or m["path"] in only]
    unknown = set(only) - {m["path"] for m in cfg["module"]}
    if unknown:
        print(f"mutants: --only {sorted(unknown)}: not in {cfg_path}", file=sys.stderr)
        return 2
    json_path = results / "kill_rates.json"
    previous = {}
    if json_path.exists():
        try:
            previous = {e["module"]: e for e in json.loads(json_path.read_text())["modules"]}
        except (OSError, ValueError, KeyError, TypeError):
            previous = {}
    command = (
        f"python tools/mutants.py --config {cfg_path.relative_to(ROOT) if cfg_path.is_relative_to(ROOT) else cfg_path}"
    )
    commit = _git_commit()
    if fork:
        preload()
    scratch = make_scratch()
    try:
        for m in modules:
            t0 = time.monotonic()
            if recheck:
                if m["path"] not in previous or previous[m["path"]].get("broken"):
                    print(f"{m['path']}: not measured yet; run it without --recheck", flush=True)
                    continue
                prev = {**previous[m["path"]], "tests": list(m["tests"])}
                print(f"{m['path']}: rechecking {len(prev.get('survivors', []))} survivors", flush=True)
                entry = recheck_survivors(
                    scratch,
                    prev,
                    timeout_s=float(m.get("timeout_s", d.get("timeout_s", 300))),
                    fork=fork,
                    log=lambda s: print(s, flush=True),
                )
                entry.update(rechecked_commit=commit, rechecked_utc=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))
                previous[m["path"]] = _classify(entry, m.get("equivalent", []))
                _touched.add(m["path"])
                _write_results(cfg_path, command, seed, cfg, previous, results)
                e = previous[m["path"]]
                print(f"{m['path']}: {e['killed']}/{e['sampled']} killed, {e['equivalent']} equivalent", flush=True)
                continue
            print(f"{m['path']}: {int(m.get('max', d.get('max', 40)))} mutants vs {' '.join(m['tests'])}", flush=True)
            entry = mutate_module(
                scratch,
                m["path"],
                list(m["tests"]),
                n=int(m.get("max", d.get("max", 40))),
                seed=seed,
                timeout_s=float(m.get("timeout_s", d.get("timeout_s", 300))),
                fork=fork,
                log=lambda s: print(s, flush=True),
            )
            entry.update(commit=commit, measured_utc=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))
            entry["wall_s"] = round(time.monotonic() - t0, 1)
            previous[m["path"]] = _classify(entry, m.get("equivalent", []))
            _touched.add(m["path"])
            _write_results(cfg_path, command, seed, cfg, previous, results)
            e = previous[m["path"]]
            print(
                f"{m['path']}: {e['killed']}/{e['sampled']} killed, {e['equivalent']} equivalent "
                f"({e['sites']} sites, {e['wall_s']} s)",
                flush=True,
            )
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"wrote {json_path.relative_to(ROOT)} and kill_rates.md")
    return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # SIGTERM and SIGINT (ignored in background jobs otherwise) unwind: the scratch copy goes, the child dies.
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    cut = argv.index("--") if "--" in argv else len(argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("module", nargs="?", type=Path)
    p.add_argument("--config", type=Path, help="TOML mapping modules to test selections (tools/mutants.toml)")
    p.add_argument("--only", action="append", default=[], metavar="MODULE", help="with --config: just this module")
    p.add_argument("--max", type=int, default=30, help="mutants to sample")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timeout", type=float, default=300.0, help="seconds per test run (a hang counts as killed)")
    p.add_argument("--recheck", action="store_true", help="with --config: rerun only the stored survivors")
    p.add_argument(
        "--fork",
        action="store_true",
        help="fork each test run from a preloaded parent (faster; some selections hang in the child: see PRELOAD)",
    )
    args = p.parse_args(argv[:cut])
    fork = args.fork and hasattr(os, "fork")
    if args.config is not None:
        return run_config(args.config.resolve(), args.only, fork, args.recheck)
    tests = argv[cut + 1 :]
    if args.module is None or not tests:
        print("usage: mutants.py MODULE [--max N] [--seed S] [--timeout S] -- PYTEST ARGS", file=sys.stderr)
        print("   or: mutants.py --config tools/mutants.toml [--only MODULE]", file=sys.stderr)
        return 2
    module = str(args.module.resolve().relative_to(ROOT))
    if fork:
        preload()
    scratch = make_scratch()
    try:
        e = mutate_module(scratch, module, tests, n=args.max, seed=args.seed, timeout_s=args.timeout, fork=fork)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if e.get("broken"):
        return 1
    print(f"{module}: {e['killed']}/{e['sampled']} mutants killed ({e['sites']} sites, {e['sampled']} sampled)")
    for s in e["survivors"]:
        print(f"  survived: line {s['line']}: {s['mutation']}: {s['source']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
