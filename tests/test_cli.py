"""The `auvsim` command line: output formats and exit status 2 on user errors."""

import json
import subprocess
import sys

import pytest

from auvsim.cli import main


def test_routes_json(capsys):
    assert main(["routes", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["path"] for r in rows] == [1, 2, 3, 4, 5]
    assert rows[2]["buried_sections"] == 9


def test_routes_table_and_plot(tmp_path, capsys):
    out = tmp_path / "routes.png"
    assert main(["routes", "--plot", str(out)]) == 0
    assert "along_length_m" in capsys.readouterr().out
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize(
    "argv",
    [
        ["routes", "--set", "planner.max_search_angle_deg=200"],
        ["routes", "--set", "route.sed=1"],
        ["routes", "--config", "/nonexistent.toml"],
        ["routes", "--bogus"],
        ["no-such-command"],
        ["run", "--set", "route.file=/nonexistent.csv"],
    ],
)
def test_user_errors_exit_2_one_line(argv):
    proc = subprocess.run([sys.executable, "-m", "auvsim", *argv], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvsim: error:")
    assert "Traceback" not in proc.stderr


def test_run_out_that_is_a_file_is_a_one_line_error(tmp_path):
    f = tmp_path / "not_a_folder"
    f.write_text("x")
    proc = subprocess.run(
        [sys.executable, "-m", "auvsim", "run", "--out", str(f)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and "is not a folder" in proc.stderr and "Traceback" not in proc.stderr


def test_unwritable_plot_path_is_a_one_line_error(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    proc = subprocess.run(
        [sys.executable, "-m", "auvsim", "routes", "--plot", str(f / "sub" / "r.png")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.startswith("auvsim: error:") and "Traceback" not in proc.stderr
