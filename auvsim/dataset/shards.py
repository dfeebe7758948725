"""Sharded, resumable dataset generation: plan, atomic per-frame writes, resume checks, local pool or Dask, finalisation."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from auvsim.atomic import atomic_write_bytes
from auvsim.config import config_hash
from auvsim.dataset.generate import (
    DATASET_VERSION,
    cable_diameter_for_shard,
    clutter_for_shard,
    config_from_dict,
    dataset_route,
    frame_randomization,
    has_clutter_knob,
    render_frame,
    route_poses,
    set_render_threads,
    worker_context,
)
from auvsim.dataset.randomize import RandomizationRanges
from auvsim.dataset.trajectories import TrajectoryParams
from auvsim.dataset.writer import (
    coco_dataset,
    dataset_card,
    dataset_statistics,
    json_bytes,
    sha256,
    write_frame_file,
)
from auvsim.errors import UserError
from auvsim.outdir import Existing, OutputFolder, folder_contents
from auvsim.procs import stop_pool

SPLITS = ("train", "val", "test")
FORMATS = ("coco", "yolo")  # annotation formats written at finalisation (both from metadata.jsonl)
# Frames of a route rendered in one scene (one cable diameter and clutter preset draw) before the next.
SCENE_FRAMES = 256
REFERENCE_PATHS = (1, 2, 3, 4, 5)


class DatasetError(UserError):
    """Bad dataset arguments or an output folder that cannot be resumed."""


@dataclass(frozen=True)
class DatasetSettings:
    """Everything that determines the dataset's files (workers and the scheduler do not)."""

    out_dir: str
    frames: int
    routes: tuple[int, ...]
    split: dict[str, tuple[int, ...]]
    seed: int
    config: dict[str, Any]
    depth: str = "none"
    shard_size: int = 64
    ranges: RandomizationRanges = field(default_factory=RandomizationRanges)
    formats: tuple[str, ...] = ("coco",)

    def manifest(self) -> dict[str, Any]:
        cfg = config_from_dict(self.config)
        return {
            "dataset_version": DATASET_VERSION,
            "frames": self.frames,
            "routes": list(self.routes),
            "split": {k: list(v) for k, v in self.split.items()},
            "seed": self.seed,
            "depth": self.depth,
            "shard_size": self.shard_size,
            "width_px": cfg.camera.width_px,
            "height_px": cfg.camera.height_px,
            "config_hash": config_hash(cfg),
            "config": self.config,
            "randomization": self.ranges.to_dict(),
            "trajectories": TrajectoryParams().to_dict(),
            "command": self.command(),
            "formats": list(self.formats),
        }

    def command(self) -> list[str]:
        """The equivalent command line without the output folder, so the card is the same wherever it is written."""
        split = ";".join(f"{k}={','.join(map(str, v))}" for k, v in self.split.items())
        cmd = [
            "auvsim",
            "dataset",
            "--out",
            "DIR",
            "--frames",
            str(self.frames),
            "--routes",
            ",".join(map(str, self.routes)),
        ]
        cmd += [
            "--split",
            f"'{split}'",
            "--seed",
            str(self.seed),
            "--depth",
            self.depth,
            "--shard-size",
            str(self.shard_size),
            "--format",
            ",".join(self.formats),
        ]
        return cmd


@dataclass(frozen=True)
class ShardJob:
    """One shard: consecutive frames of one route (hence one split)."""

    settings: DatasetSettings
    shard: int
    route: int
    split: str
    start: int  # global index of the shard's first frame
    count: int
    route_offset: int  # index of the first frame within its route's pose sequence
    route_frames: int
    cable_diameter_m: float
    clutter: str = ""  # scene.clutter preset of the shard ('': the config's)

    @property
    def final_path(self) -> Path:
        return Path(self.settings.out_dir) / "shards" / f"shard_{self.shard:05d}.jsonl"

    @property
    def partial_path(self) -> Path:
        return Path(self.settings.out_dir) / "shards" / f"shard_{self.shard:05d}.partial.jsonl"


def parse_routes(text: str) -> tuple[int, ...]:
    try:
        routes = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise DatasetError(f"--routes {text!r}: expected comma-separated reference paths, e.g. 1,2,3") from None
    bad = [r for r in routes if r not in REFERENCE_PATHS]
    if not routes or bad or len(set(routes)) != len(routes):
        raise DatasetError(f"--routes {text!r}: expected distinct reference paths from 1,2,3,4,5, e.g. 1,2,3")
    return routes


