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


# ---------------------------------------------------------------- Fossen's remus100 (test side)
# Written here from the published equations (Fossen 2021, Sec. 8.4.2; PythonVehicleSimulator remus100.py and gnc.py
# at c717e073), in Fossen's own frames (NED world, body x forward / y starboard / z down) and matrix forms, with its
# constants derived from the hull's dimensions rather than read from models/auv.json: it shares no code and no
# frame convention with auvsim.vehicle.hydro.
RHO, G, L_HULL, D_HULL = 1026.0, 9.81, 1.6, 0.19  # remus100.py: rho, g, length, diameter
FLIP = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # auvsim body (x fwd, y port, z up) <-> Fossen body


def S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def coriolis(M, nu):
    """C(nu) of a 6x6 mass matrix (Fossen 2021, Thm 3.2: the velocity-dependent parametrisation of m2c)."""
    M = 0.5 * (M + M.T)
    a1 = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    a2 = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -S(a1)
    C[3:, :3] = -S(a1)
    C[3:, 3:] = -S(a2)
    return C


def published_constants():
    a, b = L_HULL / 2, D_HULL / 2
    m = 4 / 3 * math.pi * RHO * a * b * b  # neutrally buoyant spheroid
    ix, iy = 2 / 5 * m * b * b, 1 / 5 * m * (a * a + b * b)
    e = math.sqrt(1 - (b / a) ** 2)
    log = math.log((1 + e) / (1 - e))
    alpha0 = 2 * (1 - e * e) / e**3 * (0.5 * log - e)
    beta0 = 1 / e**2 - (1 - e * e) / (2 * e**3) * log
    k1, k2 = alpha0 / (2 - alpha0), beta0 / (2 - beta0)
    kp = e**4 * (beta0 - alpha0) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (beta0 - alpha0)))
    added = [m * k1, m * k2, m * k2, 0.3 * ix, kp * iy, kp * iy]
    return m, [ix, iy, iy], added


