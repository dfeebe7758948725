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
    atomic_write_json(target, {"key": "k", "status": "ok", "v": 1, "results": {"observation_efficiency": 0.5}})
    # a process killed between writing the data and renaming it (os._exit skips every cleanup)
    code = (
        "import os, sys\n"
        "from auvsim.experiments.store import atomic_write_json\n"
        "os.replace = lambda a, b: os._exit(9)\n"
        f"atomic_write_json({str(target)!r}, {{'key': 'k', 'status': 'ok', 'v': 2, 'pad': 'x' * 100000, 'results': {{'observation_efficiency': 0.5}}}})\n"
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


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        ({"results": {"observation_efficiency": "0.8"}}, "results.observation_efficiency: expected a number"),
        ({"results": {"observation_efficiency": 1.7}}, "outside [0.0, 1.000000001]"),
        ({"results": {"observation_efficiency": 0.5, "coverage_exposed": "x"}}, "coverage_exposed: expected a number"),
        ({"results": {"distance_m": 3.0}}, "observation_efficiency is missing"),
        ({"results": {"observation_efficiency": 0.5, "n_observations": 2.5}}, "n_observations: expected an integer"),
        ({"results": {"observation_efficiency": 0.5, "end_status": 3}}, "end_status: expected a string"),
        ({"status": "done"}, "status = 'done'"),
        ({"key": "p9-other"}, "expected"),
        ({"results": None}, "expected an object of metrics"),
        ({"labels": [1]}, "labels"),
    ],
)
def test_hand_edited_record_failing_its_schema_is_rerun_not_counted(tmp_path, edit, why, capsys):
    """A record with a wrong-type value is neither skipped as done nor reported: one warning line, then rerun."""
    from auvsim.cli import install_one_line_warnings

    specs = G.table3_grid(Config(), trials=1, paths=[1], levels=["low", "high"])
    run_sweep(specs, tmp_path, run_fn=FAKE, workers=0, progress=False)
    store = ResultStore(tmp_path)
    path = store.record_path(specs[0].key)
    good = json.loads(path.read_text())
    path.write_text(json.dumps({**good, **edit}))
    with pytest.warns(UserWarning, match="invalid result record") as got:
        assert [r["key"] for r in store.records()] == [specs[1].key]  # the report does not count it
    assert why in str(got[0].message) and str(path) in str(got[0].message)
    install_one_line_warnings()
    try:
        import warnings

        warnings.warn(str(got[0].message), UserWarning, stacklevel=1)
    finally:
        warnings.showwarning = warnings._showwarning_orig
    err = capsys.readouterr().err
    assert err.startswith("auvsim: warning: ") and len(err.splitlines()) == 1
    with pytest.warns(UserWarning, match="invalid result record"):
        s = run_sweep(specs, tmp_path, run_fn=FAKE, workers=0, progress=False)
    assert (s.ok, s.skipped) == (1, 1)
    assert store.load(specs[0].key) == {
        **good,
        **{k: store.load(specs[0].key)[k] for k in ("pid", "wall_time_s", "finished_utc")},
    }


def test_run_whose_results_fail_the_schema_is_recorded_as_failed(tmp_path):
    specs = G.table3_grid(Config(), trials=1, paths=[1], levels=["low"])
    s = run_sweep(specs, tmp_path, run_fn="test_experiments_fakes:bad_results_mission", workers=0, progress=False)
    assert (s.ok, s.failed) == (0, 1)
    rec = ResultStore(tmp_path).load(specs[0].key)
    assert rec["status"] == "failed" and "invalid results: results.observation_efficiency" in rec["error"]


def test_schema_accepts_the_edges_of_every_range_and_refuses_past_them():
    from auvsim.experiments.store import record_problem

    edge = {"observation_efficiency": 0.0, "return_pass_efficiency": 1.0, "time_to_first_detection_s": 0.0,
            "distance_m": 0.0, "n_observations": 0, "mission_time_s": 0.0, "wall_time_s": 0.0, "end_status": None,
            "distance_per_observed_m": 0.5, "coverage_exposed": 0.0, "truth_in_band_frac": 1.0}  # fmt: skip
    rec = {"key": "k", "status": "ok", "labels": {}, "results": edge}
    assert record_problem(rec, "k") is None
    assert record_problem({**rec, "results": {**edge, "time_to_first_detection_s": None}}, "k") is None
    for name, bad in [("observation_efficiency", None), ("observation_efficiency", float("nan")),
                      ("return_pass_efficiency", 1.01), ("time_to_first_detection_s", -0.1), ("distance_m", -1e-9),
                      ("n_observations", -1), ("mission_time_s", -1.0), ("wall_time_s", float("inf")),
                      ("n_observations", True), ("distance_per_observed_m", -0.5), ("coverage_exposed", 1.5)]:  # fmt: skip
        assert record_problem({**rec, "results": {**edge, name: bad}}, "k").startswith(f"results.{name}"), name
    failed = {"key": "k", "status": "failed", "results": None, "error": "x"}
    assert record_problem(failed, "k") is None
    assert "has results" in record_problem({**failed, "results": {}}, "k")
    assert "JSON object" in record_problem([1], "k")


