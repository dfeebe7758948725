"""Shared test setup: off-screen rendering through EGL unless the user chose otherwise."""

import json
import os
import sys

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(autouse=True)
def _fresh_shared_truth():
    """Each test starts with no shared route/terrain (a test that patches scene code must not get a stale one)."""
    shared = sys.modules.get("auvsim.scene.shared")  # not imported yet: nothing is cached
    if shared is not None:
        shared.clear_shared_truth()
    yield
    shared = sys.modules.get("auvsim.scene.shared")
    if shared is not None:
        shared.clear_shared_truth()


@pytest.fixture(scope="session")
def short_route_csv(tmp_path_factory):
    """A 40 m sinusoidal cable (local metres, CSV) the mission, tracker, environment and MCAP tests share."""
    x = np.linspace(0.0, 40.0, 81)
    y = 1.0 * np.sin(x / 9.0)
    p = tmp_path_factory.mktemp("route") / "short.csv"
    p.write_text("x,y\n" + "\n".join(f"{a:.3f},{b:.4f}" for a, b in zip(x, y, strict=True)) + "\n")
    return p


@pytest.fixture(scope="session")
def short_route_sets(short_route_csv):
    """`--set` lines for that route: a buried 16-22 m stretch, 15 m depth, U = 1.5 m."""
    return [
        f"route.file={json.dumps(str(short_route_csv))}",
        "route.burial_intervals_m=[[16.0, 22.0]]",
        "route.depth_m=15",
        "route.initial_uncertainty_m=1.5",
    ]


@pytest.fixture
def auvsim_cli(capsys):
    """Run `auvsim ARGV` in this interpreter: (exit status, stderr).

    The one-line error handling lives in `auvsim.cli.main`, so this checks what `python -m auvsim ARGV` prints
    without the ~1 s interpreter start per case; the tests that start a real `python -m auvsim` (test_cli.py,
    test_mission_cli.py) keep the entry point and start-up noise covered.
    """
    from auvsim.cli import main

    def run(argv):
        capsys.readouterr()
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse's own exits, were any to escape main
            rc = exc.code
        return rc, capsys.readouterr().err

    return run