class Remus100:
    """Fossen's remus100 hull with zero fin angles and the propeller replaced by an applied wrench."""

    def __init__(self, heave_pitch_crossflow=False, current_ned=(0.0, 0.0), full_attitude=False):
        m, inertia, added = published_constants()
        self.m = m
        self.r_bg = np.array([0, 0, 0.02])  # CG below the CO (= CB)
        H = np.eye(6)
        H[:3, 3:] = S(self.r_bg).T
        self.MRB = H.T @ np.diag([m, m, m, *inertia]) @ H
        self.MA = np.diag(added)
        self.M = self.MRB + self.MA
        self.W = self.B = m * G
        w4 = math.sqrt(self.W * 0.02 / self.M[3, 3])
        w5 = math.sqrt(self.W * 0.02 / self.M[4, 4])
        M = self.M
        self.D = np.diag(
            [M[0, 0] / 20, M[1, 1] / 20, M[2, 2] / 20, M[3, 3] * 2 * 0.3 * w4, M[4, 4] * 2 * 0.8 * w5, M[5, 5]]
        )
        self.S_wing = 0.7 * L_HULL * D_HULL
        self.CD0 = 0.42 * math.pi * (D_HULL / 2) ** 2 / self.S_wing
        # Hoerner's curve at B / 2T = 0.5 between its digitised points (0.4933, 1.2108) and (0.5585, 1.0836).
        self.cd2d = 1.2108 + (0.5 - 0.4933) / (0.5585 - 0.4933) * (1.0836 - 1.2108)
        self.hp = heave_pitch_crossflow
        self.vc = math.hypot(*current_ned)
        self.beta_c = math.atan2(current_ned[1], current_ned[0])
        self.current_ned = np.array([current_ned[0], current_ned[1], 0.0])
        self.full_attitude = full_attitude  # not Fossen's: nu_c = R^T v_c, nu_c_dot = -omega x nu_c

    def lift_drag(self, alpha, ur):
        ar = D_HULL**2 / self.S_wing
        cl = math.pi * ar / (1 + math.sqrt(1 + (ar / 2) ** 2)) * alpha
        cd = self.CD0 + cl * cl / (math.pi * 0.7 * ar)
        fd, fl = 0.5 * RHO * ur**2 * self.S_wing * cd, 0.5 * RHO * ur**2 * self.S_wing * cl
        return np.array(
            [-math.cos(alpha) * fd + math.sin(alpha) * fl, 0, -math.sin(alpha) * fd - math.cos(alpha) * fl, 0, 0, 0]
        )

    def cross_flow(self, nu_r):
        dx = L_HULL / 20
        f = np.zeros(6)
        for x in np.linspace(-L_HULL / 2, L_HULL / 2, 21):
            k = 0.5 * RHO * D_HULL * self.cd2d * dx
            uh = abs(nu_r[1] + x * nu_r[5]) * (nu_r[1] + x * nu_r[5])
            f[1] -= k * uh
            f[5] -= k * x * uh
            if self.hp:  # MSS crossFlowDrag.m's heave/pitch strips, as written there
                uv = abs(nu_r[2] + x * nu_r[4]) * (nu_r[2] + x * nu_r[4])
                f[2] -= k * uv
                f[4] -= k * x * uv
        return f

    def restoring(self, phi, th):
        zg, wb = self.r_bg[2], self.W - self.B
        return np.array(
            [
                wb * math.sin(th),
                -wb * math.cos(th) * math.sin(phi),
                -wb * math.cos(th) * math.cos(phi),
                zg * self.W * math.cos(th) * math.sin(phi),
                zg * self.W * math.sin(th),
                0.0,
            ]
        )

    def rhs(self, t, x, tau):
        nu, (phi, th, psi) = x[:6], x[9:]
        R = rot_zyx(phi, th, psi)
        if self.full_attitude:
            vc_b = R.T @ self.current_ned
            nu_r = nu - np.concatenate([vc_b, np.zeros(3)])
            dnu_c = np.concatenate([-np.cross(nu[3:], vc_b), np.zeros(3)])
        else:
            uc, vc = self.vc * math.cos(self.beta_c - psi), self.vc * math.sin(self.beta_c - psi)
            nu_r = nu - np.array([uc, vc, 0, 0, 0, 0])
            dnu_c = np.array([nu[5] * vc, -nu[5] * uc, 0, 0, 0, 0])
        ur = float(np.linalg.norm(nu_r[:3]))
        CA = coriolis(self.MA, nu_r)
        for i, j in [(4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)]:
            CA[i, j] = 0.0
        C = coriolis(self.MRB, nu_r) + CA
        D = self.D.copy()
        D[0, 0] *= math.exp(-3 * ur)
        D[1, 1] *= math.exp(-3 * ur)
        alpha = math.atan2(nu_r[2], nu_r[0])
        force = tau + self.lift_drag(alpha, ur) + self.cross_flow(nu_r) - (C + D) @ nu_r - self.restoring(phi, th)
        nudot = dnu_c + np.linalg.solve(self.M, force)
        T = np.array(
            [
                [1, math.sin(phi) * math.tan(th), math.cos(phi) * math.tan(th)],
                [0, math.cos(phi), -math.sin(phi)],
                [0, math.sin(phi) / math.cos(th), math.cos(phi) / math.cos(th)],
            ]
        )
        return np.concatenate([nudot, R @ nu[:3], T @ nu[3:]])


def rot_zyx(phi, th, psi):
    cz, sz, cy, sy, cx, sx = math.cos(psi), math.sin(psi), math.cos(th), math.sin(th), math.cos(phi), math.sin(phi)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


def step_response(tau_fossen, duration_s=60.0, current_enu=(0.0, 0.0), heading_enu=0.3, run=None, **vcfg):
    """(times, auvsim nu in Fossen's body frame, published nu, auvsim and published NED positions)."""
    sim = make_sim(run=run, current_enu_mps=[current_enu[0], current_enu[1], 0.0], **vcfg)
    sim.reset([0.0, 0.0, 0.0], heading_enu)
    sim.open_loop_wrench = (FLIP * np.asarray(tau_fossen, float)).tolist()
    times = np.arange(1.0, duration_s + 1.0, 1.0)
    got, pos = [], []
    for _ in times:
        sim.advance(1.0)
        tr = sim.truth()
        got.append(FLIP * np.array([*tr.velocity_body_mps, *sim._qvel[3:6]]))
        e, n, u = tr.position_enu_m
        pos.append([n, e, -u])
    ref = Remus100(
        vcfg.get("heave_pitch_crossflow", False),
        current_ned=(current_enu[1], current_enu[0]),
        full_attitude=vcfg.get("current_kinematics") == "full_attitude",
    )
    x0 = np.zeros(12)
    x0[11] = math.pi / 2 - heading_enu
    sol = solve_ivp(
        ref.rhs, (0, duration_s), x0, args=(np.asarray(tau_fossen, float),), t_eval=times, rtol=1e-8, atol=1e-10
    )
    return times, np.array(got), sol.y[:6].T, np.array(pos), sol.y[6:9].T