def default_split(routes: tuple[int, ...]) -> dict[str, tuple[int, ...]]:
    """Routes 1-5: train 1,3,4 (deep and shallow), val 2, test 5; otherwise the last routes go to test, then val."""
    if set(routes) == set(REFERENCE_PATHS):
        return {"train": (1, 3, 4), "val": (2,), "test": (5,)}
    if len(routes) == 1:
        return {"train": routes}
    if len(routes) == 2:
        return {"train": routes[:1], "test": routes[1:]}
    return {"train": routes[:-2], "val": routes[-2:-1], "test": routes[-1:]}


def parse_split(text: str, routes: tuple[int, ...]) -> dict[str, tuple[int, ...]]:
    """'train=1,3;val=2;test=4' -> {split: routes}; every route in exactly one split."""
    if not text:
        return default_split(routes)
    out: dict[str, tuple[int, ...]] = {}
    example = "e.g. 'train=1,3,4;val=2;test=5'"
    for part in (p.strip() for p in text.split(";") if p.strip()):
        name, sep, vals = part.partition("=")
        name = name.strip()
        if not sep or name not in SPLITS or name in out:
            raise DatasetError(
                f"--split {text!r}: expected distinct splits from train, val, test with routes, {example}"
            )
        try:
            out[name] = tuple(int(v) for v in vals.split(",") if v.strip())
        except ValueError:
            raise DatasetError(f"--split {text!r}: route numbers must be integers, {example}") from None
    listed = [r for v in out.values() for r in v]
    if sorted(listed) != sorted(routes) or len(set(listed)) != len(listed):
        raise DatasetError(
            f"--split {text!r}: every route of --routes {','.join(map(str, routes))} must be in exactly one split "
            "(no route may appear in two splits)"
        )
    return {k: out[k] for k in SPLITS if out.get(k)}


def parse_formats(text: str) -> tuple[str, ...]:
    """'coco,yolo' -> ('coco', 'yolo'), in FORMATS order; one-line DatasetError for anything else."""
    got = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in got if t not in FORMATS]
    if not got or bad:
        raise DatasetError(f"--format {text!r}: expected one or more of {', '.join(FORMATS)}, e.g. coco,yolo")
    return tuple(f for f in FORMATS if f in got)


def plan_shards(settings: DatasetSettings) -> list[ShardJob]:
    """Frames shared evenly over the routes (route order of --routes), each route cut into shards."""
    route_split = {r: s for s, rs in settings.split.items() for r in rs}
    clutter_knob = has_clutter_knob(config_from_dict(settings.config))
    n_routes = len(settings.routes)
    jobs: list[ShardJob] = []
    start = 0
    for i, route in enumerate(settings.routes):
        n = settings.frames // n_routes + (1 if i < settings.frames % n_routes else 0)
        offsets = list(range(0, n, settings.shard_size))
        for off in offsets:
            count = min(settings.shard_size, n - off)
            # One scene (cable diameter x clutter preset) per SCENE_FRAMES frames of a route: building a
            # cluttered scene costs seconds, so consecutive shards share it and a worker keeps it.
            block = off // SCENE_FRAMES
            d = cable_diameter_for_shard(settings.seed, route * 10007 + block, settings.ranges)
            clutter = clutter_for_shard(settings.seed, route * 10007 + block, settings.ranges) if clutter_knob else ""
            jobs.append(ShardJob(settings, len(jobs), route, route_split[route], start, count, off, n, d, clutter))
            start += count
    return jobs


def _read_records(path: Path) -> list[dict[str, Any]]:
    """JSON lines of a shard file up to the first line that is incomplete or unreadable."""
    out = []
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return out
    for line in raw.split(b"\n"):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except (json.JSONDecodeError, UnicodeDecodeError):
            break
    return out


VERIFY_MODES = ("fast", "full")
_PNG_HEAD = b"\x89PNG\r\n\x1a\n"
_PNG_TAIL = b"IEND\xaeB`\x82"


