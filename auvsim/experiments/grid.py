"""Run specifications and experiment grids: Table III, robustness, return pass and generic key sweeps."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auvsim.config import Config, apply_dict, config_hash, read_toml, validate
from auvsim.errors import ConfigError, UserError

PATHS: tuple[int, ...] = (1, 2, 3, 4, 5)
LEVELS: tuple[str, ...] = ("low", "medium", "high")

# Robustness defaults (issue item 4): lateral shape-error slope above ~0.25 over 60-120 m wavelengths,
# and 2 % navigation drift per distance travelled.
ROBUST_SLOPE = 0.3
ROBUST_WAVELENGTHS_M = (60.0, 120.0)
ROBUST_NAV_DRIFT_FRAC = 0.02


class GridError(UserError):
    """A grid file or grid argument is invalid."""


@dataclass(frozen=True)
class RunSpec:
    """One mission of a sweep: its key, the full validated config (as a dict) and its grid labels."""

    key: str
    config: dict[str, Any]
    labels: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "config": self.config, "labels": self.labels}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> RunSpec:
        return RunSpec(key=d["key"], config=d["config"], labels=dict(d.get("labels", {})))


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"planner": {"kind": "paper"}} and {"planner.kind": "paper"} both become {"planner.kind": "paper"}."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        name = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(flatten(v, name))
        else:
            out[name] = v
    return out


def nest(flat: dict[str, Any], source: str = "grid") -> dict[str, dict[str, Any]]:
    """{"planner.kind": "paper"} -> {"planner": {"kind": "paper"}}; keys must be section.key."""
    out: dict[str, dict[str, Any]] = {}
    for k, v in flat.items():
        parts = k.split(".")
        if len(parts) != 2 or not all(parts):
            raise GridError(f"{source}: key {k!r}: expected section.key, e.g. planner.max_search_angle_deg")
        out.setdefault(parts[0], {})[parts[1]] = v
    return out


def config_from_dict(data: dict[str, Any]) -> Config:
    """Rebuild a validated Config from `Config.to_dict()` output (what workers receive)."""
    return validate(apply_dict(Config(), data, source="run spec"))


def run_key(cfg: Config) -> str:
    """Readable, unique key: path, displacement level, trial and the hash of the whole config."""
    return f"p{cfg.route.path}-{cfg.displacement.level}-t{cfg.displacement.trial}-{config_hash(cfg)}"


def make_spec(base: Config, overrides: dict[str, Any], labels: dict[str, Any], source: str = "grid") -> RunSpec:
    """Apply flat `section.key` overrides to a copy of `base`, validate, and key the run."""
    cfg = config_from_dict(base.to_dict())
    try:
        validate(apply_dict(cfg, nest(overrides, source), source=source))
    except ConfigError as exc:
        raise GridError(str(exc)) from None
    return RunSpec(key=run_key(cfg), config=cfg.to_dict(), labels=dict(labels))


def _check_axes(trials: int, paths: tuple[int, ...] | list[int], levels: tuple[str, ...] | list[str]) -> None:
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise GridError(f"trials = {trials!r}: expected an integer >= 1")
    bad_p = [p for p in paths if p not in PATHS]
    if not paths or bad_p:
        raise GridError(f"paths = {list(paths)!r}: expected a non-empty subset of 1, 2, 3, 4, 5")
    bad_l = [lv for lv in levels if lv not in LEVELS]
    if not levels or bad_l:
        raise GridError(f"levels = {list(levels)!r}: expected a non-empty subset of low, medium, high")


def sweep_grid(
    base: Config,
    *,
    sweep: dict[str, list[Any]] | None = None,
    cases: dict[str, dict[str, Any]] | None = None,
    fixed: dict[str, Any] | None = None,
    trials: int = 5,
    paths: tuple[int, ...] | list[int] = PATHS,
    levels: tuple[str, ...] | list[str] = LEVELS,
    source: str = "grid",
) -> list[RunSpec]:
    """Cartesian product: cases x swept values x paths x levels x trials, on top of `base` + `fixed`.

    `sweep` maps `section.key` to the list of values it takes; `cases` maps a case name to its own
    `section.key` overrides (labelled `case`). Labels carry path, level, trial, case and swept values.
    """
    _check_axes(trials, paths, levels)
    sweep = sweep or {}
    for k, vals in sweep.items():
        if not isinstance(vals, list) or not vals:
            raise GridError(f"{source}: sweep {k!r} = {vals!r}: expected a non-empty list of values")
    case_items: list[tuple[str | None, dict[str, Any]]] = list((cases or {}).items()) or [(None, {})]
    keys = list(sweep)
    specs: list[RunSpec] = []
    for case_name, case_over in case_items:
        for combo in itertools.product(*(sweep[k] for k in keys)):
            swept = dict(zip(keys, combo, strict=True))
            for path in paths:
                for level in levels:
                    for trial in range(trials):
                        over = {**(fixed or {}), **flatten(case_over), **swept}
                        over.update({"route.path": path, "displacement.level": level, "displacement.trial": trial})
                        labels: dict[str, Any] = {"path": path, "level": level, "trial": trial}
                        if case_name is not None:
                            labels["case"] = case_name
                        labels.update(swept)
                        specs.append(make_spec(base, over, labels, source))
    _check_unique(specs, source)
    return specs


def _check_unique(specs: list[RunSpec], source: str) -> None:
    seen: dict[str, dict[str, Any]] = {}
    for s in specs:
        if s.key in seen:
            raise GridError(
                f"{source}: runs {seen[s.key]} and {s.labels} have the same config; "
                "two grid points must differ in at least one config value"
            )
        seen[s.key] = s.labels


def table3_fixed(planner: str | None = None, detector: str | None = None, return_pass: bool = False) -> dict[str, Any]:
    """The config overrides that `--planner`, `--detector` and `--return-pass` stand for."""
    fixed: dict[str, Any] = {}
    if planner is not None:
        fixed["planner.kind"] = planner
    if detector is not None:
        fixed["detector.kind"] = detector
    if return_pass:
        fixed["planner.return_pass"] = True
    return fixed


def table3_grid(
    base: Config,
    *,
    trials: int = 5,
    paths: tuple[int, ...] | list[int] = PATHS,
    levels: tuple[str, ...] | list[str] = LEVELS,
    planner: str | None = None,
    detector: str | None = None,
    return_pass: bool = False,
) -> list[RunSpec]:
    """The paper's Table III: paths 1-5 x low/medium/high x trials 0..N-1."""
    fixed = table3_fixed(planner, detector, return_pass)
    return sweep_grid(base, fixed=fixed, trials=trials, paths=paths, levels=levels, source="table3")