# Cases in Fossen's frame: [X, Y, Z, K, M, N] (N, N m); current (east, north) m/s.
CASES = {
    "surge": ([4.0, 0, 0, 0, 0, 0], (0.0, 0.0)),
    "yaw": ([0, 0, 0, 0, 0, 0.3], (0.0, 0.0)),
    "sway_yaw": ([3.0, 2.0, 0, 0, 0, -0.3], (0.0, 0.0)),
    "heave_pitch": ([4.0, 0, 2.0, 0, 0.3, 0], (0.0, 0.0)),
    "surge_current": ([4.0, 0, 0, 0, 0, 0], (-0.15, 0.2)),
    "yaw_current": ([1.0, 0, 0, 0, 0, 0.3], (-0.2, -0.1)),
}
# The currents meet the bow (u_r > 0 from the start): Fossen's lift model takes alpha = atan2(w_r, u_r), which jumps
# between +pi and -pi in a flow from astern, so there its heave force flips with the sign of a round-off w_r and
# two integrations of the same equations need not agree.
# Tolerances. The wrench is held for each control period (exponential-Euler damping, mid-hold attitude) and
# MuJoCo integrates at physics_dt, against a continuous LSODA integration at rtol 1e-8; the hold's error is first
# order in the hold (measured: 10x smaller at 100 Hz than at 10 Hz). At 100 Hz the two must agree to 1 % of each
# axis' peak: the equations are the same. At the missions' 10 Hz, 3 % of the peak. Roll is held to an absolute
# 5e-4 rad/s at 100 Hz and 3e-3 rad/s at 10 Hz: its restoring mode (6.4 rad/s, omega * hold = 0.64 at 10 Hz)
# rings for ~1 s after a step (a current switched on at t = 0 excites it most) and the hold lags it. Axes
# that barely move get a floor of 0.02 m/s, 0.005 rad/s and, in roll, 0.01 rad/s. A missing or mis-signed term
# fails this (the heave/pitch cross-flow alone moves heave by > 10 %, see below).
FLOOR = np.array([0.02, 0.02, 0.02, 0.01, 0.005, 0.005])
FINE = RunConfig(physics_dt_s=0.001, control_hz=100.0, nav_hz=10.0)


def max_rel_error(got, want):
    scale = np.maximum(np.max(np.abs(want), axis=0), FLOOR)
    return np.max(np.abs(got - want), axis=0) / scale


@pytest.mark.parametrize("case", list(CASES))
def test_step_response_matches_fossens_remus100(case):
    tau, current = CASES[case]
    _, got, want, pos, want_pos = step_response(tau, current_enu=current, run=FINE)
    main = int(np.argmax(np.abs(tau)))
    assert np.max(np.abs(want[:, main])) > (0.05 if main < 3 else 0.01)  # it really moves
    err = max_rel_error(got, want)
    others = np.delete(err, 3)
    assert np.all(others < 0.01), f"{case}: max velocity difference per axis (share of peak) {np.round(err, 4)}"
    assert np.max(np.abs(got[:, 3] - want[:, 3])) < 5e-4
    travelled = np.max(np.linalg.norm(want_pos - want_pos[0], axis=1)) + 1.0
    drift = np.max(np.linalg.norm(pos - want_pos, axis=1))
    assert drift < 0.01 * travelled, f"{case}: position differs by {drift:.3f} m over {travelled:.1f} m"


@pytest.mark.parametrize("case", list(CASES))
def test_step_response_at_mission_rates_stays_close_to_fossens_remus100(case):
    tau, current = CASES[case]
    _, got, want, pos, want_pos = step_response(tau, current_enu=current)
    err = max_rel_error(got, want)
    others = np.delete(err, 3)
    assert np.all(others < 0.03), f"{case}: max velocity difference per axis (share of peak) {np.round(err, 4)}"
    assert np.max(np.abs(got[:, 3] - want[:, 3])) < 3e-3
    travelled = np.max(np.linalg.norm(want_pos - want_pos[0], axis=1)) + 1.0
    assert np.max(np.linalg.norm(pos - want_pos, axis=1)) < 0.03 * travelled


