"""Dataset resume verifies: damaged or missing frames are found (fast: sizes and structure, full: hashes) and re-rendered alone."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from auvsim.cli import main
from auvsim.config import load_config
from auvsim.dataset.shards import DatasetSettings, generate_dataset, parse_split
from auvsim.outdir import LOCK_NAME, FolderBusyError, OutputFolder

SMALL = ["camera.width_px=96", "camera.height_px=72"]


def _settings(out: Path, depth: str = "npy") -> DatasetSettings:
    return DatasetSettings(
        out_dir=str(out),
        frames=8,
        routes=(4,),
        split=parse_split("train=4", (4,)),
        seed=3,
        config=load_config(None, SMALL).to_dict(),
        depth=depth,
        shard_size=4,
    )


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _records(root: Path) -> list[dict]:
    return [json.loads(line) for line in (root / "metadata.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ds"
    res = generate_dataset(_settings(out), progress=False)
    assert res["complete"] and res["rendered"] == 8
    return out


@pytest.fixture
def copy(reference, tmp_path):
    out = tmp_path / "ds"
    shutil.copytree(reference, out)
    return out


def _damage(out: Path, how: str) -> int:
    """Damage the finished dataset one way; returns how many frames must be re-rendered."""
    recs = _records(out)
    if how == "delete image":
        (out / recs[1]["files"]["image"]).unlink()
        return 1
    if how == "truncate png":
        p = out / recs[2]["files"]["image"]
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
        return 1
    if how == "truncate npy":
        p = out / recs[6]["files"]["depth"]
        p.write_bytes(p.read_bytes()[:-4])
        return 1
    if how == "two frames in two shards":
        (out / recs[0]["files"]["mask"]).unlink()
        (out / recs[7]["files"]["image"]).write_bytes(b"")
        return 2
    if how == "corrupt shard line":
        p = out / "shards" / "shard_00001.jsonl"
        lines = p.read_bytes().splitlines(keepends=True)
        p.write_bytes(lines[0] + lines[1][:10] + b"\n" + lines[2] + lines[3])
        return 3  # the frames from the unreadable line on are redone
    if how == "derived files":
        (out / "metadata.jsonl").write_text("garbage")
        (out / "annotations" / "instances_train.json").unlink()
        (out / "README.md").write_text("")
        return 0
    raise AssertionError(how)


@pytest.mark.parametrize(
    "how",
    ["delete image", "truncate png", "truncate npy", "two frames in two shards", "corrupt shard line", "derived files"],
)
def test_resume_rerenders_exactly_the_damaged_frames(reference, copy, how):
    n = _damage(copy, how)
    res = generate_dataset(_settings(copy), progress=False)
    assert res["complete"] and res["rendered"] == n
    assert _files(copy) == _files(reference)


def test_same_size_overwrite_is_caught_by_the_full_check_only(reference, copy):
    recs = _records(copy)
    mask = copy / recs[3]["files"]["mask"]
    data = bytearray(mask.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, still ends with IEND: structurally whole, wrong content
    mask.write_bytes(bytes(data))
    assert generate_dataset(_settings(copy), progress=False, verify="fast")["rendered"] == 0
    assert mask.read_bytes() == bytes(data)
    res = generate_dataset(_settings(copy), progress=False, verify="full")
    assert res["rendered"] == 1
    assert _files(copy) == _files(reference)


def test_fast_check_finds_truncation_and_missing_files(reference, copy):
    _damage(copy, "truncate png")
    _damage(copy, "delete image")
    _damage(copy, "truncate npy")
    res = generate_dataset(_settings(copy), progress=False, verify="fast")
    assert res["rendered"] == 3
    assert _files(copy) == _files(reference)


def test_second_writer_is_refused_while_the_first_holds_the_folder(copy):
    with OutputFolder(copy, existing="resume"), pytest.raises(FolderBusyError, match="another auvsim process"):
        generate_dataset(_settings(copy), progress=False)
    assert (copy / LOCK_NAME).exists()
    assert generate_dataset(_settings(copy), progress=False)["complete"]  # released with its holder


def test_cli_refuses_a_non_empty_folder_without_resume_or_overwrite(reference, copy, capsys):
    argv = ["dataset", "--out", str(copy), "--frames", "8", "--routes", "4", "--split", "train=4", "--seed", "3",
            "--depth", "npy", "--shard-size", "4", "--no-progress", *[a for s in SMALL for a in ("--set", s)]]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    _damage(copy, "delete image")
    assert main([*argv, "--resume", "--verify", "fast", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rendered"] == 1
    assert _files(copy) == _files(reference)
    # --overwrite on a folder of other settings starts again
    (copy / "stray.txt").write_text("x")
    assert main([*argv[:-4], "--seed", "4", *argv[-4:], "--overwrite"]) == 0
    assert not (copy / "stray.txt").exists()
    assert json.loads((copy / "manifest.json").read_text())["seed"] == 4


def test_full_disk_is_exit_2_and_a_resume_finishes(reference, tmp_path, capsys, monkeypatch):
    """A write shim fills the disk after 3 frames; the CLI says so on one line (exit 2), --resume then completes."""
    import errno
    import os

    import auvsim.dataset.shards as shards

    out = tmp_path / "full"
    real, real_frame = shards.atomic_write_bytes, shards.write_frame_file
    budget = {"writes": 1 + 1 + 3 * 4}  # manifest, the shard file, then image + mask + class map + depth per frame

    def filling(write):
        def shim(path, data, **kw):
            if budget["writes"] <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
            budget["writes"] -= 1
            return write(path, data, **kw)

        return shim

    monkeypatch.setattr(shards, "atomic_write_bytes", filling(real))
    monkeypatch.setattr(shards, "write_frame_file", filling(real_frame))
    argv = ["dataset", "--out", str(out), "--frames", "8", "--routes", "4", "--split", "train=4", "--seed", "3",
            "--depth", "npy", "--shard-size", "4", "--no-progress", *[a for s in SMALL for a in ("--set", s)]]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "No space left on device" in err and "--resume" in err
    monkeypatch.setattr(shards, "atomic_write_bytes", real)
    monkeypatch.setattr(shards, "write_frame_file", real_frame)
    assert main([*argv, "--resume", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rendered"] == 8 - 3
    assert _files(out) == _files(reference)


def test_frames_follow_the_route_pose_sequence(reference):
    """Frame k of a route is pose k of its trajectory: a repair re-renders the same view, not a neighbour's."""
    from auvsim.dataset.generate import config_from_dict, dataset_route, route_poses

    s = _settings(reference)
    cfg = config_from_dict(s.config)
    poses = route_poses(cfg, dataset_route(cfg, 4), s.frames, s.seed)
    recs = _records(reference)
    assert [r["index"] for r in recs] == list(range(8))
    for r in recs:
        p = poses[r["index"]]
        assert r["altitude_m"] == pytest.approx(p.altitude_m, abs=1e-5)
        assert r["true_pose"]["vehicle_rpy_rad"] == pytest.approx(list(p.rpy_rad), abs=1e-5)


