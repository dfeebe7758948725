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
from auvsim.procs import pid_alive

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
    # the same command again is refused (the folder is not empty); with --resume it runs nothing
    again = [*argv, "--planner", "improved", "--return-pass", "--no-progress", "--no-figures"]
    assert main(again) == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "--resume" in err and len(err.splitlines()) == 1
    assert main([*again, "--resume"]) == 0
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
        (["experiment", "table3", "--scheduler", "local", "--connect-timeout", "-1"], "--connect-timeout"),
        (["experiment", "table3", "--connect-timeout", "nan"], "--connect-timeout"),
        (["experiment", "sweep", "--grid", "/nonexistent.toml"], "--grid"),
        (["experiment", "report", "/nonexistent-dir"], "no runs/ folder"),
        (["experiment", "report", "{tmp}/empty"], "no run records"),
        (["experiment"], "required"),
    ],
)
def test_user_errors_are_one_line_exit_2(tmp_path, capsys, argv, needle):
    (tmp_path / "empty" / "runs" / "path1-high-t0-paper-oracle-0123").mkdir(parents=True)  # run folders, no records
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main([*argv, "--out", str(tmp_path / "o")] if argv[1:2] == ["table3"] else argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


GATED = "test_experiments_fakes:gated_mission"


def _gated_sweep(tmp_path):
    """A table3 sweep whose path-1 runs (6) finish and whose other runs block until the gate file appears."""
    out = tmp_path / "t3"
    gate = tmp_path / "gate"
    cmd = [sys.executable, "-m", "auvsim", "experiment", "table3", "--trials", "2", "--workers", "2",
           "--run-fn", GATED, "--out", str(out), "--no-progress", "--no-figures"]  # fmt: skip
    env = {
        **os.environ,
        "PYTHONPATH": TESTS_DIR + os.pathsep + os.environ.get("PYTHONPATH", ""),
        "AUVSIM_TEST_GATE": str(gate),
    }
    return out, gate, cmd, env


def _wait_for(cond, proc, what, bound_s=120.0):
    """Wait for an event (a file appearing, a process ending); the bound only stops a broken test hanging."""
    deadline = time.monotonic() + bound_s
    while not cond():
        assert proc is None or proc.poll() is None, f"{what}: the sweep ended early ({proc.returncode})"
        assert time.monotonic() < deadline, f"{what}: not within {bound_s} s"
        time.sleep(0.02)


def _session_pids(sid):
    """Live processes of session `sid` (Linux /proc; the sweep runs in its own session)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] not in ("Z", "X"):
            out.append(int(stat.parent.name))
    return out


def _blocked_pids(tmp_path):
    return [int(p.read_text()) for p in tmp_path.glob("blocked-*")]


def _start_and_block(tmp_path, **popen):
    out, gate, cmd, env = _gated_sweep(tmp_path)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **popen)
    store = ResultStore(out)
    # Deterministic: both workers are inside a blocked run and all six path-1 runs are recorded.
    _wait_for(lambda: len(_blocked_pids(tmp_path)) == 2 and len(list(store.runs_dir.glob("p1-*.json"))) == 6, proc,
              "two blocked workers and six records")  # fmt: skip
    return out, gate, cmd, env, proc, store


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_keeps_finished_runs_stops_workers_and_resume_finishes(tmp_path, sig, status):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) and SIGTERM (to the parent only, as a
    scheduler or `kill` sends it) both stop the sweep with the resume hint; no worker outlives it."""
    _, gate, cmd, env, proc, store = _start_and_block(tmp_path, start_new_session=True)
    workers = _blocked_pids(tmp_path)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err.decode()
    lines = err.decode().strip().splitlines()
    assert any("6 completed runs are stored" in x and "with --resume" in x for x in lines), lines
    assert not any("Traceback" in x for x in lines), lines
    assert not [p for p in workers if pid_alive(p)]  # the parent waited for its workers before it exited
    done = sorted(r["key"] for r in store.records())
    assert len(done) == 6 and all(k.startswith("p1-") for k in done)
    assert all(r["status"] == "ok" for r in store.records())
    # without --resume the folder is refused; with it, completed runs are not repeated and the rest finish
    gate.write_text("open")
    refused = subprocess.run(cmd, env=env, capture_output=True, timeout=120)
    assert refused.returncode == 2 and b"--resume" in refused.stderr
    proc = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()
    assert len(store.records()) == 30
    assert all(calls(store.run_dir(k)) == 1 for k in done)
    assert not any(p.name.startswith(TMP_PREFIX) for p in store.runs_dir.iterdir())


def test_sigkill_of_the_parent_leaves_no_worker_alive(tmp_path):
    """kill -9 of the sweep: nothing can run in the parent, so the workers must notice by themselves
    (parent-death signal, watchdog) and exit; a rerun with --resume then completes the sweep."""
    _, gate, cmd, env, proc, store = _start_and_block(tmp_path, start_new_session=True)
    workers = _blocked_pids(tmp_path)
    assert len(workers) == 2 and all(pid_alive(p) for p in workers)
    proc.kill()
    proc.wait(timeout=30)
    # bounded wait for the event "every worker is gone" (the watchdog polls every 0.5 s)
    _wait_for(lambda: not [p for p in workers if pid_alive(p)], None, "workers still alive after kill -9", 10.0)
    # ... and nothing else the sweep started (fork server, resource tracker): its session is empty
    _wait_for(lambda: not _session_pids(proc.pid), None, f"left in the session: {_session_pids(proc.pid)}", 10.0)
    gate.write_text("open")
    proc = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()
    assert len(store.records()) == 30 and all(r["status"] == "ok" for r in store.records())


def test_second_writer_on_the_same_folder_is_refused(tmp_path):
    """While one sweep holds the folder, a second one (even with --resume) gets a one-line refusal, exit 2."""
    out, gate, cmd, env, proc, store = _start_and_block(tmp_path, start_new_session=True)
    try:
        second = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, timeout=120)
        assert second.returncode == 2
        err = second.stderr.decode().strip()
        assert "another auvsim process is writing there" in err and len(err.splitlines()) == 1
        rep = subprocess.run([sys.executable, "-m", "auvsim", "experiment", "report", str(out), "--no-figures"],
                             env=env, capture_output=True, timeout=120)  # fmt: skip
        assert rep.returncode == 2 and b"another auvsim process" in rep.stderr
    finally:
        gate.write_text("open")
        proc.communicate(timeout=300)
    assert proc.returncode == 0
    assert len(store.records()) == 30


