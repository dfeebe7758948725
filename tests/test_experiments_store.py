"""Result store: atomic writes survive crashes, unreadable files are rerun, leftovers are cleaned."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from auvsim.config import Config
from auvsim.experiments import grid as G
from auvsim.experiments.executors import run_sweep
from auvsim.experiments.store import TMP_PREFIX, ResultStore, atomic_write_json

FAKE = "test_experiments_fakes:fake_mission"


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    target = tmp_path / "runs" / "k.json"

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        atomic_write_json(target, {"key": "k"})
    assert list(target.parent.iterdir()) == []


def test_hard_crash_mid_write_keeps_the_previous_version(tmp_path):
    target = tmp_path / "runs" / "k.json"
    atomic_write_json(target, {"key": "k", "status": "ok", "v": 1})
    # a process killed between writing the data and renaming it (os._exit skips every cleanup)
    code = (
        "import os, sys\n"
        "from auvsim.experiments.store import atomic_write_json\n"
        "os.replace = lambda a, b: os._exit(9)\n"
        f"atomic_write_json({str(target)!r}, {{'key': 'k', 'status': 'ok', 'v': 2, 'pad': 'x' * 100000}})\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode == 9
    assert json.loads(target.read_text())["v"] == 1
    store = ResultStore(tmp_path)
    assert [r["v"] for r in store.records()] == [1]  # the leftover temporary file is not a record
    assert store.clean_tmp() == 1
    assert not any(p.name.startswith(TMP_PREFIX) for p in store.runs_dir.iterdir())


def test_unreadable_result_is_rerun(tmp_path):
    specs = G.table3_grid(Config(), trials=1, paths=[1], levels=["low", "high"])
    run_sweep(specs, tmp_path, run_fn=FAKE, workers=0, progress=False)
    store = ResultStore(tmp_path)
    store.record_path(specs[0].key).write_text('{"key": "' + specs[0].key + '", "stat')  # truncated by hand
    with pytest.warns(UserWarning, match="unreadable"):
        s = run_sweep(specs, tmp_path, run_fn=FAKE, workers=0, progress=False)
    assert (s.ok, s.skipped) == (1, 1)
    assert store.is_done(specs[0].key)


def test_non_finite_and_numpy_results_are_stored_as_strict_json(tmp_path):
    p = atomic_write_json(
        tmp_path / "r.json", {"key": "r", "a": np.float32(0.5), "b": float("nan"), "c": np.arange(3), "d": np.int64(4)}
    )
    assert json.loads(p.read_text()) == {"key": "r", "a": 0.5, "b": None, "c": [0, 1, 2], "d": 4}