def _decodable(p: Path, size: int) -> bool:
    """Cheap structural check: a PNG's signature and IEND trailer, an NPY's header and data length."""
    with open(p, "rb") as fh:
        if p.suffix == ".png":
            head = fh.read(8)
            fh.seek(max(0, size - 8))
            return head == _PNG_HEAD and fh.read(8) == _PNG_TAIL
        if p.suffix == ".npy":
            import numpy as np

            try:
                fmt = np.lib.format
                version = fmt.read_magic(fh)
                read_header = {(1, 0): fmt.read_array_header_1_0, (2, 0): fmt.read_array_header_2_0}[version]
                shape, _, dtype = read_header(fh)
            except (ValueError, OSError, KeyError):
                return False
            return fh.tell() + int(np.prod(shape)) * dtype.itemsize == size
    return size > 0


def _file_ok(p: Path, want_size: int | None, want_hash: str | None, mode: str) -> bool:
    try:
        size = p.stat().st_size
        if want_size is not None and size != want_size:
            return False
        if mode == "full":
            return sha256(p.read_bytes()) == want_hash
        return _decodable(p, size)
    except OSError:
        return False


def _record_ok(out_dir: Path, rec: dict[str, Any], expected_index: int, mode: str = "full") -> bool:
    """A frame is complete when its record has the expected index and every file it lists is intact.

    "fast": each file exists, has its recorded size and is structurally whole (PNG trailer, NPY length);
    "full": also its SHA-256 matches the record (catches a file overwritten with other content of the same size).
    """
    if rec.get("index") != expected_index or not isinstance(rec.get("files"), dict):
        return False
    hashes = rec.get("sha256") or {}
    sizes = rec.get("bytes") or {}
    if not isinstance(hashes, dict) or not isinstance(sizes, dict):
        return False
    for key, rel in rec["files"].items():
        if not isinstance(rel, str) or (mode == "full" and key not in hashes):
            return False
        if not _file_ok(out_dir / rel, sizes.get(key), hashes.get(key), mode):
            return False
    return True


@dataclass
class ShardState:
    """What a shard has on disk: its readable records in order (at most `count`) and which of them are damaged."""

    records: list[dict[str, Any]]
    damaged: list[int]  # positions in `records` whose files are missing or damaged
    final: bool  # the shard file is the finished one (not .partial)

    def missing(self, count: int) -> int:
        return count - len(self.records) + len(self.damaged)


def shard_state(job: ShardJob, mode: str = "full") -> ShardState:
    """Read the shard file and check every frame it lists (see `_record_ok` for the modes)."""
    out_dir = Path(job.settings.out_dir)
    final = job.final_path.exists()
    recs: list[dict[str, Any]] = []
    for k, rec in enumerate(_read_records(job.final_path if final else job.partial_path)):
        if k >= job.count or not isinstance(rec, dict) or rec.get("index") != job.start + k:
            break  # a line out of order or of another layout: everything from here is redone
        recs.append(rec)
    damaged = [k for k, rec in enumerate(recs) if not _record_ok(out_dir, rec, job.start + k, mode)]
    return ShardState(recs, damaged, final)


def verified_prefix(job: ShardJob, verify_files: bool = True) -> list[dict[str, Any]]:
    """The shard's frames that are complete on disk, in order, up to the first damaged one."""
    st = shard_state(job, "full" if verify_files else "fast")
    first_bad = st.damaged[0] if st.damaged else len(st.records)
    return st.records[:first_bad]


def shard_done(job: ShardJob, mode: str = "full") -> bool:
    st = shard_state(job, mode)
    return st.final and len(st.records) == job.count and not st.damaged


def _render_into(job: ShardJob, ctx: Any, poses: list, k: int) -> dict[str, Any]:
    """Render frame k of the shard, write its files (each atomically) and return its record with sizes and hashes."""
    s = job.settings
    index = job.start + k
    fr = frame_randomization(s.seed, index, s.ranges, len(ctx.base_lamps))
    res = render_frame(
        ctx, poses[job.route_offset + k], fr, index=index, split=job.split, shard=job.shard, depth=s.depth
    )
    hashes, sizes = {}, {}
    for key, rel in res.record["files"].items():
        data = res.files[rel]
        write_frame_file(Path(s.out_dir) / rel, data)
        hashes[key] = sha256(data)
        sizes[key] = len(data)
    res.record["sha256"] = hashes
    res.record["bytes"] = sizes
    return res.record


