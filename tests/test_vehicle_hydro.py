"""Vehicle dynamics in MuJoCo against an independent integration of Fossen's equations."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvsim.config import RunConfig, VehicleConfig
from auvsim.errors import ConfigError, UserError
from auvsim.vehicle import GuidanceTarget, VehicleParams, VehicleSim

ROOT = Path(__file__).resolve().parents[1]
PARAMS = VehicleParams.load(ROOT / "models" / "auv.json")


def make_sim(params=PARAMS, run=None, cg_zero=False, **vcfg):
    model = mujoco.MjModel.from_xml_path(str(params.mjcf_path))
    if cg_zero:
        model.body_ipos[model.body("auv").id] = 0.0
    data = mujoco.MjData(model)
    return VehicleSim(model, data, params, VehicleConfig(**vcfg), run or RunConfig(), np.random.default_rng(1))


# ---------------------------------------------------------------- independent Fossen model (test side)
def S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


class Fossen:
    """Written from the equations, separately from auvsim.vehicle.hydro (matrix forms, numeric strips)."""

    def __init__(self, p: VehicleParams, g=9.81):
        rb = p.rigid_body
        m = rb.mass_kg
        rg = np.array(rb.cg_body_m)
        io = np.diag(rb.inertia_cg_kgm2) - m * S(rg) @ S(rg)
        self.m, self.rg, self.io = m, rg, io
        self.mrb = np.block([[m * np.eye(3), -m * S(rg)], [m * S(rg), io]])
        self.ma = np.diag(p.added_mass)
        self.M = self.mrb + self.ma
        W = m * g
        self.W, self.B = W, W + rb.net_buoyancy_n
        d = p.damping
        md = np.diag(self.M)
        w4 = math.sqrt(W * 0.02 / md[3])
        w5 = math.sqrt(W * 0.02 / md[4])
        self.dlin = np.array(
            [
                md[0] / d.surge_time_constant_s,
                md[1] / d.sway_time_constant_s,
                md[2] / d.heave_time_constant_s,
                2 * d.roll_damping_ratio * w4 * md[3],
                2 * d.pitch_damping_ratio * w5 * md[4],
                md[5] / d.yaw_time_constant_s,
            ]
        )
        self.fade = d.linear_fade_per_mps
        rho, L, D = p.water_density_kgpm3, p.hull.length_m, p.hull.diameter_m
        self.xuu = 0.5 * rho * d.drag_coefficient * math.pi * D**2 / 4
        n = 400
        self.xs = (np.arange(n) + 0.5) / n * L - L / 2
        self.cs = 0.5 * rho * d.crossflow_drag_coefficient * D * L / n

    def rhs(self, t, x, tau):
        nu, eta = x[:6], x[6:]
        phi, th, psi = eta[3:]
        v, w = nu[:3], nu[3:]
        crb = np.block([[self.m * S(w), -self.m * S(w) @ S(self.rg)], [self.m * S(self.rg) @ S(w), -S(self.io @ w)]])
        a = np.diag(self.ma)
        ca = np.zeros((6, 6))
        a1, a2 = a[:3] * v, a[3:] * w
        ca[:3, 3:] = -S(a1)
        ca[3:, :3] = -S(a1)
        ca[3:, 3:] = -S(a2)
        for i, j in [(4, 2), (2, 4), (4, 0), (0, 4), (5, 0), (0, 5), (5, 1), (1, 5)]:  # remus100.m simplification
            ca[i, j] = 0.0
        U = np.linalg.norm(v)
        dl = self.dlin.copy()
        dl[:2] *= math.exp(-self.fade * U)
        damp = dl * nu
        damp[0] += self.xuu * abs(nu[0]) * nu[0]
        vs = nu[1] + nu[5] * self.xs
        ws = nu[2] - nu[4] * self.xs
        fy = self.cs * np.abs(vs) * vs
        fz = self.cs * np.abs(ws) * ws
        damp[1] += fy.sum()
        damp[2] += fz.sum()
        damp[4] += -(self.xs * fz).sum()
        damp[5] += (self.xs * fy).sum()
        R = rot_zyx(phi, th, psi)
        gdir = R.T @ np.array([0, 0, -1.0])
        fw = self.W * gdir
        fb = -self.B * gdir
        g_rest = np.concatenate([fw + fb, np.cross(self.rg, fw)])
        nudot = np.linalg.solve(self.M, tau - crb @ nu - ca @ nu - damp + g_rest)
        T = np.array(
            [
                [1, math.sin(phi) * math.tan(th), math.cos(phi) * math.tan(th)],
                [0, math.cos(phi), -math.sin(phi)],
                [0, math.sin(phi) / math.cos(th), math.cos(phi) / math.cos(th)],
            ]
        )
        return np.concatenate([nudot, R @ v, T @ w])


def rot_zyx(phi, th, psi):
    cz, sz, cy, sy, cx, sx = math.cos(psi), math.sin(psi), math.cos(th), math.sin(th), math.cos(phi), math.sin(phi)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


@pytest.mark.parametrize(("axis", "value"), [(0, 4.0), (1, 2.0), (5, 0.3)], ids=["surge", "sway", "yaw"])
def test_step_response_matches_independent_integration(axis, value):
    tau = np.zeros(6)
    tau[axis] = value
    sim = make_sim()
    sim.reset([0.0, 0.0, 0.0], 0.0)
    sim.open_loop_wrench = tau.tolist()
    times = np.arange(1, 61, 1.0)
    got = []
    for _ in times:
        sim.advance(1.0)
        tr = sim.truth()
        v = sim._qvel.tolist()
        got.append([*tr.velocity_body_mps, *v[3:]])
    got = np.array(got)
    ref = Fossen(PARAMS, g=float(np.linalg.norm(sim.model.opt.gravity)))
    sol = solve_ivp(ref.rhs, (0, 60), np.zeros(12), args=(tau,), t_eval=times, rtol=1e-8, atol=1e-10, method="LSODA")
    want = sol.y[:6].T
    scale = np.max(np.abs(want[:, axis]))
    assert scale > 0.05 if axis < 3 else scale > 0.01  # it really moves
    err = np.max(np.abs(got[:, axis] - want[:, axis])) / scale
    assert err < 0.02, f"axis {axis}: max speed difference {err:.2%} of {scale:.3f}"


def test_initial_sway_acceleration_includes_sway_roll_coupling():
    y_n = 5.0
    sim = make_sim()
    sim.reset([0.0, 0.0, 0.0], 0.0)
    sim.open_loop_wrench = [0.0, y_n, 0.0, 0.0, 0.0, 0.0]
    sim.advance(sim.dt)
    a_sway = float(sim.data.qacc[sim.da + 1])  # heading 0: world y is body y
    ref = Fossen(PARAMS)
    want = np.linalg.solve(ref.M, np.array([0, y_n, 0, 0, 0, 0]))[1]
    naive = y_n / (PARAMS.rigid_body.mass_kg + PARAMS.added_mass[1])
    assert a_sway == pytest.approx(want, rel=5e-3)
    assert abs(a_sway - naive) / naive > 0.03  # the CG offset couples sway and roll visibly

    # With the CG at the origin the coupling vanishes: Y / (m + Y_vdot).
    rb0 = dataclasses.replace(PARAMS.rigid_body, cg_body_m=[0.0, 0.0, 0.0])
    p0 = dataclasses.replace(PARAMS, rigid_body=rb0)
    sim0 = make_sim(p0, cg_zero=True)
    sim0.reset([0.0, 0.0, 0.0], 0.0)
    sim0.open_loop_wrench = [0.0, y_n, 0.0, 0.0, 0.0, 0.0]
    sim0.advance(sim0.dt)
    assert float(sim0.data.qacc[sim0.da + 1]) == pytest.approx(naive, rel=5e-3)


def test_neutral_buoyancy_holds_depth():
    sim = make_sim()
    sim.reset([0.0, 0.0, -3.0], 0.7)
    sim.open_loop_wrench = [0.0] * 6
    zs = []
    for _ in range(120):
        sim.advance(1.0)
        zs.append(sim.truth().position_enu_m[2])
    assert np.max(np.abs(np.array(zs) + 3.0)) < 0.01


@pytest.mark.parametrize("axis", [1, 0], ids=["pitch", "roll"])
def test_released_at_10_degrees_returns_to_level(axis):
    sim = make_sim()
    sim.reset([0.0, 0.0, 0.0], 0.3)
    half = math.radians(10.0) / 2
    qz = (math.cos(0.15), 0, 0, math.sin(0.15))
    qt = (math.cos(half), math.sin(half) if axis == 0 else 0.0, math.sin(half) if axis == 1 else 0.0, 0.0)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, np.array(qz), np.array(qt))
    sim.data.qpos[sim.qa + 3 : sim.qa + 7] = quat
    mujoco.mj_forward(sim.model, sim.data)
    sim.open_loop_wrench = [0.0] * 6
    start = abs(sim.truth().rpy_rad[axis])
    assert start == pytest.approx(math.radians(10.0), rel=1e-3)
    sim.advance(30.0)
    angles = []
    for _ in range(30):
        sim.advance(1.0)
        angles.append(abs(sim.truth().rpy_rad[axis]))
    assert max(angles) < math.radians(0.5)
    assert np.all(np.isfinite(sim.data.qacc))


def test_rates_must_be_whole_multiples_of_physics_step():
    with pytest.raises(ConfigError, match="control_hz"):
        make_sim(run=RunConfig(physics_dt_s=0.01, control_hz=3.0))
    with pytest.raises(ConfigError, match="nav_hz"):
        make_sim(run=RunConfig(physics_dt_s=0.01, control_hz=10.0, nav_hz=7.0))
    with pytest.raises(ConfigError, match="too long for the roll"):
        make_sim(run=RunConfig(physics_dt_s=0.01, control_hz=2.0, nav_hz=10.0))
    sim = make_sim(run=RunConfig(physics_dt_s=0.02, control_hz=5.0, nav_hz=10.0))
    assert (sim.k_ctrl, sim.k_nav) == (10, 5)


def test_parameter_file_errors_name_the_field(tmp_path):
    with pytest.raises(UserError, match="file not found"):
        VehicleParams.load(tmp_path / "nope.json")
    import json

    data = json.loads((ROOT / "models" / "auv.json").read_text())
    data["damping"]["drag_coefficient"] = -1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(UserError, match=r"damping\.drag_coefficient = -1"):
        VehicleParams.load(bad)
    data["damping"]["drag_coefficient"] = 0.42
    data["rigid_body"]["mass_kg"] = 40.0
    bad.write_text(json.dumps(data))
    p = VehicleParams.load(bad)
    model = mujoco.MjModel.from_xml_path(str(PARAMS.mjcf_path))
    with pytest.raises(UserError, match="mass_kg"):
        VehicleSim(model, mujoco.MjData(model), p, VehicleConfig(), RunConfig(), np.random.default_rng(0))


def test_works_with_a_prefixed_attached_vehicle():
    world = mujoco.MjSpec()
    frame = world.worldbody.add_frame()
    frame.attach_body(mujoco.MjSpec.from_file(str(PARAMS.mjcf_path)).body("auv"), "auv/", "")
    model = world.compile()
    data = mujoco.MjData(model)
    sim = VehicleSim(model, data, PARAMS, VehicleConfig(), RunConfig(), np.random.default_rng(0), prefix="auv/")
    sim.reset([1.0, 2.0, 1.595], 0.5)
    sim.set_target(GuidanceTarget((1.0, 2.0), (11.0, 2.0), 0.25, 1.5))
    sim.advance(30.0)
    tr = sim.truth()
    assert model.body("auv/auv").id == sim.body_id
    assert tr.position_enu_m[0] > 4.0  # under way along the line
    assert abs(tr.altitude_m - 1.5) < 0.05
    assert model.opt.density == 0.0
