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
        ["routes", "--plot", "out.txt"],
        ["routes", "--plot", "noextension"],
        ["routes", "--set", "vehicle.current_enu_mps=[1e9,0,0]"],
        ["routes", "--set", "vehicle.current_enu_mps=[nan,0,0]"],
        ["run", "--set", "vehicle.current_enu_mps=[nan,0,0]"],
        ["run", "--set", "vehicle.tick=fortran"],
    ],
)
def test_user_errors_exit_2_one_line(auvsim_cli, argv):
    rc, err = auvsim_cli(argv)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvsim: error:")
    assert "Traceback" not in err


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


def _route_csv(tmp_path, text="x,y\n0,0\n30,2\n60,0\n", name="mine.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def test_routes_honours_route_file(tmp_path, capsys):
    p = _route_csv(tmp_path)
    png = tmp_path / "mine.png"
    assert main(["routes", "--json", "--set", f"route.file={str(p)!r}", "--plot", str(png)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["path"] for r in rows] == ["mine"]
    assert rows[0]["cable_length_m"] == pytest.approx(2 * (30**2 + 2**2) ** 0.5, rel=1e-3)
    assert png.stat().st_size > 5_000


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("x,y\n0,0\n0.001,0\n", "at least 5 m"),
        ("x,y\n0,0\n1e30,0\n", "from the origin"),
        ("x,y\n0,0\n130000,0\n", "up to 120 km"),
    ],
)
def test_bad_route_files_are_one_line_errors(auvsim_cli, tmp_path, text, needle):
    p = _route_csv(tmp_path, text)
    for cmd in ("routes", "run"):
        rc, err = auvsim_cli(
            [cmd, "--set", f"route.file={str(p)!r}", "--out", str(tmp_path / "o")]
            if cmd == "run"
            else [cmd, "--set", f"route.file={str(p)!r}"]
        )
        assert rc == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and str(p) in lines[0]


def test_exit_status_table_covers_every_status_main_returns():
    from auvsim import cli

    assert set(cli.EXIT_STATUS) == {0, 1, 2, 130, 143}


def test_every_warning_is_one_line(tmp_path):
    """auvsim's warnings (which name their file) and a library's (numpy) both print as one line each."""
    code = (
        "import warnings, numpy as np\n"
        "from auvsim.cli import install_one_line_warnings\n"
        "from auvsim.scene import CableCacheWarning\n"
        "install_one_line_warnings()\n"
        "warnings.warn('/x/c.npz: cable mesh cache is corrupt (bad\\nvalue); rebuilding it', CableCacheWarning)\n"
        "warnings.warn('/x/r.json: invalid result record (a); the run will be repeated')\n"
        "np.log(np.zeros(1))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert lines[0] == "auvsim: warning: /x/c.npz: cable mesh cache is corrupt (bad value); rebuilding it"
    assert lines[1] == "auvsim: warning: /x/r.json: invalid result record (a); the run will be repeated"
    assert lines[2].startswith("auvsim: warning: RuntimeWarning: divide by zero") and "<string>:7" in lines[2]
    assert len(lines) == 3


def test_table_shows_undefined_values_alike_computed_or_resumed(capsys):
    from auvsim.cli import print_table

    print_table([{"precision": float("nan"), "recall": 0.5}, {"precision": None, "recall": 0.25}])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split() for line in lines[1:]] == [["-", "0.50"], ["-", "0.25"]]


def test_table_keeps_small_values_readable(capsys):
    from auvsim.cli import print_table

    print_table([{"nav_heading_bias_rad": 0.0025256, "fpr": 0.04, "eff": 0.8279, "zero": 0.0}])
    row = capsys.readouterr().out.splitlines()[1].split()
    assert row == ["0.00253", "0.04", "0.83", "0.00"]  # a 2.5 mrad bias printed as 0.00 read as no bias