def run_shard(
    job: ShardJob, progress: Callable[[int], None] | None = None, limit: int | None = None, verify: str = "full"
) -> int:
    """Render the shard's missing and damaged frames (at most `limit`); returns how many were rendered.

    Per new frame: files first (each via temp file + rename), then one metadata line appended and
    flushed; a frame counts only once its line is complete and its files pass the check. A damaged
    frame of an otherwise good shard is re-rendered alone (frames are deterministic given the seed).
    """
    s = job.settings
    st = shard_state(job, verify)
    if st.final and len(st.records) == job.count and not st.damaged:
        return 0
    budget = st.missing(job.count) if limit is None else min(limit, st.missing(job.count))
    if budget <= 0:
        return 0
    if st.final:  # a finished shard that failed the check is unfinished until it is repaired
        os.replace(job.final_path, job.partial_path)
    ctx = worker_context(s.config, job.route, job.cable_diameter_m, s.seed, job.clutter or None)
    poses = route_poses(ctx.cfg, ctx.route, job.route_frames, s.seed)
    recs = list(st.records)
    rendered = 0
    for k in st.damaged[:budget]:
        recs[k] = _render_into(job, ctx, poses, k)
        rendered += 1
        if progress is not None:
            progress(1)
    if rendered < len(st.damaged):  # out of budget with damaged frames left: keep only what is whole
        recs = recs[: st.damaged[rendered]]
    atomic_write_bytes(job.partial_path, b"".join(json_bytes(r) for r in recs))
    todo = min(job.count - len(recs), budget - rendered)
    if todo > 0:
        with open(job.partial_path, "ab") as f:
            for k in range(len(recs), len(recs) + todo):
                f.write(json_bytes(_render_into(job, ctx, poses, k)))
                f.flush()
                if progress is not None:
                    progress(1)
            os.fsync(f.fileno())
        rendered += todo
    if len(recs) + max(todo, 0) == job.count:
        os.replace(job.partial_path, job.final_path)
    return rendered


def _run_shard_task(job: ShardJob, limit: int | None = None, verify: str = "full") -> tuple[int, int, int]:
    """Process-pool / Dask entry point (module level, so spawn and Dask can pickle it): shard, frames, worker pid."""
    return job.shard, run_shard(job, None, limit, verify), os.getpid()


def _pool_worker_init(owner_pid: int, render_threads: int | None = None) -> None:
    """Pool worker start-up: die with the parent, one-line warnings, llvmpipe's threads before the first GL context."""
    import signal

    from auvsim.cli import install_one_line_warnings
    from auvsim.procs import die_with_parent, ignore_sigint

    die_with_parent(owner_pid)  # never a renderer left writing frames after its parent is gone
    ignore_sigint()
    # A forked worker inherits the CLI's SIGTERM-as-interrupt handler: stopping the pool (terminate) must end
    # it quietly, as it ends a spawned one, not print a traceback from the middle of a frame.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    install_one_line_warnings()
    set_render_threads(render_threads)
    # One core per worker: OpenCV's own thread pool (a thread per core by default) would make the workers
    # compete for the cores they share; the numba kernels are serial and llvmpipe's threads are set above.
    import cv2

    cv2.setNumThreads(1)


def prepare_output(settings: DatasetSettings) -> None:
    """Create the folder and manifest, or check that an existing one was made with the same settings."""
    out = Path(settings.out_dir)
    manifest = json.loads(json_bytes(settings.manifest()))  # tuples become lists, as in the file
    mpath = out / "manifest.json"
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise DatasetError(
                f"--out {str(out)!r}: manifest.json is corrupt; pass --overwrite to start again or choose another folder"
            ) from None
        # The annotation formats are written from metadata.jsonl at the end: a resume may add or drop one.
        free = {"formats", "command"}
        diff = sorted(k for k in set(old) | set(manifest) if k not in free and old.get(k) != manifest.get(k))
        if diff:
            raise DatasetError(
                f"--out {str(out)!r}: holds a dataset made with different settings ({', '.join(diff)}); "
                "rerun with the same settings to resume, or choose another folder"
            )
    elif folder_contents(out):
        raise DatasetError(f"--out {str(out)!r}: folder exists, is not empty and has no manifest.json; choose another")
    atomic_write_bytes(mpath, json_bytes(manifest))
    # Temporary files of an interrupted write are never part of the dataset.
    for tmp in out.rglob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def finalize(settings: DatasetSettings, jobs: list[ShardJob]) -> dict[str, Any]:
    """metadata.jsonl, COCO files per split, statistics and the dataset card, from the completed shards."""
    out = Path(settings.out_dir)
    records = [r for job in jobs for r in _read_records(job.final_path)]
    records.sort(key=lambda r: r["index"])
    atomic_write_bytes(out / "metadata.jsonl", b"".join(json_bytes(r) for r in records))
    if "coco" in settings.formats:
        for split in settings.split:
            coco = coco_dataset(records, split, f"auvsim synthetic cable dataset, {split} split")
            atomic_write_bytes(out / "annotations" / f"instances_{split}.json", json_bytes(coco))
    stats = dataset_statistics(records)
    _warn_missing_kinds(stats)
    if "yolo" in settings.formats:
        from auvsim.dataset.yolo import write_yolo

        stats["yolo_polygons"] = write_yolo(out, records, [s for s in SPLITS if s in settings.split])
    atomic_write_bytes(out / "stats.json", json_bytes(stats))
    atomic_write_bytes(out / "README.md", dataset_card(settings.manifest(), stats).encode())
    return stats