def test_other_experiment_in_the_folder_is_refused_on_resume(tmp_path, capsys):
    out = tmp_path / "x"
    base = ["--trials", "1", "--paths", "1", "--levels", "low", "--workers", "0", "--run-fn", FAKE,
            "--out", str(out), "--no-progress", "--no-figures"]  # fmt: skip
    assert main(["experiment", "table3", *base]) == 0
    assert main(["experiment", "robustness", *base, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "holds experiment 'table3-paper-oracle'" in err and len(err.strip().splitlines()) == 1
    assert main(["experiment", "robustness", *base, "--overwrite"]) == 0
    assert json.loads((out / "experiment.json").read_text())["name"].startswith("robustness")
    assert all(r["labels"].get("case") for r in ResultStore(out).records())


def test_disk_full_in_a_run_stops_the_sweep_with_exit_2(tmp_path, capsys):
    out = tmp_path / "full"
    argv = ["experiment", "table3", "--trials", "1", "--paths", "1", "--workers", "0",
            "--run-fn", "test_experiments_fakes:disk_full_mission", "--out", str(out), "--no-progress", "--no-figures"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "No space left on device" in err and "--resume" in err and len(err.splitlines()) == 1
    assert ResultStore(out).records() == []  # no failed record claims the run: it is simply not done


@pytest.mark.parametrize(
    "flags,want", [([], "False"), (["--run-figures"], "True"), (["--set", "run.figures=true"], "True")]
)
def test_sweeps_skip_per_run_figures_unless_asked(tmp_path, flags, want):
    grid = tmp_path / "g.toml"
    grid.write_text('trials = 1\npaths = [2]\n[sweep]\n"planner.kind" = ["paper"]\n')
    out = tmp_path / "sw"
    assert main(["experiment", "sweep", "--grid", str(grid), "--workers", "0", "--run-fn",
                 "test_experiments_fakes:figures_flag_mission", "--out", str(out), "--no-progress", "--no-figures",
                 *flags]) == 0  # fmt: skip
    seen = {p.read_text() for p in out.glob("runs/*/figures.txt")}
    assert seen == {want}