def test_out_of_order_line_and_old_records_without_sizes(reference, copy):
    """A shard line with the wrong index (a duplicate) ends the good part there; records written before sizes
    were stored pass the fast check on structure alone, and a full check needs their hashes."""
    p = copy / "shards" / "shard_00000.jsonl"
    lines = p.read_bytes().splitlines(keepends=True)
    p.write_bytes(lines[0] + lines[1] + lines[1] + lines[3])
    assert generate_dataset(_settings(copy), progress=False)["rendered"] == 2
    assert _files(copy) == _files(reference)
    old = [json.loads(x) for x in p.read_bytes().splitlines()]
    for r in old:
        r.pop("bytes")
    p.write_bytes(b"".join(json.dumps(r, sort_keys=True).encode() + b"\n" for r in old))
    assert generate_dataset(_settings(copy), progress=False, verify="fast")["rendered"] == 0
    for r in old:
        r.pop("sha256")
    p.write_bytes(b"".join(json.dumps(r, sort_keys=True).encode() + b"\n" for r in old))
    assert generate_dataset(_settings(copy), progress=False, verify="fast")["rendered"] == 0
    assert generate_dataset(_settings(copy), progress=False, verify="full")["rendered"] == 4
    assert _files(copy) == _files(reference)


# --- local pool: forked workers share the parent's scene, shards go to the worker holding their scene ---------

ROOT = Path(__file__).resolve().parents[1]
_CLI_ARGS = ["dataset", "--frames", "8", "--routes", "4", "--split", "train=4", "--seed", "3", "--depth", "npy",
             "--shard-size", "4", "--no-progress", "--workers", "2", *[a for s in SMALL for a in ("--set", s)]]  # fmt: skip

# Run in a fresh interpreter (this test process has opened GL, so its own pools spawn): report where scenes
# were built and which start method the pool used; `die` makes the worker of shard 1 exit as if killed.
_FRESH = """
import json, os, sys
import auvsim.dataset.generate as g
import auvsim.dataset.shards as sh
from auvsim.cli import main
parent, builds = os.getpid(), []
real_build, real_shard = g.build_scene_only, sh.run_shard
def build(*a, **k):
    print("BUILD", "parent" if os.getpid() == parent else "worker", flush=True)
    return real_build(*a, **k)
def shard(job, *a, **k):
    if sys.argv[1] == "die" and job.shard == 1:
        os._exit(9)
    return real_shard(job, *a, **k)
g.build_scene_only, sh.run_shard = build, shard
print("METHOD", sh.pool_start_method(), flush=True)
sys.exit(main(sys.argv[2:]))
"""


def _fresh(mode: str, out: Path) -> subprocess.CompletedProcess:
    import os
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-c", _FRESH, mode, *_CLI_ARGS, "--out", str(out)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


