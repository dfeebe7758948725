"""VehicleSim: the AUV in a MuJoCo model, Fossen forces and control at a fixed rate with physics substeps.

Rates (documented choice): physics dt 0.01 s (run.physics_dt_s), hydro+control 10 Hz, navigation 10 Hz, i.e.
10 physics substeps per held force. Stability: damping is integrated with exponential-Euler factors
(stable for any hold); the stiffest term is the roll restoring oscillator (6.4 rad/s, period ~1 s), stable
for omega * hold <= 1.3 (control_hz >= 5 Hz), checked at construction. physics dt 0.02 s is equally
accurate for this free body (the forces are held anyway) and halves the MuJoCo cost.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from auvsim.config import RunConfig, VehicleConfig
from auvsim.errors import ConfigError
from auvsim.types import NavEstimate, TruthState
from auvsim.vehicle.control import ControlInput, Controller, GuidanceTarget
from auvsim.vehicle.hydro import FossenHydro, current_for_hydro, etd_factors
from auvsim.vehicle.navigation import DeadReckoningEKF, DriftModel, NavSensors, TerrainCache, TileStore
from auvsim.vehicle.params import VehicleParams, VehicleParamsError
from auvsim.vehicle.thrusters import ThrusterSet


def whole_multiple(period_s: float, dt_s: float, what: str) -> int:
    """Number of physics steps in `period_s`; raises ConfigError unless it is a whole number >= 1."""
    k = round(period_s / dt_s)
    if k < 1 or abs(k * dt_s - period_s) > 1e-9 * max(1.0, period_s):
        raise ConfigError(
            f"{what}: its period {period_s:g} s is not a whole multiple of run.physics_dt_s = {dt_s:g} s "
            f"(choose rates whose period is k * physics_dt_s, e.g. {1.0 / (max(k, 1) * dt_s):g} Hz)"
        )
    return k


def quat_to_mat(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """Row-major body-to-world rotation from a unit quaternion."""
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def quat_to_rpy(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of the body; yaw from ENU east, counter-clockwise."""
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class VehicleSim:
    """One AUV: hydrodynamics, thrusters, sensors, navigation and control around a MuJoCo model.

    Hydrodynamics and control run every `run.control_hz`, navigation every `run.nav_hz`; between ticks the
    forces are held in `xfrc_applied` and MuJoCo takes `nstep` physics steps (Python per physics step
    costs ~7x the step). The held force uses exponential-Euler factors for the damping, the mean thrust of
    the first-order thruster response and the restoring force at the mid-hold attitude, so the hold is
    stable and accurate at 10 Hz.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        params: VehicleParams,
        vehicle_cfg: VehicleConfig,
        run_cfg: RunConfig,
        rng: np.random.Generator,
        *,
        prefix: str = "",
        terrain_height_m: Callable | None = None,
        seabed_depth_m: float = 0.0,
        terrain_tiles: TileStore | None = None,
    ):
        self.model, self.data, self.params = model, data, params
        self.cfg, self.run_cfg, self.rng = vehicle_cfg, run_cfg, rng
        self.prefix = prefix
        self.seabed_depth_m = float(seabed_depth_m)
        dt = run_cfg.physics_dt_s
        self.k_ctrl = whole_multiple(1.0 / run_cfg.control_hz, dt, f"run.control_hz = {run_cfg.control_hz:g}")
        self.k_nav = whole_multiple(1.0 / run_cfg.nav_hz, dt, f"run.nav_hz = {run_cfg.nav_hz:g}")
        self.dt = dt
        self.hold_s = self.k_ctrl * dt
        # MuJoCo's fluid model has no buoyancy and no added-mass acceleration: switch it off, Fossen replaces it.
        model.opt.timestep = dt
        model.opt.density = 0.0
        model.opt.viscosity = 0.0
        try:
            body = model.body(prefix + params.body)
            joint = model.joint(prefix + params.joint)
        except KeyError as exc:
            raise VehicleParamsError(
                f"{params.path}: body {prefix + params.body!r} / joint {prefix + params.joint!r} not in the model ({exc})"
            ) from None
        self.body_id = body.id
        self.qa = int(joint.qposadr[0])
        self.da = int(joint.dofadr[0])
        mass = float(model.body_mass[body.id])
        inertia = np.array(model.body_inertia[body.id])
        ipos = np.array(model.body_ipos[body.id])
        rb = params.rigid_body
        if not np.allclose(model.body_iquat[body.id], [1, 0, 0, 0], atol=1e-6):
            raise VehicleParamsError(f"{params.mjcf}: body {params.body!r} inertia must be aligned with the body axes")
        for name, got, want in (
            ("mass_kg", [mass], [rb.mass_kg]),
            ("inertia_cg_kgm2", inertia, rb.inertia_cg_kgm2),
            ("cg_body_m", ipos, rb.cg_body_m),
        ):
            if not np.allclose(got, want, rtol=1e-3, atol=1e-6):
                raise VehicleParamsError(
                    f"{params.path}: rigid_body.{name} = {list(want)} but the MJCF body has {np.round(got, 6).tolist()}; "
                    "make the JSON and the MJCF agree"
                )
        self.g_mps2 = float(np.linalg.norm(model.opt.gravity))
        self.hydro = FossenHydro(
            params,
            mass,
            inertia,
            self.g_mps2,
            heave_pitch_crossflow=vehicle_cfg.heave_pitch_crossflow,
            crossflow_integration=vehicle_cfg.crossflow_integration,
            current_kinematics=vehicle_cfg.current_kinematics,
        )
        # The stiffest term is the roll/pitch restoring oscillator (damping is exponential-Euler, always stable):
        # measured stable up to omega * hold ~ 1.3 (roll, 10 deg release), unstable at 3.2.
        omega = self.hydro.restoring_omega_radps
        if omega * self.hold_s > 1.3:
            raise ConfigError(
                f"run.control_hz = {run_cfg.control_hz:g}: a {self.hold_s:g} s force hold is too long for the "
                f"roll/pitch mode ({omega:.2f} rad/s); use control_hz >= {omega / 1.3:.1f}"
            )
        positions = []
        for t in params.thrusters:
            try:
                site = model.site(prefix + t.site)
            except KeyError:
                raise VehicleParamsError(f"{params.path}: thruster site {prefix + t.site!r} not in the model") from None
            if int(model.site_bodyid[site.id]) != body.id:
                raise VehicleParamsError(f"{params.path}: thruster site {t.site!r} is not on body {params.body!r}")
            positions.append(np.array(model.site_pos[site.id]))
        self.thrusters = ThrusterSet(params.thrusters, np.array(positions), self.hold_s)
        try:
            self.dvl_pos_body = tuple(float(v) for v in model.site(prefix + params.sensors.dvl_site).pos)
        except KeyError:
            raise VehicleParamsError(
                f"{params.path}: DVL site {prefix + params.sensors.dvl_site!r} not in the model"
            ) from None
        self.controller = Controller(params.control, self.hydro.mdiag, self.hydro.d_lin, self.hydro.x_uu, self.hold_s)
        drift = DriftModel.from_drift(vehicle_cfg.nav_drift_frac, params.sensors.heading_share_of_drift)
        self.sensors = NavSensors(params.sensors, drift, rng)
        self.ekf = DeadReckoningEKF(params.sensors, drift)
        self.terrain = TerrainCache(terrain_height_m, store=terrain_tiles)
        self.current_mean_enu = tuple(float(c) for c in vehicle_cfg.current_enu_mps)
        if len(self.current_mean_enu) != 3:
            raise ConfigError(f"vehicle.current_enu_mps = {vehicle_cfg.current_enu_mps!r}: expected [east, north, up]")
        self._m_rb = self.hydro.m_rb
        self._m_inv = self.hydro.m_inv
        self._qpos = data.qpos[self.qa : self.qa + 7]
        self._qvel = data.qvel[self.da : self.da + 6]
        self.usbl_fixes = 0
        self.step_count = 0
        # A body wrench [X, Y, Z, K, M, N] at the origin that replaces control + thrusters (tests, experiments).
        self.open_loop_wrench: list[float] | None = None
        self.info: dict[str, object] = {}
        # The compiled tick (auvsim/vehicle/compiled.py) by default; "python" runs the reference model.
        self._fast = None
        # With the compiled tick, each advance runs in one compiled call (`frame_loop`); False keeps the per-tick
        # Python loop over the same kernels (the tests compare the two bit for bit).
        self.frame_loop = False
        if vehicle_cfg.tick == "compiled":
            from auvsim.vehicle.compiled import FastTick, mj_step_address

            # The bindings' raw model/data pointers and the C mj_step (else the per-tick loop runs).
            self.frame_loop = hasattr(model, "_address") and hasattr(data, "_address") and bool(mj_step_address())
            self._fast = FastTick(self)
            self._xfrc = data.xfrc_applied[self.body_id]
        self.reset(np.array(data.qpos[self.qa : self.qa + 3]), 0.0)

    # ------------------------------------------------------------------ public API
    @property
    def t_s(self) -> float:
        return self.step_count * self.dt

    def reset(self, position_enu_m, heading_rad: float) -> None:
        """Place the vehicle at rest; the navigation estimate starts with an error of `start_sigma_m`."""
        pos = np.asarray(position_enu_m, float).reshape(3)
        d = self.data
        d.qpos[self.qa : self.qa + 3] = pos
        d.qpos[self.qa + 3 : self.qa + 7] = (math.cos(heading_rad / 2), 0.0, 0.0, math.sin(heading_rad / 2))
        d.qvel[self.da : self.da + 6] = 0.0
        d.xfrc_applied[self.body_id] = 0.0
        mujoco.mj_forward(self.model, d)
        self.step_count = 0
        self.thrusters.reset()
        self.controller.reset(heading_rad)
        self.controller.target = None
        self.sensors.draw_errors()
        sigma0 = self.cfg.start_sigma_m
        est0 = pos[:2] + self.rng.normal(0.0, sigma0, 2) if sigma0 > 0 else pos[:2]
        self.ekf.reset(est0, sigma0)
        self._nav_started = False
        self.transceiver_xy = (float(pos[0]), float(pos[1]))
        self._next_usbl_s = self.cfg.usbl_interval_s if self.cfg.usbl_interval_s > 0 else math.inf
        sv = self.cfg.current_variation_mps
        self._current_var = [float(x) for x in self.rng.normal(0.0, sv, 2)] if sv > 0 else [0.0, 0.0]
        self._meas: dict[str, object] = {}
        self._ctrl_in: ControlInput | None = None
        q = self._qpos.tolist()
        self._nav_tick(q, self._qvel.tolist(), quat_to_mat(q[3], q[4], q[5], q[6]))

    def set_target(self, target: GuidanceTarget) -> None:
        self.controller.set_target(target)

    def advance(self, duration_s: float) -> None:
        """Simulate `duration_s` (a whole number of physics steps)."""
        n = round(duration_s / self.dt)
        if n < 0 or abs(n * self.dt - duration_s) > 1e-9 * max(1.0, duration_s):
            raise ValueError(f"advance({duration_s!r}): not a whole number of physics steps of {self.dt:g} s")
        end = self.step_count + n
        if self._fast is not None:
            self._fast.load(self)
            try:
                self._advance_compiled(end)
            finally:
                self._fast.store(self)
            return
        kc, kn = self.k_ctrl, self.k_nav
        model, data = self.model, self.data
        while self.step_count < end:
            s = self.step_count
            if s % kc == 0:
                q = self._qpos.tolist()
                self._control_tick(q, self._qvel.tolist(), quat_to_mat(q[3], q[4], q[5], q[6]))
            nxt = min((s // kc + 1) * kc, (s // kn + 1) * kn, end)
            mujoco.mj_step(model, data, nstep=nxt - s)
            self.step_count = nxt
            # Navigation after the step, so nav() at the end of advance() is current.
            if nxt % kn == 0:
                q = self._qpos.tolist()
                self._nav_tick(q, self._qvel.tolist(), quat_to_mat(q[3], q[4], q[5], q[6]))

    def _advance_compiled(self, end: int) -> None:
        from auvsim.vehicle.compiled import Z_CUR, control_tick, held_force

        z, fast = self._fast.z, self._fast
        z[Z_CUR : Z_CUR + 3] = self.current_enu_mps()
        vary = self.cfg.current_variation_mps > 0
        if self.frame_loop and not vary and self.open_loop_wrench is None and self._nav_started:
            self._advance_frame_loop(end)
            return
        kc, kn = self.k_ctrl, self.k_nav
        model, data = self.model, self.data
        qpos, qvel, xfrc, hold = self._qpos, self._qvel, self._xfrc, self.hold_s
        while self.step_count < end:
            s = self.step_count
            if s % kc == 0:
                if vary:
                    self._current_step()
                    z[Z_CUR : Z_CUR + 3] = self.current_enu_mps()
                if self.open_loop_wrench is not None:
                    held_force(
                        np.asarray(self.open_loop_wrench, float), qpos, qvel, z[Z_CUR:], fast.hp, hold, xfrc, fast.acc
                    )
                else:
                    control_tick(z, fast.st, fast.cp, fast.tp, fast.hp, qpos, qvel, hold, xfrc, fast.acc)
            nxt = min((s // kc + 1) * kc, (s // kn + 1) * kn, end)
            mujoco.mj_step(model, data, nstep=nxt - s)
            self.step_count = nxt
            if nxt % kn == 0:
                self._nav_compiled()

    def _advance_frame_loop(self, end: int) -> None:
        """The whole advance in compiled code (`frame_loop`), back in Python only for nav ticks it cannot run.

        The per-tick loop above cost ~25 us of Python a control tick (calls, slicing, the bindings' mj_step
        wrapper) against ~17 us of physics; this runs the same kernels in the same order with MuJoCo's C
        `mj_step` called from the compiled loop, so the results are the same bit for bit.
        """
        from auvsim.vehicle.compiled import LOOP_DONE, frame_loop, mj_step_address

        fast, sen, ekf, terrain = self._fast, self.sensors, self.ekf, self.terrain
        fn, m_addr, d_addr = mj_step_address(), self.model._address, self.data._address
        out = fast.loop_out
        while True:
            frame_loop(
                fn, m_addr, d_addr, self.step_count, end, self.k_ctrl, self.k_nav, self.dt, self._next_usbl_s,
                sen._i, len(sen._buf), fast.z, fast.st, fast.cp, fast.tp, fast.hp, self._qpos, self._qvel,
                self.hold_s, self._xfrc, fast.acc, terrain.slot_keys, terrain.slot_tiles, sen.buf_array, fast.sp,
                ekf.x, ekf.p, fast.ea, fast.ms, fast.miss, out,
            )  # fmt: skip
            self.step_count, sen._i = int(out[0]), int(out[1])
            if out[2] == LOOP_DONE:
                return
            self._nav_compiled()

    def _nav_compiled(self) -> None:
        """One nav tick of the compiled tick: the kernel when it can, else the Python sensors and USBL fix."""
        from auvsim.vehicle.compiled import NAV_NORMALS, Z_CUR, nav_tick

        fast, sen, ekf, terrain = self._fast, self.sensors, self.ekf, self.terrain
        qpos, qvel, z, miss = self._qpos, self._qvel, fast.z, fast.miss
        i = sen._i
        done = False
        if i + NAV_NORMALS <= len(sen._buf) and self.t_s < self._next_usbl_s and self._nav_started:
            # The whole nav tick compiled: no USBL fix due and no new block of normals needed now.
            keys, tiles, cur = terrain.slot_keys, terrain.slot_tiles, z[Z_CUR:]
            done = nav_tick(
                qpos, qvel, cur, keys, tiles, sen.buf_array, i, fast.sp, ekf.x, ekf.p, fast.ea, fast.ms, z, miss
            )
            if not done:  # the terrain tile under the DVL was not loaded yet
                terrain.load_slot(int(miss[0]), int(miss[1]))
                done = nav_tick(
                    qpos, qvel, cur, keys, tiles, sen.buf_array, i, fast.sp, ekf.x, ekf.p, fast.ea, fast.ms, z, miss
                )
            if done:
                sen._i = i + NAV_NORMALS
        if not done:
            self._meas = fast.meas()
            q = self._qpos.tolist()
            self._nav_tick(q, self._qvel.tolist(), quat_to_mat(q[3], q[4], q[5], q[6]), compiled=True)
            fast.ms[:] = (*self._meas["rpy"], self._meas["depth_m"], self._meas["altitude_m"],
                          *self._meas["vel_body"], *self._meas["rates"])  # fmt: skip

    def truth(self) -> TruthState:
        """Ground truth (simulator, renderer and metrics only)."""
        q = self._qpos.tolist()
        v = self._qvel.tolist()
        rm = quat_to_mat(*q[3:])
        vb = _mul_t(rm, v[0], v[1], v[2])
        return TruthState(
            t_s=self.t_s,
            position_enu_m=np.array(q[:3]),
            rpy_rad=np.array(quat_to_rpy(*q[3:])),
            velocity_body_mps=np.array(vb),
            altitude_m=self._true_altitude(q, rm),
        )

    def nav(self) -> NavEstimate:
        """The navigation estimate: what the autonomy may use."""
        m = self._meas
        ekf = self.ekf
        depth = float(m["depth_m"])
        rpy = m["rpy"]
        return NavEstimate(
            t_s=self.t_s,
            position_enu_m=np.array([ekf.x[0], ekf.x[1], self.seabed_depth_m - depth]),
            rpy_rad=np.array([rpy[0], rpy[1], ekf.heading(rpy[2])]),
            velocity_body_mps=np.array(m["vel_body"]),
            altitude_m=float(m["altitude_m"]),
            depth_m=depth,
            position_cov_m2=ekf.p[:2, :2].copy(),
            distance_travelled_m=ekf.distance_m,
        )

    def current_enu_mps(self) -> tuple[float, float, float]:
        c = self.current_mean_enu
        return (c[0] + self._current_var[0], c[1] + self._current_var[1], c[2])

    # ------------------------------------------------------------------ ticks
    def _true_altitude(self, q, rm) -> float:
        px, py, pz = self.dvl_pos_body
        x = q[0] + rm[0] * px + rm[1] * py + rm[2] * pz
        y = q[1] + rm[3] * px + rm[4] * py + rm[5] * pz
        z = q[2] + rm[6] * px + rm[7] * py + rm[8] * pz
        return z - self.terrain(x, y)

    def _nav_tick(self, q: list, v: list, rm: tuple, compiled: bool = False) -> None:
        vb = _mul_t(rm, v[0], v[1], v[2])
        cw = self.current_enu_mps()
        cb = _mul_t(rm, *cw)
        sen = self.sensors
        vel, water_u, alt = sen.dvl(vb, (vb[0] - cb[0], vb[1] - cb[1], vb[2] - cb[2]), self._true_altitude(q, rm))
        rpy_m, rates = sen.ahrs(quat_to_rpy(q[3], q[4], q[5], q[6]), (v[3], v[4], v[5]))
        depth = sen.depth(self.seabed_depth_m - q[2])
        ekf = self.ekf
        dt_nav = self.k_nav * self.dt if self._nav_started else 0.0
        self._nav_started = True
        if compiled:
            from auvsim.vehicle.compiled import ekf_predict

            s = self.params.sensors
            lock = vel is not None
            vx, vy, vz = vel if lock else (0.0, 0.0, 0.0)
            sv = s.dvl_velocity_sigma_mps if lock else s.no_lock_velocity_sigma_mps
            ekf_predict(ekf.x, ekf.p, self._fast.ea, dt_nav, vx, vy, vz, *rpy_m, lock, sv, s.ahrs_heading_sigma_rad)
        else:
            ekf.predict(dt_nav, vel, rpy_m, vel is not None)
        t = self.t_s
        if t >= self._next_usbl_s:
            fix, sigma = sen.usbl(q, self.seabed_depth_m - q[2], self.transceiver_xy)
            ekf.update_position(fix, sigma)
            self.usbl_fixes += 1
            self._next_usbl_s += self.cfg.usbl_interval_s
        k = 1.0 / (1.0 + ekf.x[3])
        if vel is not None:
            vel_b = (vel[0] * k, vel[1] * k, vel[2] * k)
            vel_ctrl = vel_b
        else:
            # No bottom lock: nav() keeps the last velocity, the controller gets NaN (no ground velocity).
            vel_b = self._meas.get("vel_body", (0.0, 0.0, 0.0))
            vel_ctrl = (math.nan, math.nan, math.nan)
        self._meas = {"rpy": rpy_m, "depth_m": depth, "altitude_m": alt, "vel_body": vel_b, "rates": rates}
        if compiled:
            self._fast.z[:12] = (
                ekf.x[0], ekf.x[1], ekf.heading(rpy_m[2]), rpy_m[1], vel_ctrl[0], vel_ctrl[1], vel_ctrl[2],
                water_u[0], water_u[1], rates[1], rates[2], alt,
            )  # fmt: skip
            return
        self._ctrl_in = ControlInput(
            x_m=float(ekf.x[0]),
            y_m=float(ekf.x[1]),
            heading_rad=ekf.heading(rpy_m[2]),
            pitch_rad=rpy_m[1],
            u_ground_mps=vel_ctrl[0],
            v_ground_mps=vel_ctrl[1],
            w_ground_mps=vel_ctrl[2],
            u_water_mps=water_u[0],
            v_water_mps=water_u[1],
            q_radps=rates[1],
            r_radps=rates[2],
            altitude_m=alt,
        )

    def _current_step(self) -> None:
        """Slow random current variation: first-order Gauss-Markov per horizontal axis, one control period."""
        sv = self.cfg.current_variation_mps
        if sv > 0:
            a = math.exp(-self.hold_s / self.cfg.current_time_constant_s)
            n = self.rng.normal(0.0, sv * math.sqrt(1 - a * a), 2)
            self._current_var[0] = a * self._current_var[0] + n[0]
            self._current_var[1] = a * self._current_var[1] + n[1]

    def _control_tick(self, q: list, v: list, rm: tuple) -> None:
        self._current_step()
        if self.open_loop_wrench is not None:
            tau_thr = self.open_loop_wrench
        else:
            wrench = self.controller.compute(self._ctrl_in, self.cfg.speed_mps, self.cfg.altitude_m)
            cmd = self.thrusters.allocate(wrench)
            tau_thr = self.thrusters.step(cmd)
        self.apply_forces(tau_thr, q, v, rm)

    def apply_forces(self, tau_thrust_body, q: list | None = None, v: list | None = None, rm=None) -> np.ndarray:
        """Compute Fossen's forces for the current state and hold them in xfrc_applied for one control period."""
        h = self.hold_s
        if q is None:
            q = self._qpos.tolist()
            v = self._qvel.tolist()
            rm = quat_to_mat(q[3], q[4], q[5], q[6])
        u, vv, w = _mul_t(rm, v[0], v[1], v[2])
        p, qq, r = v[3], v[4], v[5]
        nu = (u, vv, w, p, qq, r)
        gx, gy, gz = -rm[6], -rm[7], -rm[8]
        # Gravity direction at mid-hold: d/dt (R^T e) = -omega x (R^T e).
        hh = 0.5 * h
        gmx = gx - hh * (qq * gz - r * gy)
        gmy = gy - hh * (r * gx - p * gz)
        gmz = gz - hh * (p * gy - qq * gx)
        hyd = self.hydro
        cb = current_for_hydro(hyd, rm, self.current_enu_mps())
        tau_h, info = hyd.forces(nu, (gmx, gmy, gmz), cb)
        crb = hyd.crb_times_nu(nu)
        total = np.array([a + b - c for a, b, c in zip(tau_h, tau_thrust_body, crb, strict=True)])
        acc = self._m_inv @ total
        acc *= etd_factors(info["rates"], h)
        f = (self._m_rb @ acc).tolist()
        # MuJoCo applies the weight itself (at the CG): take it out of the held force.
        wn = hyd.weight_n
        rgx, rgy, rgz = hyd.r_g
        wx, wy, wz = wn * gmx, wn * gmy, wn * gmz
        fx, fy, fz = f[0] + crb[0] - wx, f[1] + crb[1] - wy, f[2] + crb[2] - wz
        mx = f[3] + crb[3] - (rgy * wz - rgz * wy)
        my = f[4] + crb[4] - (rgz * wx - rgx * wz)
        mz = f[5] + crb[5] - (rgx * wy - rgy * wx)
        # Moment about the CG (xfrc_applied acts at the CoM), then to world.
        mx, my, mz = mx - (rgy * fz - rgz * fy), my - (rgz * fx - rgx * fz), mz - (rgx * fy - rgy * fx)
        self.data.xfrc_applied[self.body_id] = (
            rm[0] * fx + rm[1] * fy + rm[2] * fz,
            rm[3] * fx + rm[4] * fy + rm[5] * fz,
            rm[6] * fx + rm[7] * fy + rm[8] * fz,
            rm[0] * mx + rm[1] * my + rm[2] * mz,
            rm[3] * mx + rm[4] * my + rm[5] * mz,
            rm[6] * mx + rm[7] * my + rm[8] * mz,
        )
        return acc


def _mul_t(rm: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    """R^T [x, y, z] for a row-major R."""
    return (
        rm[0] * x + rm[3] * y + rm[6] * z,
        rm[1] * x + rm[4] * y + rm[7] * z,
        rm[2] * x + rm[5] * y + rm[8] * z,
    )