def test_full_attitude_current_option_matches_the_exact_kinematics():
    tau, current = [2.0, 0, 0, 0, 0.5, 0], (-0.2, -0.1)  # pitched by the moment, head current
    _, got, want, _, _ = step_response(
        tau, duration_s=30.0, current_enu=current, current_kinematics="full_attitude", run=FINE
    )
    assert np.all(max_rel_error(got, want) < 0.01)
    # Fossen's heading-only current differs visibly once the hull pitches in the current: its heave sees no current.
    _, fossen, want_f, _, _ = step_response(tau, duration_s=30.0, current_enu=current, run=FINE)
    assert np.all(max_rel_error(fossen, want_f) < 0.01)
    assert max_rel_error(got, fossen)[2] > 0.3


def test_heave_pitch_crossflow_is_a_named_option_that_matches_mss():
    tau, _ = CASES["heave_pitch"]
    _, off, want_off, _, _ = step_response(tau, duration_s=30.0, run=FINE)
    _, on, want_on, _, _ = step_response(tau, duration_s=30.0, heave_pitch_crossflow=True, run=FINE)
    assert np.all(max_rel_error(on, want_on) < 0.01)
    # The term is large enough that the test above would catch it switched on by default.
    assert max_rel_error(on, want_off)[2] > 0.1
    assert np.max(np.abs(on[:, 2])) < 0.9 * np.max(np.abs(off[:, 2]))


def test_exact_crossflow_integration_differs_from_fossens_strip_sum():
    tau, _ = CASES["yaw"]
    _, strips, want, _, _ = step_response(tau, duration_s=20.0, run=FINE)
    _, exact, _, _, _ = step_response(tau, duration_s=20.0, crossflow_integration="exact", run=FINE)
    # The 21-station sum spans 1.05 L: more yaw damping than the exact integral, hence a lower yaw rate.
    assert np.max(np.abs(exact[:, 5])) > np.max(np.abs(strips[:, 5])) * 1.01
    assert np.all(max_rel_error(strips, want) < 0.01)


def test_parameter_file_holds_fossens_published_hull():
    m, inertia, added = published_constants()
    rb = PARAMS.rigid_body
    assert rb.mass_kg == pytest.approx(m, rel=1e-5)
    assert rb.inertia_cg_kgm2 == pytest.approx(inertia, rel=1e-5)
    assert PARAMS.added_mass == pytest.approx(added, rel=1e-5)
    assert PARAMS.water_density_kgpm3 == RHO
    assert (PARAMS.hull.length_m, PARAMS.hull.diameter_m) == (L_HULL, D_HULL)
    assert rb.cg_body_m == [0.0, 0.0, -0.02]  # 0.02 m below the CB (z up)
    model = mujoco.MjModel.from_xml_path(str(PARAMS.mjcf_path))
    assert float(model.body("auv").mass[0]) == pytest.approx(m, rel=1e-5)


def test_initial_sway_acceleration_includes_sway_roll_coupling():
    y_n = 5.0
    sim = make_sim()
    sim.reset([0.0, 0.0, 0.0], 0.0)
    sim.open_loop_wrench = [0.0, y_n, 0.0, 0.0, 0.0, 0.0]
    sim.advance(sim.dt)
    a_sway = float(sim.data.qacc[sim.da + 1])  # heading 0: world y is body y
    want = -np.linalg.solve(Remus100().M, np.array([0, -y_n, 0, 0, 0, 0]))[1]  # Fossen's y is auvsim's -y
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


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("vehicle.crossflow_integration=trapezoid", "vehicle.crossflow_integration"),
        ("vehicle.current_kinematics=ned", "vehicle.current_kinematics"),
        ("vehicle.heave_pitch_crossflow=maybe", "vehicle.heave_pitch_crossflow"),
    ],
)
def test_bad_hull_options_are_one_line_errors(auvsim_cli, setting, field):
    rc, err = auvsim_cli(["routes", "--set", setting])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvsim: error:") and field in lines[0]