def test_forked_workers_build_the_scene_once_and_write_the_same_files(reference, tmp_path):
    out = tmp_path / "forked"
    res = _fresh("ok", out)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert "METHOD fork" in lines
    # One scene (route 4, one diameter and clutter draw), two workers: built once, before the fork.
    assert [x for x in lines if x.startswith("BUILD")] == ["BUILD parent"]
    assert _files(out) == _files(reference)


def test_a_worker_that_dies_is_one_clear_line_and_a_resume_finishes(reference, tmp_path, capsys):
    out = tmp_path / "died"
    res = _fresh("die", out)  # the timeout turns a hang into a failure
    assert res.returncode == 2
    err = [x for x in res.stderr.strip().splitlines() if x.startswith("auvsim: error")]
    assert len(err) == 1 and "worker process died" in err[0] and "shards 0, 1;" in err[0] and "--resume" in err[0]
    assert main([*_CLI_ARGS, "--out", str(out), "--resume"]) == 0
    assert _files(out) == _files(reference)


def test_pool_start_method_is_spawn_once_this_process_has_opened_gl(reference):
    import sys

    from auvsim.dataset.shards import pool_start_method

    egl = sys.modules.get("mujoco.egl")
    assert egl is not None and egl.EGL_DISPLAY is not None  # the reference fixture rendered here
    assert pool_start_method() == "spawn"


def _jobs(keys: list[tuple[int, int]]) -> list:
    """Shard jobs of (route, number of shards) scenes, in plan order."""
    from auvsim.dataset.shards import ShardJob

    s = _settings(Path("unused"))
    jobs = []
    for route, n in keys:
        for _ in range(n):
            jobs.append(ShardJob(s, len(jobs), route, "train", 4 * len(jobs), 4, 0, 4 * n, 0.02 + route / 1000))
    return jobs


def _simulate(keys: list[tuple[int, int]], workers: int, shared: bool) -> dict[int, list[int]]:
    """Run the dispatcher with workers finishing in turn; returns the routes whose scene each worker built."""
    from auvsim.dataset.shards import _Dispatcher, scene_key, shared_scenes

    work = [(j, None) for j in _jobs(keys)]
    pre = shared_scenes(work, workers) if shared else []
    plan = _Dispatcher(work, pre, keep=3)
    running = {w: plan.first() for w in range(workers)}
    built: dict[int, list[int]] = {w: [] for w in range(workers)}
    held: dict[int, set] = {w: set(pre) for w in range(workers)}
    done = 0
    while any(t is not None for t in running.values()):
        for w in range(workers):
            task = running[w]
            if task is None:
                continue
            if scene_key(task[0]) not in held[w]:
                built[w].append(task[0].route)
                held[w].add(scene_key(task[0]))
            done += 1
            plan.done(w, task[0])
            running[w] = plan.next(w, [t[0] for v, t in running.items() if v != w and t is not None])
    assert done == len(work) and not plan.todo
    return built


def test_default_split_of_two_routes_trains_on_the_first_and_tests_on_the_second():
    from auvsim.dataset.shards import default_split

    assert default_split((2, 5)) == {"train": (2,), "test": (5,)}
    assert default_split((2, 5, 1)) == {"train": (2,), "val": (5,), "test": (1,)}
    assert default_split((5, 4, 3, 2, 1)) == {"train": (1, 3, 4), "val": (2,), "test": (5,)}  # deep and shallow


def test_each_scene_is_built_by_one_worker_when_there_are_enough_scenes():
    built = _simulate([(1, 4), (2, 4), (3, 4), (4, 4)], workers=2, shared=False)
    routes = sorted(r for b in built.values() for r in b)
    assert routes == [1, 2, 3, 4]  # today's FIFO pool built every scene in both workers
    assert all(len(b) == 2 for b in built.values())


def test_a_scene_shared_by_more_workers_is_built_before_the_fork():
    from auvsim.dataset.shards import scene_key, shared_scenes

    work = [(j, None) for j in _jobs([(3, 6)])]
    assert shared_scenes(work, 2) == [scene_key(work[0][0])] and scene_key(work[0][0])[0] == 3
    assert shared_scenes(work, 1) == []
    assert shared_scenes(work[:1], 2) == []  # one shard: only one worker runs
    two = [(j, None) for j in _jobs([(3, 3), (5, 3)])]
    assert shared_scenes(two, 2) == [] and len(shared_scenes(two, 3)) == 2
    assert _simulate([(3, 6)], workers=2, shared=True) == {0: [], 1: []}


def test_an_idle_worker_steals_a_scene_only_while_two_or_more_of_its_shards_are_left():
    built = _simulate([(1, 6), (2, 1)], workers=2, shared=False)
    # Worker 1 finishes route 2's only shard first and then helps with route 1 (five shards left).
    assert built == {0: [1], 1: [2, 1]}
    built = _simulate([(1, 2), (2, 1)], workers=2, shared=False)
    assert built == {0: [1], 1: [2]}  # one shard of route 1 left: its owner renders it
