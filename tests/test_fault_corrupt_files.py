"""Fault injection (slow): every kind of file the project writes, damaged; the rerun ends with exactly the files of
an uninterrupted run, or exits 2 with one error line where it cannot go on (a config it cannot read)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_fault_injection import ENV, snapshot

from auvsim.outdir import LOCK_NAME

pytestmark = pytest.mark.slow


def _run(cmd, cwd=None, timeout=900):
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=timeout, cwd=cwd)


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "garbage":
        path.write_bytes(np.random.default_rng(0).integers(0, 256, max(16, len(data)), dtype=np.uint8).tobytes())
    elif how == "flip":  # one byte changed: same size, still often decodable
        i = len(data) // 2
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x5A]) + data[i + 1 :])
    elif how == "delete":
        path.unlink()
    else:
        raise ValueError(how)


def _one_error_line(proc) -> str:
    errors = [x for x in proc.stderr.splitlines() if x.startswith("auvsim: error:")]
    assert proc.returncode == 2, f"exit {proc.returncode}, expected 2: {proc.stderr}"
    assert "Traceback" not in proc.stderr and len(errors) == 1, proc.stderr
    return errors[0]


# --- experiment: records, run folders, manifest, report, lock, temp files --------------------------------

EXPERIMENT = [sys.executable, "-m", "auvsim", "experiment", "table3", "--trials", "1", "--paths", "1,2",
              "--workers", "2", "--run-fn", "test_experiments_fakes:file_mission", "--no-progress",
              "--no-figures", "--set", "run.time_limit_s=10"]  # fmt: skip


@pytest.fixture(scope="module")
def experiment_ref(tmp_path_factory):
    ref = tmp_path_factory.mktemp("exp") / "ref"
    proc = _run([*EXPERIMENT, "--out", str(ref)])
    assert proc.returncode == 0, proc.stderr
    return ref, snapshot(ref)


def _a_record(root: Path) -> Path:
    return sorted(p for p in (root / "runs").glob("*.json"))[1]


def _a_run_file(root: Path) -> Path:
    return sorted((root / "runs").glob("*/track.csv"))[2]


EXPERIMENT_CASES = {
    "record truncated": (_a_record, "truncate"),
    "record empty": (_a_record, "empty"),
    "record garbage": (_a_record, "garbage"),
    "record flipped byte": (_a_record, "flip"),
    "record deleted": (_a_record, "delete"),
    "run file truncated": (_a_run_file, "truncate"),
    "run file flipped byte": (_a_run_file, "flip"),
    "run file deleted": (_a_run_file, "delete"),
    "manifest garbage": (lambda r: r / "experiment.json", "garbage"),
    "report csv truncated": (lambda r: r / "report" / "summary.csv", "truncate"),
    "report json garbage": (lambda r: r / "report" / "paper_comparison.json", "garbage"),
    "report md deleted": (lambda r: r / "report" / "tables.md", "delete"),
    "lock file garbage": (lambda r: r / LOCK_NAME, "garbage"),
}


@pytest.mark.parametrize("case", sorted(EXPERIMENT_CASES))
def test_experiment_resume_repairs_a_damaged_file(experiment_ref, tmp_path, case):
    ref, want = experiment_ref
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    pick, how = EXPERIMENT_CASES[case]
    _damage(pick(out), how)
    proc = _run([*EXPERIMENT, "--out", str(out), "--resume"])
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert all(x.startswith("auvsim: ") for x in proc.stderr.splitlines()), proc.stderr  # warnings are one line
    got = snapshot(out)
    assert sorted(got) == sorted(want), f"{case}: files differ"
    assert got == want, f"{case}: contents differ"


def test_experiment_resume_drops_temp_files_and_a_stray_file_in_a_run_folder(experiment_ref, tmp_path):
    ref, want = experiment_ref
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    (out / "runs" / ".tmp-p1-low-t0-x.json.abc.tmp").write_text('{"half": ')
    stray = _a_run_file(out).parent / "stray.png"
    stray.write_bytes(b"\x89PNG not from the run")
    proc = _run([*EXPERIMENT, "--out", str(out), "--resume"])
    assert proc.returncode == 0, proc.stderr
    assert snapshot(out) == want


# --- dataset: frames (PNG image, mask, depth, class map), metadata, shards, COCO, manifest, stats, lock -------

DATASET = [sys.executable, "-m", "auvsim", "dataset", "--frames", "6", "--routes", "4,5", "--split",
           "train=4;test=5", "--depth", "png", "--shard-size", "3", "--workers", "2", "--no-progress",
           "--set", "camera.width_px=96", "--set", "camera.height_px=72"]  # fmt: skip


@pytest.fixture(scope="module")
def dataset_ref(tmp_path_factory):
    ref = tmp_path_factory.mktemp("ds") / "ref"
    proc = _run([*DATASET, "--out", str(ref)])
    assert proc.returncode == 0, proc.stderr
    return ref, snapshot(ref)


def _first(pattern):
    return lambda root: sorted(root.glob(pattern))[0]


DATASET_CASES = {
    "image truncated": (_first("*/images/*.png"), "truncate"),
    "image flipped byte": (_first("*/images/*.png"), "flip"),
    "mask garbage": (_first("*/masks/*.png"), "garbage"),
    "depth deleted": (_first("*/depth/*.png"), "delete"),
    "class map empty": (_first("*/classes/*.png"), "empty"),
    "metadata truncated": (lambda r: r / "metadata.jsonl", "truncate"),
    "shard truncated": (_first("shards/*.jsonl"), "truncate"),
    "shard garbage": (_first("shards/*.jsonl"), "garbage"),
    "coco json garbage": (_first("annotations/*.json"), "garbage"),
    "coco json deleted": (_first("annotations/*.json"), "delete"),
    "stats deleted": (lambda r: r / "stats.json", "delete"),
    "manifest truncated": (lambda r: r / "manifest.json", "truncate"),
    "readme deleted": (lambda r: r / "README.md", "delete"),
    "lock file garbage": (lambda r: r / LOCK_NAME, "garbage"),
}


@pytest.mark.parametrize("case", sorted(DATASET_CASES))
def test_dataset_resume_repairs_a_damaged_file(dataset_ref, tmp_path, case):
    ref, want = dataset_ref
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    pick, how = DATASET_CASES[case]
    _damage(pick(out), how)
    proc = _run([*DATASET, "--out", str(out), "--resume"])
    if proc.returncode == 2:  # it may refuse a folder it cannot trust, in one line, naming the file
        line = _one_error_line(proc)
        assert "manifest" in case and "manifest.json" in line, line
        return
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    got = snapshot(out)
    assert sorted(got) == sorted(want), f"{case}: files differ"
    assert got == want, f"{case}: contents differ"


# --- run: results.json and the other run files, and the cable mesh cache ----------------------------------

# A whole-scene build (scene.tile_length_m = 0) is the path that reads and writes the cable mesh cache: the
# tiled default builds each tile's meshes in memory, and an oracle mission compiles no render model at all.
RUN = [sys.executable, "-m", "auvsim", "run", "--no-progress", "--set", "run.time_limit_s=10", "--set",
       "route.path=1", "--set", "camera.width_px=64", "--set", "camera.height_px=48",
       "--set", "scene.tile_length_m=0"]  # fmt: skip


@pytest.fixture(scope="module")
def run_ref(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("run")
    proc = _run([*RUN, "--out", "ref"], cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    cache = sorted((cwd / "cable_meshes").glob("*"))
    assert cache, "the run wrote no mesh cache entry"
    return cwd, snapshot(cwd / "ref")


@pytest.mark.parametrize("how", ["truncate", "garbage", "delete"])
def test_a_damaged_run_folder_is_refused_then_redone_whole(run_ref, how):
    cwd, want = run_ref
    out = cwd / f"damaged-{how}"
    shutil.copytree(cwd / "ref", out)
    _damage(out / "results.json", how)
    line = _one_error_line(_run([*RUN, "--out", out.name], cwd=cwd))
    assert "not empty" in line or "incomplete" in line, line
    proc = _run([*RUN, "--out", out.name, "--overwrite"], cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert snapshot(out) == want


def _nan_inside(path: Path) -> None:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    k = "v0" if "v0" in arrays else next(k for k, v in arrays.items() if v.dtype.kind == "f" and v.size)
    arrays[k] = arrays[k].copy()
    arrays[k].flat[arrays[k].size // 2] = np.nan
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize("how", ["truncate", "garbage", "empty", "nan"])
def test_a_damaged_mesh_cache_entry_is_rebuilt_with_one_warning_line(run_ref, how):
    cwd, want = run_ref
    entries = sorted(p for p in (cwd / "cable_meshes").glob("*") if p.is_file() and not p.name.startswith("."))
    for p in entries:
        _nan_inside(p) if how == "nan" else _damage(p, how)
    out = f"cache-{how}"
    proc = _run([*RUN, "--out", out], cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    warns = [x for x in proc.stderr.splitlines() if "warning" in x]
    assert warns and all(x.startswith("auvsim: warning: ") for x in warns), proc.stderr
    assert any(str(entries[0].name) in x for x in warns), proc.stderr  # names the file
    assert "Traceback" not in proc.stderr
    assert snapshot(cwd / out) == want


# --- config TOML ------------------------------------------------------------------------------------------

BAD_TOML = {
    "syntax": b"[run\ntime_limit_s = 10\n",
    "binary": bytes(range(256)),
    "wrong type": b'[run]\ntime_limit_s = "ten"\n',
    "unknown key": b"[run]\ntime_limit = 10\n",
    "not a table": b"run = 5\n",
    "nan": b"[camera]\nfovx_deg = nan\n",
}


@pytest.mark.parametrize("command", ["run", "experiment", "dataset"])
@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_a_bad_config_file_is_refused_in_one_line_and_nothing_is_written(tmp_path, command, case):
    cfg = tmp_path / "bad.toml"
    cfg.write_bytes(BAD_TOML[case])
    base = {"run": RUN, "experiment": EXPERIMENT, "dataset": DATASET}[command]
    out = tmp_path / "out"
    line = _one_error_line(_run([*base, "--config", str(cfg), "--out", str(out)]))
    assert "bad.toml" in line or "run." in line or "camera.fovx_deg" in line, line  # names the file or the field
    assert not out.exists() or not any(p.name != LOCK_NAME for p in out.iterdir())


def test_a_utf8_bom_config_is_read_like_the_plain_one(tmp_path, run_ref):
    cwd, _ = run_ref
    plain, bom = cwd / "plain.toml", cwd / "bom.toml"
    text = "[run]\ntime_limit_s = 10\r\n"
    plain.write_text(text)
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    outs = []
    for c in (plain, bom):
        proc = _run([*RUN, "--config", str(c), "--out", f"cfg-{c.stem}"], cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        outs.append(snapshot(cwd / f"cfg-{c.stem}"))
    assert outs[0] == outs[1]
    assert os.path.exists(cwd / "cfg-bom" / "results.json")
    assert json.loads((cwd / "cfg-bom" / "results.json").read_text())