@pytest.mark.parametrize("integration", ["fossen_strips", "exact"])
def test_crossflow_sums_match_a_direct_strip_sum(integration):
    from auvsim.vehicle.hydro import FossenHydro

    hyd = FossenHydro(PARAMS, PARAMS.rigid_body.mass_kg, np.array(PARAMS.rigid_body.inertia_cg_kgm2), 9.81,
                      crossflow_integration=integration)  # fmt: skip
    if integration == "exact":
        xs = (np.arange(20000) + 0.5) / 20000 * L_HULL - L_HULL / 2
        dx = L_HULL / 20000
    else:
        xs, dx = np.linspace(-L_HULL / 2, L_HULL / 2, 21), L_HULL / 20
    for v, r in [(0.3, 0.1), (-0.3, 0.1), (0.05, 0.4), (-0.02, -0.3), (0.0, 0.2), (0.2, 0.0), (0.0, 0.0)]:
        y = v + r * xs
        want = [np.sum(np.abs(y) * y) * dx, np.sum(xs * np.abs(y) * y) * dx, np.sum(np.abs(y)) * dx]
        want.append(np.sum(xs * xs * np.abs(y)) * dx)
        assert hyd.crossflow(v, r) == pytest.approx(want, rel=1e-4, abs=1e-9), (v, r)


def _enu_to_ned_euler(rm: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles of Fossen's body (x fwd, y stbd, z down) in NED from an auvsim body-to-ENU rotation."""
    a = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    r = a @ rm @ np.diag([1.0, -1.0, -1.0])
    return math.atan2(r[2, 1], r[2, 2]), -math.asin(r[2, 0]), math.atan2(r[1, 0], r[0, 0])


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("kinematics", ["fossen_yaw_only", "full_attitude"])
def test_accelerations_equal_fossens_remus100_at_random_states(seed, kinematics):
    """No integration: the acceleration auvsim hands MuJoCo equals remus100's nu_dot at arbitrary states."""
    from scipy.spatial.transform import Rotation

    from auvsim.vehicle.hydro import FossenHydro, current_for_hydro

    rng = np.random.default_rng(seed)
    hyd = FossenHydro(PARAMS, PARAMS.rigid_body.mass_kg, np.array(PARAMS.rigid_body.inertia_cg_kgm2), G,
                      current_kinematics=kinematics)  # fmt: skip
    nu = np.concatenate([[rng.uniform(0.4, 1.0)], rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.4, 0.4, 3)])
    rm = Rotation.from_euler("ZYX", [rng.uniform(-3, 3), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)]).as_matrix()
    current_enu = (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0)
    tau_thr = rng.uniform(-3, 3, 6)
    g_body = tuple(rm.T @ np.array([0.0, 0.0, -1.0]))
    cb = current_for_hydro(hyd, tuple(rm.ravel()), current_enu)
    tau_h, _ = hyd.forces(tuple(nu), g_body, cb)
    acc = hyd.m_inv @ (np.array(tau_h) + tau_thr - np.array(hyd.crb_times_nu(tuple(nu))))
    ref = Remus100(current_ned=(current_enu[1], current_enu[0]), full_attitude=kinematics == "full_attitude")
    x = np.zeros(12)
    x[:6] = FLIP * nu
    x[9:] = _enu_to_ned_euler(rm)
    want = ref.rhs(0.0, x, FLIP * tau_thr)[:6]
    assert FLIP * acc == pytest.approx(want, rel=2e-5, abs=1e-8)  # models/auv.json holds 6-7 digits


def test_linearised_rates_follow_the_force_jacobian():
    """The exponential-Euler hold uses d_i / M_ii; it must track -d tau_i / d nu_i of the actual forces."""
    from auvsim.vehicle.hydro import FossenHydro

    for hp in (False, True):
        hyd = FossenHydro(PARAMS, PARAMS.rigid_body.mass_kg, np.array(PARAMS.rigid_body.inertia_cg_kgm2), G,
                          heave_pitch_crossflow=hp)  # fmt: skip
        for nu in [
            (0.5, 0.05, 0.02, 0.0, 0.01, 0.03),
            (0.25, 0.1, -0.05, 0.0, -0.05, 0.2),
            (0.05, 0.2, 0.1, 0, 0.1, 0.1),
        ]:
            g = (0.0, 0.0, -1.0)
            _, info = hyd.forces(nu, g, (0.0, 0.0, 0.0))
            for i in (0, 1, 2, 4, 5):
                h = 1e-6
                up, dn = list(nu), list(nu)
                up[i] += h
                dn[i] -= h
                jac = -(hyd.forces(tuple(up), g, (0, 0, 0))[0][i] - hyd.forces(tuple(dn), g, (0, 0, 0))[0][i]) / (2 * h)
                # Lift/drag at a large angle of attack (third state) is linearised loosely: 25 %.
                assert info["rates"][i] == pytest.approx(jac / hyd.mdiag[i], rel=0.25, abs=0.005), (hp, nu, i)


