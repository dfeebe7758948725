"""Result store: one atomically written JSON file per run, resume by key, failure records."""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from pathlib import Path
from typing import Any

from auvsim.atomic import atomic_write_text as _atomic_write_text

TMP_PREFIX = ".tmp-"
STATUSES = ("ok", "failed")


def _number(lo: float | None = None, hi: float | None = None, *, integer: bool = False, null: bool = True) -> Any:
    def check(v: Any) -> str | None:
        if v is None:
            return None if null else "expected a number, got null"
        if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)):
            return f"expected {'an integer' if integer else 'a number'}, got {v!r}"
        if not math.isfinite(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
            return f"{v!r} outside [{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
        return None

    return check


def _string(v: Any) -> str | None:
    return None if v is None or isinstance(v, str) else f"expected a string, got {v!r}"


# What the report reads from an "ok" record's results: each, when present, must have this type and range
# (a hand-edited or truncated value would otherwise silently drop its cell). observation_efficiency is required.
FRACTION_MAX = 1.0 + 1e-9  # a ratio of interval lengths may exceed 1 by rounding only
RESULT_SCHEMA = {
    "observation_efficiency": _number(0.0, FRACTION_MAX, null=False),
    "return_pass_efficiency": _number(0.0, FRACTION_MAX),
    **{
        name: _number(0.0, FRACTION_MAX)
        for name in (
            "coverage_exposed",
            "return_pass_coverage_exposed",
            "detected_coverage_exposed",
            "detected_efficiency",
            "efficiency_all_cable_frac",
            "efficiency_from_camera_find_frac",
            "first_detection_arc_frac",
            "truth_in_band_frac",
            "truth_in_relative_band_frac",
            "truth_in_prior_band_frac",
        )
    },
    "distance_per_observed_m": _number(0.0),
    "time_to_first_detection_s": _number(0.0),
    "distance_m": _number(0.0),
    "n_observations": _number(0, integer=True),
    "mission_time_s": _number(0.0),
    "wall_time_s": _number(0.0),
    "end_status": _string,
}


def record_problem(rec: Any, key: str) -> str | None:
    """Why `rec` is not a valid record of run `key` (one line), or None when it is."""
    if not isinstance(rec, dict):
        return f"expected a JSON object, got {type(rec).__name__}"
    if rec.get("key") != key:
        return f"key = {rec.get('key')!r}, expected {key!r} (the file name)"
    status = rec.get("status")
    if status not in STATUSES:
        return f"status = {status!r}, expected one of {', '.join(STATUSES)}"
    if not isinstance(rec.get("labels", {}), dict):
        return f"labels = {rec.get('labels')!r}, expected an object"
    files = rec.get("files", {})
    if not isinstance(files, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and len(v) == 64 for k, v in files.items()
    ):
        return "files: expected an object of relative path -> sha256"
    cfg = rec.get("config")
    if isinstance(cfg, dict) and (why := _config_problem(cfg, key)) is not None:
        return why
    res = rec.get("results")
    if status == "failed":
        return None if res is None else "a failed record has results; expected null"
    if not isinstance(res, dict):
        return f"results = {res!r}, expected an object of metrics"
    if "observation_efficiency" not in res:
        return "results.observation_efficiency is missing"
    for name, check in RESULT_SCHEMA.items():
        if name in res and (why := check(res[name])) is not None:
            return f"results.{name}: {why}"
    return None


def _config_problem(cfg: dict, key: str) -> str | None:
    """A record's stored config must still hash to its key (a changed byte inside a string stays valid JSON)."""
    from auvsim.config import Config, apply_dict, config_hash, validate

    try:
        digest = config_hash(validate(apply_dict(Config(), cfg, source="record")))
    except Exception as exc:  # any unreadable config makes the record bad, whatever raised
        return f"config: {' '.join(str(exc).split())[:120]}"
    return None if key.endswith(f"-{digest}") else f"config hashes to {digest}, not to the key {key!r}"


def folder_digest(folder: Path) -> dict[str, str]:
    """sha256 of every file under `folder`, by relative POSIX path (sorted); {} when it does not exist."""
    out = {}
    if folder.is_dir():
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                with open(p, "rb") as fh:
                    out[p.relative_to(folder).as_posix()] = hashlib.file_digest(fh, "sha256").hexdigest()
    return out


def to_jsonable(obj: Any) -> Any:
    """`json.dumps` default: numpy scalars and arrays, paths and sets become plain JSON values."""
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (set, tuple)):
        return list(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _finite(obj: Any) -> Any:
    """NaN and inf are not JSON; store them as null so every result file stays parseable."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


def dumps(obj: Any) -> str:
    """Strict JSON text (numpy values converted, non-finite floats as null)."""
    plain = json.loads(json.dumps(obj, default=to_jsonable))
    return json.dumps(_finite(plain), indent=2, sort_keys=True, allow_nan=False)


def atomic_write_text(path: Path, text: str) -> Path:
    """Write via a temporary file in the same folder and `os.replace`, so readers never see half a file."""
    return _atomic_write_text(path, text, prefix=TMP_PREFIX)


def atomic_write_json(path: Path, obj: Any) -> Path:
    return atomic_write_text(path, dumps(obj) + "\n")


class ResultStore:
    """`<root>/runs/<key>.json` per run (status "ok" or "failed") and `<root>/runs/<key>/` for its outputs."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"

    def record_path(self, key: str) -> Path:
        return self.runs_dir / f"{key}.json"

    def run_dir(self, key: str) -> Path:
        return self.runs_dir / key

    def load(self, key: str) -> dict[str, Any] | None:
        """The run's record, or None when missing, unreadable or not valid against the record schema.

        An unreadable or invalid record is never counted: it is reported (one warning line naming the
        file) and the run is repeated, which replaces it.
        """
        p = self.record_path(key)
        try:
            rec = json.loads(p.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            warnings.warn(f"{p}: unreadable result file ({exc}); the run will be repeated", stacklevel=2)
            return None
        why = record_problem(rec, key)
        if why is not None:
            warnings.warn(f"{p}: invalid result record ({why}); the run will be repeated", stacklevel=2)
            return None
        return rec

    def outputs_problem(self, rec: dict[str, Any]) -> str | None:
        """Why the run folder of an "ok" record no longer holds the files it finished with, or None.

        Records store the sha256 of every file of their run folder; a file deleted, truncated, edited or
        added since then means the folder is not what the run produced, so the run is repeated (records
        written before the hashes were stored are trusted).
        """
        want = rec.get("files")
        if rec.get("status") != "ok" or not isinstance(want, dict):
            return None
        got = folder_digest(self.run_dir(rec["key"]))
        for name in sorted(set(want) | set(got)):
            if name not in got:
                return f"{name} is missing"
            if name not in want:
                return f"{name} was not written by the run"
            if got[name] != want[name]:
                return f"{name} changed since the run finished (sha256 differs)"
        return None

    def is_done(self, key: str) -> bool:
        rec = self.load(key)
        return rec is not None and rec.get("status") == "ok"

    def write(self, record: dict[str, Any]) -> Path:
        return atomic_write_json(self.record_path(record["key"]), record)

    def records(self) -> list[dict[str, Any]]:
        """Every readable record, sorted by key (temporary files of interrupted writes are ignored)."""
        out = []
        if not self.runs_dir.is_dir():
            return out
        for p in sorted(self.runs_dir.glob("*.json")):
            if p.name.startswith(TMP_PREFIX):
                continue
            rec = self.load(p.stem)
            if rec is not None:
                out.append(rec)
        return out

    def clean_tmp(self) -> int:
        """Remove temporary files left by a process killed while writing; returns how many."""
        n = 0
        if self.runs_dir.is_dir():
            for p in self.runs_dir.glob(f"{TMP_PREFIX}*"):
                p.unlink(missing_ok=True)
                n += 1
        return n

    def write_manifest(self, manifest: dict[str, Any]) -> Path:
        return atomic_write_json(self.root / "experiment.json", manifest)

    def read_manifest(self) -> dict[str, Any] | None:
        try:
            return json.loads((self.root / "experiment.json").read_text())
        except (OSError, ValueError):
            return None
