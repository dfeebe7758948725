"""Closed loop: LOS line following in a cross current with altitude hold over generated terrain."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from auvsim.config import RunConfig, VehicleConfig
from auvsim.seabed import Seabed
from auvsim.vehicle import GuidanceTarget, ThrusterSet, VehicleParams, VehicleSim

ROOT = Path(__file__).resolve().parents[1]
PARAMS = VehicleParams.load(ROOT / "models" / "auv.json")


def run_lawnmower(waypoints, current, seed=0, **vcfg):
    model = mujoco.MjModel.from_xml_path(str(PARAMS.mjcf_path))
    data = mujoco.MjData(model)
    seabed = Seabed(seed)
    cfg = VehicleConfig(current_enu_mps=current, **vcfg)
    sim = VehicleSim(
        model, data, PARAMS, cfg, RunConfig(), np.random.default_rng(seed), terrain_height_m=seabed.height_m
    )
    x0, y0 = waypoints[0]
    sim.reset([x0, y0, float(seabed.height_m(x0, y0)) + 1.5 + 0.095], 0.0)
    log = []
    for (sx, sy), (ex, ey) in itertools.pairwise(waypoints):
        sim.set_target(GuidanceTarget((sx, sy), (ex, ey), 0.25, 1.5))
        ang = math.atan2(ey - sy, ex - sx)
        length = math.hypot(ex - sx, ey - sy)
        while True:
            sim.advance(1.0)
            nav, tr = sim.nav(), sim.truth()
            along = (nav.position_enu_m[0] - sx) * math.cos(ang) + (nav.position_enu_m[1] - sy) * math.sin(ang)
            px, py = tr.position_enu_m[:2]
            xt = -(px - sx) * math.sin(ang) + (py - sy) * math.cos(ang)
            at = (px - sx) * math.cos(ang) + (py - sy) * math.sin(ang)
            log.append((length, at, xt, tr.altitude_m, nav.altitude_m))
            if along >= length or sim.t_s > 3000:
                break
    return sim, np.array(log)


def lawnmower(leg_m, spacing_m, legs):
    pts = [(0.0, 0.0)]
    for i in range(legs):
        x = leg_m if i % 2 == 0 else 0.0
        pts.append((x, pts[-1][1]))
        if i < legs - 1:
            pts.append((x, pts[-1][1] + spacing_m))
    return pts


@pytest.mark.parametrize("legs", [3])
def test_lawnmower_in_cross_current_tracks_line_and_altitude(legs):
    # 3 legs of 30 m plus two 5 m steps: a 100 m lawnmower, current 0.1 m/s across the long legs.
    pts = lawnmower(30.0, 5.0, legs)
    sim, log = run_lawnmower(pts, [0.0, 0.1, 0.0], nav_drift_frac=0.0, start_sigma_m=0.0)
    length, at, xt, alt, _ = log.T
    long_leg = length > 20.0
    converged = long_leg & (at > 8.0) & (at < length)
    assert converged.sum() > 150
    xt_rms = math.sqrt(np.mean(xt[converged] ** 2))
    assert xt_rms < 0.3, f"cross-track RMS {xt_rms:.3f} m"
    settled = np.arange(len(alt)) > 60
    alt_rms = math.sqrt(np.mean((alt[settled] - 1.5) ** 2))
    assert alt_rms < 0.1, f"altitude RMS {alt_rms:.3f} m"
    # The crab angle was really needed: heading differs from the leg direction by ~asin(0.1/0.25).
    assert abs(sim.controller.crab_rad) > math.radians(15)


@pytest.mark.slow
def test_long_lawnmower_with_varying_current():
    pts = lawnmower(100.0, 10.0, 5)
    _, log = run_lawnmower(
        pts, [0.05, 0.1, 0.0], seed=3, current_variation_mps=0.02, nav_drift_frac=0.0, start_sigma_m=0.0
    )
    length, at, xt, alt, _ = log.T
    converged = (length > 50) & (at > 8.0) & (at < length)
    assert math.sqrt(np.mean(xt[converged] ** 2)) < 0.3
    assert math.sqrt(np.mean((alt[60:] - 1.5) ** 2)) < 0.1


def test_controller_follows_the_estimate_not_the_truth():
    # A large start error: the vehicle follows the line in its own (wrong) frame, offset by that error.
    pts = [(0.0, 0.0), (40.0, 0.0)]
    sim, log = run_lawnmower(pts, [0.0, 0.0, 0.0], seed=5, nav_drift_frac=0.0, start_sigma_m=3.0)
    nav_err_y = sim.nav().position_enu_m[1] - sim.truth().position_enu_m[1]
    assert abs(nav_err_y) > 0.5
    assert log[-1, 2] == pytest.approx(-nav_err_y, abs=0.3)


def test_allocation_saturates_force_before_moment():
    t = ThrusterSet(PARAMS.thrusters, np.array([[-0.75, 0.14, 0], [-0.75, -0.14, 0], [0.45, 0, 0], [-0.45, 0, 0]]), 0.1)
    cmd = t.allocate(np.array([100.0, 0, 0, 0, 0, 1.0]))
    assert max(cmd) <= 20.0 + 1e-9
    yaw = 0.14 * (cmd[1] - cmd[0])
    assert yaw == pytest.approx(1.0, rel=1e-6)  # the yaw moment survives, surge is scaled down
    assert cmd[0] + cmd[1] > 30.0
    mean = t.step([10.0, 10.0, 0.0, 0.0])
    assert mean[0] == pytest.approx(2 * ThrusterSet.first_order_mean(0.0, 10.0, 0.15, 0.1))
    assert t.thrust_n[0] == pytest.approx(10.0 * (1 - math.exp(-0.1 / 0.15)))
