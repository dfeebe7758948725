"""`auvsim experiment`: Table III end to end with a fake mission, report files, Ctrl-C and user errors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_experiments_fakes import calls

from auvsim.cli import main
from auvsim.experiments.store import TMP_PREFIX, ResultStore

FAKE = "test_experiments_fakes:fake_mission"
TESTS_DIR = str(Path(__file__).resolve().parent)


def test_table3_end_to_end_writes_results_and_report(tmp_path, capsys):
    out = tmp_path / "t3"
    argv = ["experiment", "table3", "--trials", "2", "--workers", "0", "--run-fn", FAKE, "--out", str(out)]
    assert main([*argv, "--planner", "improved", "--return-pass", "--no-progress", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["sweep"]["ok"] == 30 and rep["sweep"]["failed"] == 0
    metrics = {t["metric"] for t in rep["tables"]}
    assert metrics == {"observation_efficiency", "return_pass_efficiency"}
    cells = rep["tables"][0]["cells"]
    low1 = next(c for c in cells if c["level"] == "low" and c["path"] == 1)
    assert low1["paper_mean_pct"] == 90.2 and low1["n"] == 2
    assert low1["diff_pct"] == pytest.approx(low1["mean_pct"] - 90.2, abs=1e-3)
    md = (out / "report" / "tables.md").read_text()
    assert "| Low |" in md and "paper 90.20 ± 4.6" in md and "return pass" in md
    csv_lines = (out / "report" / "summary.csv").read_text().splitlines()
    assert len(csv_lines) == 31 and csv_lines[0].startswith("key,status,path,level,trial")
    for png in ("efficiency.png", "efficiency_return_pass.png", "routes.png"):
        assert (out / "report" / png).stat().st_size > 10_000
    manifest = json.loads((out / "experiment.json").read_text())
    assert manifest["environment"]["packages"]["mujoco"] and manifest["n_runs"] == 30
    # the same command again runs nothing and prints the text summary
    assert main([*argv, "--planner", "improved", "--return-pass", "--no-progress", "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "30 already done" in text and "paper_pct" in text
    assert main(["experiment", "report", str(out), "--no-figures"]) == 0


def test_sweep_and_robustness_commands(tmp_path, capsys):
    grid = tmp_path / "g.toml"
    grid.write_text('trials = 1\npaths = [2]\n[sweep]\n"planner.kind" = ["paper", "improved"]\n')
    out = tmp_path / "sw"
    assert main(["experiment", "sweep", "--grid", str(grid), "--workers", "0", "--run-fn", FAKE,
                 "--out", str(out), "--no-progress", "--no-figures", "--json"]) == 0  # fmt: skip
    rep = json.loads(capsys.readouterr().out)
    assert rep["sweep"]["ok"] == 6
    assert sorted(t["variant"]["planner.kind"] for t in rep["tables"]) == ["improved", "paper"]
    out = tmp_path / "rob"
    assert main(["experiment", "robustness", "--trials", "1", "--paths", "1", "--workers", "0", "--run-fn", FAKE,
                 "--out", str(out), "--no-progress", "--no-figures", "--json"]) == 0  # fmt: skip
    rep = json.loads(capsys.readouterr().out)
    assert sorted(t["variant"]["case"] for t in rep["tables"]) == ["drift", "shape"]
    md = (out / "report" / "tables.md").read_text()
    assert "Measured prior shape error" in md


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["experiment", "table3", "--planner", "best"], "--planner"),
        (["experiment", "table3", "--detector", "yolo"], "--detector"),
        (["experiment", "table3", "--paths", "1,9"], "--paths"),
        (["experiment", "table3", "--run-fn", "no_such_module:f"], "--run-fn"),
        (["experiment", "table3", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"], "--scheduler"),
        (["experiment", "sweep", "--grid", "/nonexistent.toml"], "--grid"),
        (["experiment", "report", "/nonexistent-dir"], "no runs/ folder"),
        (["experiment"], "required"),
    ],
)
def test_user_errors_are_one_line_exit_2(tmp_path, capsys, argv, needle):
    assert main([*argv, "--out", str(tmp_path / "o")] if argv[1:2] == ["table3"] else argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_ctrl_c_loses_only_runs_in_flight_and_rerun_resumes(tmp_path):
    out = tmp_path / "t3"
    cmd = [sys.executable, "-m", "auvsim", "experiment", "table3", "--trials", "2", "--workers", "2",
           "--run-fn", FAKE, "--out", str(out), "--no-progress", "--no-figures",
           "--set", "run.time_limit_s=150"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": TESTS_DIR + os.pathsep + os.environ.get("PYTHONPATH", "")}
    # its own session, so that SIGINT reaches the runner and its workers, as Ctrl-C in a terminal does
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    store = ResultStore(out)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(store.runs_dir.glob("p*.json"))) < 4:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "rerun the same command to resume" in err.decode()
    done = [r["key"] for r in store.records()]
    assert 4 <= len(done) < 30
    assert all(r["status"] == "ok" for r in store.records())
    # rerun: completed runs are not repeated, the rest finish
    proc = subprocess.run(cmd, env=env, capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode()
    assert len(store.records()) == 30
    assert all(calls(store.run_dir(k)) == 1 for k in done)
    assert not any(p.name.startswith(TMP_PREFIX) for p in store.runs_dir.iterdir())