def _warn_missing_kinds(stats: dict[str, Any]) -> None:
    """One warning per split that lacks a frame kind (its routes had fewer frames than there are kinds)."""
    import warnings

    from auvsim.dataset.trajectories import KINDS

    for split, s in stats["splits"].items():
        missing = [k for k in KINDS if k not in s["kinds"]]
        if missing:
            warnings.warn(
                f"split {split} has no {', '.join(missing)} frames ({s['frames']} frames over routes "
                f"{','.join(map(str, s['routes']))}); give each route at least {len(KINDS)} frames (--frames)",
                stacklevel=2,
            )


def generate_dataset(
    settings: DatasetSettings,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    limit: int | None = None,
    render_threads: int | None = None,
    verify: str = "full",
    existing: Existing = "resume",
) -> dict[str, Any]:
    """Generate (or resume) the dataset; `limit` caps the frames rendered in this call (rerun to continue).

    The folder is locked while this runs (a second writer gets a `FolderBusyError`). `existing` says what a
    non-empty folder means: "resume" (continue it: every finished frame is checked, `verify` "fast" or
    "full", see `_record_ok`, and damaged ones are rendered again), "overwrite" (emptied first) or "new"
    (refused). `render_threads` sets llvmpipe's rasteriser threads (LP_NUM_THREADS) in each local worker;
    None keeps the environment's value or the default 0 (see `set_render_threads`); files do not depend on it.
    `workers` > 1: a local pool, forked where that is safe (`pool_start_method`), after building the scenes
    that several workers share (`shared_scenes`); files do not depend on the number of workers either.
    Returns {'rendered': frames rendered now, 'complete': bool, 'stats': ... when complete}.
    """
    if settings.frames < 1:
        raise DatasetError(f"--frames {settings.frames}: expected at least 1")
    if verify not in VERIFY_MODES:
        raise DatasetError(f"--verify {verify!r}: expected one of {', '.join(VERIFY_MODES)}")
    with OutputFolder(settings.out_dir, existing=existing):
        return _generate_locked(settings, workers, scheduler, progress, limit, verify, render_threads)


def _generate_locked(
    settings: DatasetSettings,
    workers: int,
    scheduler: str | None,
    progress: bool,
    limit: int | None,
    verify: str,
    render_threads: int | None = None,
) -> dict[str, Any]:
    from tqdm import tqdm

    prepare_output(settings)
    jobs = plan_shards(settings)
    for r in settings.routes:  # fail fast on a bad route before any worker starts
        dataset_route(config_from_dict(settings.config), r)
    states = {j.shard: shard_state(j, verify) for j in jobs}
    pending = [j for j in jobs if not (states[j.shard].final and states[j.shard].missing(j.count) == 0)]
    done_frames = settings.frames - sum(states[j.shard].missing(j.count) for j in pending)
    budget = limit
    rendered = 0
    bar = tqdm(total=settings.frames, initial=done_frames, unit="frame", disable=not progress, desc="dataset")
    try:
        if scheduler:
            rendered = _run_dask(pending, scheduler, bar, budget, verify)
        elif workers > 1 and len(pending) > 1:
            rendered = _run_pool(pending, workers, bar, budget, verify, render_threads)
        else:
            set_render_threads(render_threads)
            for job in pending:
                if budget is not None and rendered >= budget:
                    break
                rendered += run_shard(job, bar.update, None if budget is None else budget - rendered, verify)
    finally:
        bar.close()
        if not scheduler and workers <= 1:
            from auvsim.dataset.generate import release_worker_context

            release_worker_context()
    # The frames rendered now were hashed as they were written: a structural check suffices here.
    complete = all(shard_done(j, "fast") for j in jobs)
    result: dict[str, Any] = {"rendered": rendered, "complete": complete, "out": settings.out_dir}
    if complete:
        result["stats"] = finalize(settings, jobs)
    return result


