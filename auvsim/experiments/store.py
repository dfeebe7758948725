"""Result store: one atomically written JSON file per run, resume by key, failure records."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

from auvsim.atomic import atomic_write_text as _atomic_write_text

TMP_PREFIX = ".tmp-"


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
        """The run's record, or None when missing or unreadable (an unreadable one is rerun)."""
        p = self.record_path(key)
        try:
            rec = json.loads(p.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            warnings.warn(f"{p}: unreadable result file ({exc}); the run will be repeated", stacklevel=2)
            return None
        return rec if isinstance(rec, dict) and rec.get("key") == key else None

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