def shape_std_for_slope(slope: float, wavelength_min_m: float, wavelength_max_m: float) -> float:
    """Shape-error std (m) whose RMS lateral slope is `slope` for wavelengths uniform in [min, max].

    The prior's shape error is a sum of sinusoids with wavelengths drawn uniformly in [min, max] and
    independent amplitudes, scaled to a std sigma. Its slope has RMS sigma * 2 pi * sqrt(E[1/lambda^2]),
    and for a uniform lambda E[1/lambda^2] = 1 / (min * max), so sigma = slope * sqrt(min * max) / (2 pi).
    """
    if slope <= 0 or wavelength_min_m <= 0 or wavelength_max_m < wavelength_min_m:
        raise GridError(
            f"slope = {slope!r}, wavelengths = [{wavelength_min_m!r}, {wavelength_max_m!r}]: "
            "expected slope > 0 and 0 < min <= max"
        )
    return slope * math.sqrt(wavelength_min_m * wavelength_max_m) / (2.0 * math.pi)


def robustness_cases(
    slope: float = ROBUST_SLOPE,
    wavelengths_m: tuple[float, float] = ROBUST_WAVELENGTHS_M,
    nav_drift_frac: float = ROBUST_NAV_DRIFT_FRAC,
    include_nominal: bool = False,
) -> dict[str, dict[str, Any]]:
    """Cases where the method is expected to break: a prior shape error steeper than the catenary
    envelope allows, and 2 % navigation drift (each on its own, the rest nominal)."""
    std_m = shape_std_for_slope(slope, *wavelengths_m)
    cases: dict[str, dict[str, Any]] = {}
    if include_nominal:
        cases["nominal"] = {}
    # frac = 1 lifts the fraction cap so that shape_error_max_m sets the std on every route;
    # the displacement section caps the std at the route's initial uncertainty U (1.5 m on paths 4-5).
    cases["shape"] = {
        "displacement.shape_error_frac": 1.0,
        "displacement.shape_error_max_m": round(std_m, 3),
        "displacement.shape_wavelength_min_m": float(wavelengths_m[0]),
        "displacement.shape_wavelength_max_m": float(wavelengths_m[1]),
    }
    cases["drift"] = {"vehicle.nav_drift_frac": float(nav_drift_frac)}
    return cases


