"""Mission logs: typed trajectory records, the MissionLog, rows streamed to disk, posterior snapshots as changes.

Snapshots (`PosteriorSnapshots`): the first record holds every station; each later one only the stations
whose value moved by more than `SNAPSHOT_TOLERANCE_M` since the last value stored for them, as base64
little-endian uint32 indices and float32 values. Storing every station of every snapshot grew as the
square of the route (a 10 km mission: ~500 snapshots x 10^4 stations x 4 fields). `read_snapshots` rebuilds
full records.

Streams (`RunStreams`): trajectory, observation and snapshot rows are appended (and flushed) to
``<name>.partial`` files in the run folder while the mission runs, so a killed mission keeps what it logged;
`finish` moves each onto its final name with one `os.replace` (readers see no file or the whole one).
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import IO, Any

import numpy as np

from auvsim.types import Detection, NavEstimate, Posterior, TruthState

SNAPSHOT_FIELDS = ("normal_mean_m", "normal_sigma_m", "relative_sigma_m")
# Smaller than the 1e-5 m the full snapshots were rounded to; float32 adds < 1e-7 relative on top.
SNAPSHOT_TOLERANCE_M = 1e-5


def _b64(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _unb64(s: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype=dtype)


class PosteriorSnapshots:
    """Append-only posterior snapshots kept as changes; iterating yields full snapshots (numpy arrays)."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.records: list[dict[str, Any]] = []
        self._last: dict[str, np.ndarray] = {}
        self._stream = stream

    def append(self, snap: dict[str, Any]) -> None:
        """Add one `CableMapper.snapshot()`; only the stations that changed are kept."""
        rec: dict[str, Any] = {k: v for k, v in snap.items() if k not in SNAPSHOT_FIELDS and k != "along_m"}
        if not self._last:
            rec["along_m"] = np.asarray(snap["along_m"], float).round(4).tolist()
        for name in SNAPSHOT_FIELDS:
            new = np.asarray(snap[name], np.float64)
            last = self._last.get(name)
            if last is None or len(last) != len(new):
                idx = np.arange(len(new))
                self._last[name] = new.astype(np.float32)
            else:
                idx = np.flatnonzero(np.abs(new - last) > SNAPSHOT_TOLERANCE_M)
                self._last[name][idx] = new[idx]
            rec[name] = {"n": len(new), "idx": _b64(idx, "<u4"), "val": _b64(new[idx], "<f4")}
        self.records.append(rec)
        if self._stream is not None:
            self._stream.write(json.dumps(rec) + "\n")
            self._stream.flush()

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(expand_snapshots(self.records))

    def jsonl(self) -> str:
        return "".join(json.dumps(r) + "\n" for r in self.records)


