"""The compiled vehicle tick against the Python reference model (controller, thrusters, Fossen forces, EKF)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from auvsim.config import RunConfig, VehicleConfig
from auvsim.seabed import Seabed
from auvsim.vehicle import ControlInput, GuidanceTarget, VehicleParams, VehicleSim
from auvsim.vehicle import compiled as fast

ROOT = Path(__file__).resolve().parents[1]
PARAMS = VehicleParams.load(ROOT / "models" / "auv.json")
TOL = 1e-9

HYDRO_OPTIONS = [
    {},
    {"heave_pitch_crossflow": True},
    {"crossflow_integration": "exact"},
    {"current_kinematics": "full_attitude", "heave_pitch_crossflow": True},
    {"zero_munk_terms": False},
]


def make_sim(tick="compiled", seed=1, terrain=None, **vcfg):
    model = mujoco.MjModel.from_xml_path(str(PARAMS.mjcf_path))
    data = mujoco.MjData(model)
    cfg = VehicleConfig(tick=tick, **vcfg)
    return VehicleSim(model, data, PARAMS, cfg, RunConfig(), np.random.default_rng(seed), terrain_height_m=terrain)


def close(a, b, tol=TOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.allclose(a, b, rtol=tol, atol=tol, equal_nan=True)


def random_state(rng, sim):
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    sim._qpos[:] = [*rng.uniform(-5, 5, 3), *quat]
    sim._qvel[:] = np.concatenate([rng.normal(0, 0.6, 3), rng.normal(0, 0.5, 3)])
    # Half the states without a current, half in one (zero current skips the current terms).
    sim._current_var = list(rng.normal(0, 0.3, 2)) if rng.random() < 0.5 else [-c for c in sim.current_mean_enu[:2]]


@pytest.mark.parametrize("opts", HYDRO_OPTIONS)
def test_held_force_matches_the_python_model_on_random_states(opts):
    opts = dict(opts)
    full_munk = not opts.pop("zero_munk_terms", True)
    sim = make_sim(tick="python", **opts)
    if full_munk:  # the full added-mass Coriolis matrix (a params-file option, not a config knob)
        sim.hydro.zero_munk = False
        # and a full inertia tensor about the origin (this hull's is diagonal, so its off-diagonal terms would
        # go untested): both the reference and the compiled tick read `_io`.
        io = np.asarray(sim.hydro._io) + 0.3 * np.array([[0, 1, -2], [1, 0, 3], [-2, 3, 0]])
        sim.hydro._io = tuple(tuple(row) for row in io.tolist())
    hp = fast.pack_hydro(sim.hydro)
    rng = np.random.default_rng(7)
    xfrc, acc = np.zeros(6), np.zeros(6)
    for _ in range(300):
        random_state(rng, sim)
        tau = rng.normal(0, 20, 6)
        acc_py = sim.apply_forces(tau)
        ref = np.array(sim.data.xfrc_applied[sim.body_id])
        fast.held_force(tau, sim._qpos, sim._qvel, np.array(sim.current_enu_mps()), hp, sim.hold_s, xfrc, acc)
        assert close(xfrc, ref) and close(acc, acc_py)
        assert np.abs(ref).max() > 1.0  # a real force, not two zeros agreeing


def _random_input(rng) -> ControlInput:
    lock = rng.random() > 0.2
    vals = dict(
        x_m=rng.uniform(-20, 20),
        y_m=rng.uniform(-20, 20),
        heading_rad=rng.uniform(-math.pi, math.pi),
        pitch_rad=rng.normal(0, 0.1),
        u_ground_mps=rng.normal(0.25, 0.2) if lock else math.nan,
        v_ground_mps=rng.normal(0, 0.1) if lock else math.nan,
        w_ground_mps=rng.normal(0, 0.1) if lock else math.nan,
        u_water_mps=rng.normal(0.25, 0.2),
        v_water_mps=rng.normal(0, 0.1),
        q_radps=rng.normal(0, 0.1),
        r_radps=rng.normal(0, 0.2),
        altitude_m=rng.uniform(0.5, 4.0) if rng.random() > 0.2 else math.nan,
    )
    return ControlInput(**vals)


def test_controller_and_thrusters_match_the_python_model_step_by_step():
    sim = make_sim(tick="python")
    ft = fast.FastTick(sim)
    rng = np.random.default_rng(3)
    c, thr = sim.controller, sim.thrusters
    saturated = 0
    for k in range(600):
        if k % 50 == 0:  # new lines, a degenerate one, and no target at all
            choice = rng.integers(3)
            if choice == 0:
                c.target = None
            else:
                end = rng.uniform(-30, 30, 2) if choice == 1 else np.zeros(2) + 1e-4
                c.set_target(GuidanceTarget(np.zeros(2), end, rng.uniform(0.1, 1.5), 1.5))
        z = _random_input(rng)
        sim._ctrl_in = z
        ft.load(sim)
        wrench_py = c.compute(z, sim.cfg.speed_mps, sim.cfg.altitude_m)
        cmd = thr.allocate(wrench_py)
        tau_py = thr.step(cmd)
        wrench, tau = np.zeros(6), np.zeros(6)
        fast.controller_compute(ft.z, ft.st, ft.cp, wrench)
        fast.thrusters_allocate_step(wrench, ft.tp, ft.st, tau)
        assert close(wrench, wrench_py) and close(tau, tau_py)
        n = thr.n
        assert close(ft.st[fast.ST_THR : fast.ST_THR + n], thr.thrust_n)
        for i, name in fast._CTRL_FIELDS:
            assert close(ft.st[i], getattr(c, name)), name
        assert close(ft.st[[fast.CUR_X, fast.CUR_Y]], c.current_est)
        assert close(
            ft.st[fast.I_XTRACK : fast.I_W_CMD + 1],
            [c.info[k] for k in ("cross_track_m", "heading_cmd_rad", "crab_rad", "w_cmd_mps")],
        )
        saturated += any(abs(t - lim) < 1e-9 for t, lim in zip(cmd, thr._hi, strict=True))
    assert saturated > 5  # the saturated branch of the allocation was exercised


def test_ekf_predict_matches_the_python_filter():
    sim = make_sim(tick="python")
    ekf = sim.ekf
    ekf.reset((1.0, 2.0), 0.5)
    x, p, ea = ekf.x.copy(), ekf.p.copy(), np.zeros(7)
    rng = np.random.default_rng(5)
    s = PARAMS.sensors
    for k in range(400):
        lock = not (50 <= k < 80 or rng.random() < 0.05)
        vel = tuple(rng.normal([0.25, 0.0, 0.0], 0.1)) if lock else None
        rpy = tuple(rng.normal(0, [0.05, 0.05, 2.0]))
        ekf.x[2:] = x[2:] = rng.normal(0, [0.01, 0.005])
        dt = 0.1 if k else 0.0
        ekf.predict(dt, vel, rpy, lock)
        sv = s.dvl_velocity_sigma_mps if lock else s.no_lock_velocity_sigma_mps
        fast.ekf_predict(x, p, ea, dt, *(vel or (0.0, 0.0, 0.0)), *rpy, lock, sv, s.ahrs_heading_sigma_rad)
        assert close(x, ekf.x) and close(p, ekf.p)
        assert close(ea[fast.EA_DIST], ekf.distance_m) and close(ea[[fast.EA_VWX, fast.EA_VWY]], ekf.velocity_world)
    assert ekf.distance_m > 5.0


def _closed_loop(tick, opts, seconds=40.0):
    opts = dict(opts)
    start_alt = opts.pop("start_altitude_m", 1.6)
    seabed = Seabed(2)
    sim = make_sim(tick=tick, seed=4, terrain=seabed.height_m, current_enu_mps=[0.05, -0.08, 0.0], **opts)
    sim.reset([0.0, 0.0, float(seabed.height_m(0.0, 0.0)) + start_alt], 0.3)
    rows = []
    targets = [((0.0, 0.0), (12.0, 3.0)), ((12.0, 3.0), (12.0, 12.0)), ((12.0, 12.0), (12.0, 12.0))]
    for k in range(int(seconds)):
        if k % 15 == 0:
            sim.set_target(GuidanceTarget(*targets[(k // 15) % 3], 0.3, 1.5))
        sim.advance(1.0)
        tr, nav = sim.truth(), sim.nav()
        rows.append(
            np.concatenate(
                [
                    tr.position_enu_m,
                    tr.rpy_rad,
                    tr.velocity_body_mps,
                    nav.position_enu_m,
                    nav.position_cov_m2.ravel(),
                    [nav.altitude_m],
                    nav.velocity_body_mps,
                ]
            )
        )
    return np.array(rows), sim


@pytest.mark.parametrize(
    "opts",
    [
        {},
        {"current_kinematics": "full_attitude", "current_variation_mps": 0.05},
        {"usbl_interval_s": 7.0, "start_sigma_m": 3.0},  # USBL fixes go through the Python nav tick
        {"start_altitude_m": 31.0},  # beyond the DVL's range: no bottom lock until it has descended
    ],
)
def test_closed_loop_mission_segment_is_the_same_compiled_or_python(opts):
    ref, sim_py = _closed_loop("python", opts)
    got, sim_c = _closed_loop("compiled", opts)
    assert np.ptp(ref[:, 0]) > 3.0  # it went somewhere
    assert sim_c.usbl_fixes == sim_py.usbl_fixes == (5 if "usbl_interval_s" in opts else 0)
    if "start_altitude_m" in opts:
        assert np.isnan(ref[:, 16]).any() and np.isfinite(ref[-1, 16])  # no lock, then it found the seabed
    assert close(got, ref)
    assert close(sim_c.ekf.distance_m, sim_py.ekf.distance_m) and close(
        sim_c.thrusters.thrust_n, sim_py.thrusters.thrust_n
    )
    assert sim_c.controller.info.keys() == sim_py.controller.info.keys()
    assert close(list(sim_c.controller.info.values()), list(sim_py.controller.info.values()))


def test_open_loop_step_response_is_the_same_compiled_or_python():
    out = []
    for tick in ("python", "compiled"):
        sim = make_sim(tick=tick)
        sim.reset([0.0, 0.0, -10.0], 0.0)
        sim.open_loop_wrench = [30.0, 0.0, 5.0, 0.0, 0.0, 2.0]
        traj = []
        for _ in range(30):
            sim.advance(0.5)
            traj.append(np.concatenate([sim._qpos, sim._qvel]))
        out.append(np.array(traj))
    assert out[0][-1, 0] > 1.0 and close(out[1], out[0])


def test_bad_tick_choice_is_a_one_line_config_error():
    from auvsim.config import load_config
    from auvsim.errors import ConfigError

    with pytest.raises(ConfigError, match=r"vehicle\.tick"):
        load_config(None, ["vehicle.tick=fortran"])


def test_compiled_terrain_lookup_matches_the_python_cache_across_many_tiles():
    from auvsim.vehicle.navigation import TerrainCache

    seabed = Seabed(3)
    ref, tc = TerrainCache(seabed.height_m), TerrainCache(seabed.height_m)
    sim = make_sim(terrain=seabed.height_m)
    sp, miss = sim._fast.sp, np.zeros(2, np.int64)
    rng = np.random.default_rng(0)
    loads = 0
    for x, y in rng.uniform(-100, 100, (400, 2)):  # ~150 tiles of 16 m: the 16 slots are refilled many times
        h = fast.terrain_lookup(tc.slot_keys, tc.slot_tiles, sp, x, y, miss)
        if h != h:
            tc.load_slot(int(miss[0]), int(miss[1]))
            loads += 1
            h = fast.terrain_lookup(tc.slot_keys, tc.slot_tiles, sp, x, y, miss)
        assert h == pytest.approx(ref(x, y), abs=1e-12) and h == pytest.approx(float(seabed.height_m(x, y)), abs=0.01)
    assert loads > 16


@pytest.mark.parametrize("opts", [{}, {"usbl_interval_s": 7.0, "start_sigma_m": 3.0}, {"start_altitude_m": 31.0}])
def test_one_compiled_call_per_advance_is_bit_identical_to_the_per_tick_loop(opts):
    # frame_loop steps MuJoCo from compiled code; nav ticks it cannot run (USBL fixes, new normal blocks,
    # terrain tiles to load) come back to Python mid-advance. Every state must match the per-tick loop exactly.
    runs = []
    for one_call in (False, True):
        sim = make_sim(tick="compiled", seed=4, terrain=Seabed(2).height_m, current_enu_mps=[0.05, -0.08, 0.0])
        sim.frame_loop = one_call
        alt = opts.get("start_altitude_m", 1.6)
        sim.cfg.usbl_interval_s = opts.get("usbl_interval_s", 0.0)
        sim.reset([0.0, 0.0, float(Seabed(2).height_m(0.0, 0.0)) + alt], 0.3)
        rows = []
        for k in range(60):  # 60 s: 600 nav ticks, so the 4096-normal block is refilled mid-advance
            if k % 15 == 0:
                sim.set_target(GuidanceTarget((0.0, 0.0), (30.0, 8.0 * (-1) ** (k // 15)), 0.5, 1.5))
            sim.advance(1.0)
            tr, nav = sim.truth(), sim.nav()
            rows.append(
                np.concatenate(
                    [sim._qpos, sim._qvel, sim.data.xfrc_applied[sim.body_id], nav.position_enu_m,
                     nav.position_cov_m2.ravel(), [nav.altitude_m, tr.altitude_m], sim.thrusters.thrust_n]
                )
            )  # fmt: skip
        runs.append((np.array(rows), sim.usbl_fixes, sim.step_count, int(sim._fast.loop_out[0])))
    (ref, fixes_ref, steps_ref, _), (got, fixes, steps, loop_step) = runs
    assert np.ptp(ref[:, 0]) > 5.0 and steps == steps_ref == 6000
    assert loop_step == steps  # the last advance ended inside frame_loop, not in the per-tick loop
    assert fixes == fixes_ref == (8 if "usbl_interval_s" in opts else 0)
    np.testing.assert_array_equal(got, ref)


def test_the_compiled_tick_steps_mujoco_from_compiled_code_by_default():
    assert make_sim(tick="compiled").frame_loop and not make_sim(tick="python").frame_loop
    assert fast.mj_step_address() == fast.mj_step_address() > 0