def measured_shape_slopes(cfg: Config, paths: tuple[int, ...] | list[int] = PATHS, trials: int = 3) -> list[dict]:
    """RMS and max lateral slope of the prior's error relative to the truth, measured on the real priors."""
    import numpy as np

    from auvsim.routes import make_prior, reference_route, resample_polyline

    rows = []
    for path in paths:
        route = reference_route(path, cfg.route.seed, cfg.route.bend_radius_m, cfg.route.sample_spacing_m)
        rms, mx, std = [], [], []
        for trial in range(trials):
            d = config_from_dict(cfg.to_dict()).displacement
            d.trial, d.rotation_end_offset_frac = trial, 0.0  # slope of the shape term only
            prior = make_prior(route, d, cfg.run.seed)
            truth = resample_polyline(route.points_enu_m[:, :2], d.node_spacing_m)
            a = route.truth_frame.to_cable(truth)
            n_err = route.truth_frame.to_cable(prior.points_enu_m)[:, 1] - a[:, 1]
            slope = np.gradient(n_err, a[:, 0])
            rms.append(float(np.sqrt(np.mean(slope**2))))
            mx.append(float(np.max(np.abs(slope))))
            std.append(float(np.std(n_err)))
        rows.append(
            {
                "path": path,
                "shape_std_m": round(float(np.mean(std)), 3),
                "slope_rms": round(float(np.mean(rms)), 3),
                "slope_max": round(float(np.mean(mx)), 3),
            }
        )
    return rows


GRID_KEYS = ("name", "out", "trials", "paths", "levels", "base", "sweep", "cases")


@dataclass
class GridFile:
    """A parsed `--grid FILE.toml`."""

    name: str
    specs: list[RunSpec]
    out: str | None
    definition: dict[str, Any]


def load_grid_file(path: str | Path, base: Config) -> GridFile:
    """Parse a sweep grid file (see experiments/README.md) into run specs on top of `base`."""
    p = Path(path)
    data = read_toml(p, "--grid", GridError)
    src = f"--grid {p.name}"
    unknown = [k for k in data if k not in GRID_KEYS]
    if unknown:
        raise GridError(f"{src}: unknown key {unknown[0]!r} (known: {', '.join(GRID_KEYS)})")
    for tbl in ("base", "sweep", "cases"):
        if tbl in data and not isinstance(data[tbl], dict):
            raise GridError(f"{src}: {tbl!r} must be a table, got {data[tbl]!r}")
    sweep = flatten(data.get("sweep", {}))
    cases = data.get("cases", {})
    for cname, cval in cases.items():
        if not isinstance(cval, dict):
            raise GridError(f"{src}: cases.{cname} must be a table of section.key overrides, got {cval!r}")
    if not sweep and not cases:
        raise GridError(f"{src}: nothing to sweep; add a [sweep] table (section.key = [values]) or [cases.NAME]")
    specs = sweep_grid(
        base,
        sweep=sweep,
        cases={k: flatten(v) for k, v in cases.items()},
        fixed=flatten(data.get("base", {})),
        trials=data.get("trials", 5),
        paths=list(data.get("paths", PATHS)),
        levels=list(data.get("levels", LEVELS)),
        source=src,
    )
    name = str(data.get("name", p.stem))
    return GridFile(name=name, specs=specs, out=data.get("out"), definition=data)