def test_failed_record_is_not_done_and_paths_and_manifest(tmp_path):
    store = ResultStore(tmp_path)
    store.write({"key": "a", "status": "failed", "results": None, "error": "x"})
    store.write({"key": "b", "status": "ok", "results": {"observation_efficiency": 0.5}})
    assert not store.is_done("a") and store.is_done("b") and not store.is_done("c")
    assert store.run_dir("a") == tmp_path / "runs" / "a"
    assert store.read_manifest() is None
    store.write_manifest({"name": "t", "n": np.int64(3)})
    assert store.read_manifest() == {"name": "t", "n": 3}
    (tmp_path / "experiment.json").write_text("{broken")
    assert store.read_manifest() is None


def test_stored_json_is_canonical():
    """Same record, keys in any order: identical bytes (resume comparisons and diffs rely on it)."""
    from auvsim.experiments.store import dumps

    a = dumps({"b": 1, "a": {"d": [1, 2], "c": None}})
    assert a == dumps({"a": {"c": None, "d": [1, 2]}, "b": 1})
    assert a.splitlines()[1] == '  "a": {'


def test_records_keep_the_hashes_of_their_run_folder_and_refuse_bad_ones(tmp_path):
    from auvsim.experiments.store import folder_digest, record_problem

    d = tmp_path / "runs" / "k"
    (d / "sub").mkdir(parents=True)
    (d / "a.csv").write_text("1,2\n")
    (d / "sub" / "b.txt").write_text("x")
    dig = folder_digest(d)
    assert sorted(dig) == ["a.csv", "sub/b.txt"] and all(len(h) == 64 for h in dig.values())
    assert folder_digest(tmp_path / "missing") == {}
    rec = {"key": "k", "status": "ok", "results": {"observation_efficiency": 0.5}, "files": dig}
    assert record_problem(rec, "k") is None
    store = ResultStore(tmp_path)
    assert store.outputs_problem(rec) is None
    assert store.outputs_problem({**rec, "status": "failed"}) is None  # a failed run is rerun anyway
    assert store.outputs_problem({k: v for k, v in rec.items() if k != "files"}) is None  # older records
    (d / "a.csv").write_text("1,3\n")
    assert "a.csv changed" in store.outputs_problem(rec)
    assert "files" in record_problem({**rec, "files": {"a.csv": "abc"}}, "k")
    assert "files" in record_problem({**rec, "files": ["a.csv"]}, "k")


def test_a_return_pass_efficiency_inside_its_range_is_a_valid_record():
    from auvsim.experiments.store import record_problem

    rec = {"key": "k", "status": "ok", "results": {"observation_efficiency": 0.5, "return_pass_efficiency": 0.5}}
    assert record_problem(rec, "k") is None
    assert "return_pass_efficiency" in record_problem(
        {**rec, "results": {**rec["results"], "return_pass_efficiency": 1.5}}, "k"
    )


def test_a_record_whose_stored_config_no_longer_hashes_to_its_key_is_bad():
    """One changed byte inside a key of the stored config is still valid JSON: the hash in the key catches it."""
    from auvsim.config import Config, config_hash
    from auvsim.experiments.store import record_problem

    cfg = Config().to_dict()
    key = f"p1-high-t0-{config_hash(Config())}"
    rec = {"key": key, "status": "failed", "results": None, "config": cfg}
    assert record_problem(rec, key) is None
    renamed = {**cfg, "run": {(".ime_limit_s" if k == "time_limit_s" else k): v for k, v in cfg["run"].items()}}
    assert record_problem({**rec, "config": renamed}, key).startswith("config")
    changed = {**cfg, "run": {**cfg["run"], "seed": cfg["run"]["seed"] + 1}}
    assert "hashes to" in record_problem({**rec, "config": changed}, key)