def expand_snapshots(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Full snapshots (every station, numpy arrays) from change records."""
    out: list[dict[str, Any]] = []
    state: dict[str, np.ndarray] = {}
    along: list[float] = []
    for rec in records:
        full = {k: v for k, v in rec.items() if k not in SNAPSHOT_FIELDS}
        along = rec.get("along_m", along)
        full["along_m"] = np.asarray(along, float)
        for name in SNAPSHOT_FIELDS:
            d = rec[name]
            if name not in state or len(state[name]) != d["n"]:
                state[name] = np.zeros(d["n"], np.float32)
            state[name][_unb64(d["idx"], "<u4")] = _unb64(d["val"], "<f4")
            full[name] = state[name].astype(np.float64)
        out.append(full)
    return out


def read_snapshots(path: str | Path) -> list[dict[str, Any]]:
    """The full snapshots of a run folder's ``posterior_snapshots.jsonl`` (or its ``.partial`` of a killed run)."""
    lines = Path(path).read_text().splitlines()
    recs = []
    for ln in lines:
        try:
            recs.append(json.loads(ln))
        except json.JSONDecodeError:
            break  # a killed mission may leave half a last line
    return expand_snapshots(recs)


class RunStreams:
    """Line-buffered ``.partial`` files of a run folder, moved onto their final names by `finish`."""

    NAMES = ("trajectory.csv", "observations.csv", "posterior_snapshots.jsonl")

    def __init__(self, out_dir: str | Path, headers: dict[str, str]) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.files: dict[str, IO[str]] = {}
        for name in self.NAMES:
            fh = open(self.partial(name), "w", buffering=1)  # closed in finish / close
            if name in headers:
                fh.write(headers[name] + "\n")
            self.files[name] = fh

    def partial(self, name: str) -> Path:
        return self.out_dir / f"{name}.partial"

    def write_row(self, name: str, row: str) -> None:
        self.files[name].write(row + "\n")

    def close(self) -> None:
        for fh in self.files.values():
            if not fh.closed:
                fh.close()

    def finish(self) -> None:
        """Flush, fsync and move every stream onto its final name."""
        for name, fh in self.files.items():
            if not fh.closed:
                fh.flush()
                os.fsync(fh.fileno())
                fh.close()
            os.replace(self.partial(name), self.out_dir / name)


@dataclass(frozen=True)
class TrajectoryRecord:
    """One camera frame of the trajectory: truth and estimate side by side (one row of trajectory.csv)."""

    t_s: float
    true_x_m: float
    true_y_m: float
    true_z_m: float
    true_yaw_rad: float
    true_altitude_m: float
    est_x_m: float
    est_y_m: float
    est_z_m: float
    est_yaw_rad: float
    est_altitude_m: float
    cov_xx_m2: float
    cov_xy_m2: float
    cov_yy_m2: float
    mode: str
    detected: int

    @classmethod
    def from_states(cls, truth: TruthState, nav: NavEstimate, mode: str, detected: bool) -> TrajectoryRecord:
        tp, npos, c = truth.position_enu_m, nav.position_enu_m, nav.position_cov_m2
        return cls(
            float(truth.t_s), float(tp[0]), float(tp[1]), float(tp[2]), float(truth.rpy_rad[2]),
            float(truth.altitude_m), float(npos[0]), float(npos[1]), float(npos[2]), float(nav.rpy_rad[2]),
            float(nav.altitude_m), float(c[0, 0]), float(c[0, 1]), float(c[1, 1]), str(mode), int(detected),
        )  # fmt: skip


TRAJECTORY_FIELDS = tuple(f.name for f in fields(TrajectoryRecord))
TRAJECTORY_COLUMNS = ",".join(TRAJECTORY_FIELDS)
OBSERVATION_COLUMNS = ("t_s", "x_m", "y_m", "cov_xx_m2", "cov_xy_m2", "cov_yy_m2", "confidence")


@dataclass
class MissionLog:
    """Everything a mission records; written to the run folder at the end."""

    trajectory: list[TrajectoryRecord] = field(default_factory=list)
    observations: list[dict] = field(default_factory=list)
    snapshots: PosteriorSnapshots = field(default_factory=PosteriorSnapshots)  # changes only (mission/log.py)
    observed_m: list[np.ndarray] = field(default_factory=list)
    observed_return_m: list[np.ndarray] = field(default_factory=list)
    detected_m: list[np.ndarray] = field(default_factory=list)  # truth arcs the detections lay on
    first_observation_m: float | None = None
    first_observation_t_s: float | None = None
    first_camera_observation_m: float | None = None  # the camera's own first true detection (any tracker aside)
    first_posterior: Posterior | None = None
    n_detections: int = 0
    n_true_detections: int = 0
    n_frames_cable_in_view: int = 0

    def trajectory_columns(self, *names: str) -> np.ndarray:
        """(N, len(names)) float array of the named `TrajectoryRecord` fields, one row per frame."""
        if not self.trajectory:
            return np.zeros((0, len(names)))
        return np.array([[getattr(r, n) for n in names] for r in self.trajectory], float)


def trajectory_row(r: TrajectoryRecord) -> str:
    return ",".join(csv_cell(getattr(r, n)) for n in TRAJECTORY_FIELDS)


def csv_cell(v: Any) -> str:
    if isinstance(v, float | np.floating):
        return f"{float(v):.6g}"
    return str(v)


class VideoWriter:
    """MP4 of the camera stream with the detection drawn on it."""

    def __init__(self, path: Path, fps: float) -> None:
        import imageio.v2 as imageio

        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        # Written under a hidden name and renamed when the mission ends: no half video under the real name.
        self.tmp_path = path.with_name(f".{path.stem}.partial{path.suffix}")
        self.writer = imageio.get_writer(
            str(self.tmp_path), fps=max(fps, 1.0), codec="libx264", quality=4, macro_block_size=8
        )

    def add(self, rgb: np.ndarray, det: Detection | None, mode: str) -> None:
        import cv2

        img = np.ascontiguousarray(rgb)
        if det is not None and det.line_px is not None:
            p0, p1 = (tuple(int(v) for v in det.line_px[0]), tuple(int(v) for v in det.line_px[1]))
            cv2.line(img, p0, p1, (255, 40, 40), 2)
        cv2.putText(img, mode, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1)
        self.writer.append_data(img)

    def close(self, keep: bool = True) -> None:
        self.writer.close()
        if keep:
            os.replace(self.tmp_path, self.path)
        else:
            self.tmp_path.unlink(missing_ok=True)