def _split_budget(pending: list[ShardJob], budget: int | None) -> list[tuple[ShardJob, int | None]]:
    """Per-shard frame limits that add up to the budget (in shard order), or no limits."""
    if budget is None:
        return [(j, None) for j in pending]
    out = []
    left = budget
    for j in pending:
        if left <= 0:
            break
        need = shard_state(j, "fast").missing(j.count)
        out.append((j, min(need, left)))
        left -= min(need, left)
    return out


class WorkerDiedError(DatasetError):
    """A local worker process died (killed, out of memory or crashed); finished frames are kept."""


def scene_key(job: ShardJob) -> tuple[int, float, str | None]:
    """What a worker's scene depends on within one dataset: shards with the same key share a built scene."""
    return (job.route, job.cable_diameter_m, job.clutter or None)


def pool_start_method() -> str:
    """'fork' where forking is safe, else 'spawn'.

    A forked worker inherits the scenes the parent built (copy-on-write) instead of importing everything and
    building its scene again (seconds each). That is safe only while this process holds no GL state: an
    EGL display or OSMesa context would be shared with the children. The dataset's parent never renders; a
    process that did (a 1-worker run earlier in the same interpreter, a test session) gets spawn.
    """
    import multiprocessing as mp
    import sys

    if "fork" not in mp.get_all_start_methods():
        return "spawn"
    egl = sys.modules.get("mujoco.egl")
    if egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None:
        return "spawn"
    if "mujoco.osmesa" in sys.modules:
        return "spawn"
    return "fork"


def shared_scenes(work: list[tuple[ShardJob, int | None]], workers: int) -> list[tuple[int, float, str | None]]:
    """Scenes worth building once in the parent before forking: those that more workers would need than build them.

    With fewer distinct scenes than workers, some workers must share a scene: building it in each of them
    costs every one of them the build, in parallel; building it once before the fork costs it once and the
    workers start rendering at once. With as many scenes as workers or more, each worker builds its own, in
    parallel, and the parent building them in turn would only delay the start.
    """
    keys = list(dict.fromkeys(scene_key(j) for j, _ in work))
    return keys if 0 < len(keys) < min(workers, len(work)) else []


class _Dispatcher:
    """Hands shards to pool workers so that a worker keeps rendering the scenes it already holds.

    Exactly one task per worker is in flight, so the task submitted when one finishes goes to the worker that
    just became idle (the others are busy). Next for a worker: a shard of a scene it holds; else of a scene no
    worker holds yet; else one of another worker's scenes with at least two shards left (building a scene
    costs about as much as rendering a shard, so stealing a last shard gains nothing). Which worker renders a
    shard changes only the speed: frames are deterministic given the seed.
    """

    def __init__(self, work: list[tuple[ShardJob, int | None]], shared: list[tuple], keep: int) -> None:
        self.todo = list(work)
        self.shared = set(shared)  # built before the fork: every worker holds them
        self.keep = keep  # scenes a worker's context cache keeps
        self.held: dict[int, list[tuple]] = {}  # worker pid -> scene keys, most recent last
        self.claimed: set[tuple] = set(self.shared)  # scenes some worker holds or is building

    def _take(self, pred: Callable[[ShardJob], bool]) -> tuple[ShardJob, int | None] | None:
        for i, (job, _lim) in enumerate(self.todo):
            if pred(job):
                return self.todo.pop(i)
        return None

    def first(self) -> tuple[ShardJob, int | None] | None:
        """A task for a worker not heard from yet: a scene nobody builds yet, if any."""
        got = self._take(lambda j: scene_key(j) in self.shared or scene_key(j) not in self.claimed)
        got = got or self._take(lambda j: True)
        if got is not None:
            self.claimed.add(scene_key(got[0]))
        return got

    def done(self, pid: int, job: ShardJob) -> None:
        keys = [k for k in self.held.get(pid, []) if k != scene_key(job)] + [scene_key(job)]
        self.held[pid] = keys[-self.keep :]
        self.claimed = set(self.shared).union(*self.held.values())

    def next(self, pid: int, in_flight: list[ShardJob]) -> tuple[ShardJob, int | None] | None:
        mine = set(self.held.get(pid, [])) | self.shared
        busy = self.claimed | {scene_key(j) for j in in_flight}
        left: dict[tuple, int] = {}
        for j, _ in self.todo:
            left[scene_key(j)] = left.get(scene_key(j), 0) + 1
        got = (
            self._take(lambda j: scene_key(j) in mine)
            or self._take(lambda j: scene_key(j) not in busy)
            or self._take(lambda j: left[scene_key(j)] >= 2)
        )
        if got is not None:
            self.claimed.add(scene_key(got[0]))
        return got