def test_hoerner_crossflow_drag_falls_as_the_section_flattens():
    from auvsim.vehicle import hydro

    ratio = np.asarray(hydro._HOERNER_B_OVER_2T)
    cd = np.asarray(hydro._HOERNER_CD)
    assert np.all(np.diff(ratio) > 0)
    assert np.all(np.diff(cd) <= 0)  # Hoerner's curve: a flatter section sheds less cross-flow drag
    assert hydro.hoerner_crossflow_cd(0.2, 0.2) == pytest.approx(1.2, abs=0.05)  # circular section (B = T)
    flat = [hydro.hoerner_crossflow_cd(b, 0.1) for b in np.linspace(0.05, 0.8, 40)]
    assert np.all(np.diff(flat) <= 1e-12)


def test_exponential_euler_factor_is_exact_for_linear_damping_under_a_held_force():
    from auvsim.vehicle.hydro import etd_factors

    k, hold_s, accel = 0.8, 0.05, 2.0
    (f,) = etd_factors((k,), hold_s)
    # dv/dt = accel - k v from v = 0 over one hold: exact v = accel (1 - e^-kh) / k = accel * hold * factor
    assert accel * hold_s * f == pytest.approx(accel * (1 - math.exp(-k * hold_s)) / k, rel=1e-12)
    assert etd_factors((0.0,), hold_s) == (1.0,)  # no damping: plain Euler
    assert etd_factors((1e-12,), 1.0)[0] == pytest.approx(1.0, abs=1e-9)


def test_world_current_seen_from_an_arbitrarily_turned_hull_is_r_transpose_v():
    from scipy.spatial.transform import Rotation

    from auvsim.vehicle.hydro import FossenHydro, current_for_hydro

    hyd = FossenHydro(PARAMS, PARAMS.rigid_body.mass_kg, np.array(PARAMS.rigid_body.inertia_cg_kgm2), G,
                      current_kinematics="full_attitude")  # fmt: skip
    rm = Rotation.from_euler("ZYX", [0.7, 0.25, -0.3]).as_matrix()
    v_world = np.array([0.3, -0.2, 0.05])
    got = current_for_hydro(hyd, tuple(rm.ravel()), tuple(v_world))
    np.testing.assert_allclose(np.asarray(got)[:3], rm.T @ v_world, atol=1e-12)


def _crb_fossen(m_rb: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Fossen (2011) Theorem 3.2: C_RB(nu) from M_RB alone, an independent route to C_RB(nu) nu."""
    from auvsim.vehicle.hydro import skew

    a = m_rb[:3, :3] @ nu[:3] + m_rb[:3, 3:] @ nu[3:]
    b = m_rb[3:, :3] @ nu[:3] + m_rb[3:, 3:] @ nu[3:]
    c = np.zeros((6, 6))
    c[:3, 3:] = -skew(a)
    c[3:, :3] = -skew(a)
    c[3:, 3:] = -skew(b)
    return c @ nu


def test_rigid_body_coriolis_matches_fossen_for_an_off_axis_centre_of_gravity():
    # A CG off all three axes gives the inertia about the origin products of inertia (-m S(r_g)^2), which
    # the shipped hull (CG on the z axis) never exercises.
    import dataclasses

    from auvsim.vehicle.hydro import FossenHydro

    rb = dataclasses.replace(PARAMS.rigid_body, cg_body_m=[0.05, -0.03, 0.02])
    params = dataclasses.replace(PARAMS, rigid_body=rb)
    hyd = FossenHydro(params, rb.mass_kg, np.array(rb.inertia_cg_kgm2), 9.81)
    assert np.count_nonzero(hyd.inertia_o - np.diag(np.diag(hyd.inertia_o))) == 6
    rng = np.random.default_rng(4)
    for _ in range(20):
        nu = rng.normal(0.0, [0.5, 0.3, 0.3, 0.4, 0.4, 0.4])
        got = np.array(hyd.crb_times_nu(tuple(nu)))
        np.testing.assert_allclose(got, _crb_fossen(hyd.m_rb, nu), rtol=1e-12, atol=1e-12)
        # C_RB is skew-symmetric: it does no work.
        assert abs(float(nu @ got)) < 1e-10
