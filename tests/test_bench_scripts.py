"""Benchmark scripts stay runnable: each imports and parses its arguments (`--help`)."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = sorted((Path(__file__).resolve().parent.parent / "experiments" / "bench").glob("bench_*.py"))


@pytest.mark.parametrize("script", BENCH, ids=[p.stem for p in BENCH])
def test_bench_script_imports_and_parses_args(script):
    proc = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage" in proc.stdout.lower()


BENCH_ENV = Path(__file__).resolve().parent.parent / "experiments" / "bench" / "bench_env.py"


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--envs", "0"], "--envs = 0"),
        (["--frames", "-1"], "--frames = -1"),
        (["--configs", "batched,warp"], "accepted are batched"),
        (["--frobnicate"], "unrecognized arguments: --frobnicate"),
        (["--set", "route.path=99"], "route.path"),
    ],
)
def test_bench_env_refuses_bad_arguments_in_one_line(args, says):
    proc = subprocess.run([sys.executable, str(BENCH_ENV), *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert says in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_bench_env_measures_a_configuration_against_baselines_on_both_sides():
    proc = subprocess.run(
        [sys.executable, str(BENCH_ENV), "--envs", "2", "--frames", "5", "--configs", "batched,async", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    import json

    out = json.loads(proc.stdout)
    assert len(out["baselines"]) == 3 and [r["config"] for r in out["configs"]] == ["batched", "async"]
    assert all(b["frames"] == 10 for b in out["baselines"])
    for row in out["configs"]:
        assert row["frames"] == 10 and row["fps"] > 0 and row["ratio"] > 0
    assert out["configs"][0]["processes"] == min(2, out["usable_cpus"]) and out["configs"][1]["processes"] == 2