def _run_pool(
    pending: list[ShardJob],
    workers: int,
    bar: Any,
    budget: int | None,
    verify: str = "full",
    render_threads: int | None = None,
) -> int:
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    from auvsim.dataset.generate import CONTEXT_CACHE_SIZE, prebuild_scenes, release_prebuilt_scenes

    work = _split_budget(pending, budget)
    if not work:
        return 0
    workers = min(workers, len(work))
    method = pool_start_method()
    # Forked workers inherit the scenes built here; spawned ones build every scene themselves.
    shared = shared_scenes(work, workers) if method == "fork" else []
    s = work[0][0].settings
    rendered = 0
    pool = None
    try:
        prebuild_scenes(s.config, s.seed, shared)
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=get_context(method),
            initializer=_pool_worker_init,
            initargs=(os.getpid(), render_threads),
        )
        plan = _Dispatcher(work, shared, CONTEXT_CACHE_SIZE)
        futs: dict[Any, ShardJob] = {}
        for _ in range(workers):
            task = plan.first()
            if task is not None:
                futs[pool.submit(_run_shard_task, task[0], task[1], verify)] = task[0]
        # All workers exist now (a fork pool starts them at the first submit): the scenes are theirs.
        release_prebuilt_scenes()
        while futs:
            finished, _ = wait(futs, return_when=FIRST_COMPLETED)
            for fut in finished:
                job = futs.pop(fut)
                try:
                    _, n, pid = fut.result()
                except BrokenProcessPool:
                    # The pool cannot say which worker died: name every shard that was being rendered.
                    shards = ", ".join(str(j.shard) for j in sorted([job, *futs.values()], key=lambda j: j.shard))
                    raise WorkerDiedError(
                        f"a dataset worker process died (killed, out of memory or crashed) while rendering "
                        f"shards {shards}; finished frames are kept: rerun the same command with --resume"
                    ) from None
                rendered += n
                bar.update(n)
                plan.done(pid, job)
                task = plan.next(pid, list(futs.values()))
                if task is not None:
                    futs[pool.submit(_run_shard_task, task[0], task[1], verify)] = task[0]
            if not futs and plan.todo:  # the rest was left for stealing that never came: hand it out
                for _ in range(workers):
                    task = plan.first()
                    if task is not None:
                        futs[pool.submit(_run_shard_task, task[0], task[1], verify)] = task[0]
    except BaseException:
        release_prebuilt_scenes()
        if pool is not None:
            stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return rendered


def _run_dask(pending: list[ShardJob], address: str, bar: Any, budget: int | None, verify: str = "full") -> int:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise DatasetError("--scheduler needs dask.distributed: pip install 'auvsim[cluster]'") from None
    try:
        client = Client(address, timeout="20s")
    except OSError as exc:
        raise DatasetError(f"--scheduler {address!r}: cannot connect ({exc}); expected e.g. tcp://host:8786") from None
    rendered = 0
    try:
        work = _split_budget(pending, budget)
        futs = client.map(
            _run_shard_task, [j for j, _ in work], [lim for _, lim in work], [verify] * len(work), pure=False
        )
        for fut in dask_completed(futs):
            _, n, _ = fut.result()
            rendered += n
            bar.update(n)
    finally:
        client.close()
    return rendered
