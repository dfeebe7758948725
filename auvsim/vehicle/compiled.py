"""The vehicle tick compiled with numba: controller, thruster allocation, Fossen forces and the EKF predict.

Why numba: the tick is ~300 lines of scalar float arithmetic on a handful of states, called 10 times a
simulated second; in CPython it cost ~130 us a tick against ~25 us for the ten physics steps it drives.
numba compiles the same scalar code (a line-by-line port of control.py, thrusters.py, hydro.py and
navigation.py, which stay the reference) to machine code with no build step, no compiler toolchain for users
and an on-disk cache (`cache=True`: the first import on a machine compiles once, ~10-20 s, later processes
load it in well under a second). A MuJoCo C plugin would remove the Python call too, but needs a C++ build
per platform for a gain of a few microseconds a tick; Cython needs a compiler at install time.

State lives in the Python objects (Controller, ThrusterSet, DeadReckoningEKF) between `advance` calls:
`FastTick.load` copies it into flat arrays at the start of an advance and `store` copies it back at the end,
so everything outside the advance sees the reference objects unchanged. The random streams stay in Python.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from auvsim.geometry.angles import wrap_angle_scalar
from auvsim.vehicle.hydro import CROSSFLOW_STRIPS

# ---- controller state array `st` (mutable, loaded from / stored to Controller and ThrusterSet)
E_INT, CRAB, CUR_X, CUR_Y, HAVE_CUR, R_INT, U_INT, W_INT, ALT_F, LAST_ALT = range(10)
HAS_TGT, L_SX, L_SY, L_EX, L_EY, L_ANG, L_LEN, SPEED_D, ALT_D, HOLD_PSI = range(10, 20)
I_XTRACK, I_PSI_CMD, I_CRAB, I_W_CMD = range(20, 24)
ST_THR = 24  # then thrust_n (n), command_n (n)

# ---- control input `z` (written by the nav tick)
Z_X, Z_Y, Z_PSI, Z_PITCH, Z_UG, Z_VG, Z_WG, Z_UW, Z_VW, Z_Q, Z_R, Z_ALT = range(12)
Z_CUR = 12  # world current (3) for the hydrodynamics
Z_LEN = 15

# ---- controller parameters `cp`
(
    G_CRAB_T, G_LA, G_LOS_I, G_MAX_R, G_HDG, G_R_BW, G_R_I, G_U_BW, G_U_I, G_ALT_T, G_MAX_W, G_ALT_G,
    G_W_BW, G_W_I, G_PITCH_WN, G_PITCH_Z, C_DT, C_XUU, C_SPEED0, C_ALT0,
) = range(20)  # fmt: skip
C_M = 20  # mass diagonal (6), then d_lin (6)
C_D = 26
CP_LEN = 32

# ---- hydro parameters `hp`
(
    H_MASS, H_RGX, H_RGY, H_RGZ, H_RBX, H_RBY, H_RBZ, H_FADE, H_WN, H_BN, H_CFC, H_HPC, H_EXACT, H_LEN, H_S0, H_S2,
    H_DX, H_ZMUNK, H_YAWONLY, H_CLA, H_CD0, H_IK, H_HRS,
) = range(23)  # fmt: skip
H_A = 23  # added mass (6)
H_DL = 29  # linear damping (6)
H_MD = 35  # mass diagonal (6)
H_IO = 41  # inertia about the origin (9)
H_MC0 = 50  # first two columns of M (6 + 6)
H_MC1 = 56
H_MINV = 62  # (36)
H_MRB = 98  # (36)
H_ST = 134  # stations (CROSSFLOW_STRIPS + 1)
H_PF = H_ST + CROSSFLOW_STRIPS + 1  # prefix sums (CROSSFLOW_STRIPS + 2) x 4
HP_LEN = H_PF + 4 * (CROSSFLOW_STRIPS + 2)

# ---- EKF auxiliary state `ea`
EA_HAS_PREV, EA_VLX, EA_VLY, EA_PSI_PREV, EA_DIST, EA_VWX, EA_VWY = range(7)


@njit(cache=True)
def _pmin(a, b):
    # Python's min(a, b): b only when b < a (NaN-safe in the same way).
    return b if b < a else a


@njit(cache=True)
def _pmax(a, b):
    return b if b > a else a


_wrap = njit(cache=True)(wrap_angle_scalar)  # [-pi, pi), compiled from the one shared definition


@njit(cache=True)
def controller_compute(z, st, cp, out):
    """Controller.compute: the desired body wrench into out[0:6]; integral states and info in `st`."""
    dt = cp[C_DT]
    has_tgt = st[HAS_TGT] > 0.5
    speed_d = cp[C_SPEED0] if not has_tgt else st[SPEED_D]
    alt_d = cp[C_ALT0] if not has_tgt else st[ALT_D]
    if z[Z_UG] == z[Z_UG]:
        c, s_ = math.cos(z[Z_PSI]), math.sin(z[Z_PSI])
        dbx, dby = z[Z_UG] - z[Z_UW], z[Z_VG] - z[Z_VW]
        cx, cy = c * dbx - s_ * dby, s_ * dbx + c * dby
        if st[HAVE_CUR] < 0.5:
            st[CUR_X], st[CUR_Y] = cx, cy
            st[HAVE_CUR] = 1.0
        k = _pmin(dt / cp[G_CRAB_T], 1.0)
        st[CUR_X] += k * (cx - st[CUR_X])
        st[CUR_Y] += k * (cy - st[CUR_Y])
    if not has_tgt:
        psi_d = st[HOLD_PSI]
        e = 0.0
        speed_d = 0.0
    else:
        ang = st[L_ANG]
        if st[L_LEN] < 1e-3:
            ang = math.atan2(st[L_EY] - z[Z_Y], st[L_EX] - z[Z_X])
            e = 0.0
        else:
            e = -(z[Z_X] - st[L_SX]) * math.sin(st[L_ANG]) + (z[Z_Y] - st[L_SY]) * math.cos(st[L_ANG])
        la = cp[G_LA]
        ei = e + cp[G_LOS_I] * st[E_INT]
        chi_d = ang - math.atan(ei / la)
        if abs(e) < 0.5:
            st[E_INT] += dt * la * e / (la * la + ei * ei)
        c_perp = -st[CUR_X] * math.sin(chi_d) + st[CUR_Y] * math.cos(chi_d)
        ratio = _pmax(-0.95, _pmin(0.95, c_perp / _pmax(speed_d, 0.05)))
        st[CRAB] = math.asin(ratio)
        psi_d = _wrap(chi_d - st[CRAB])
    err = _wrap(psi_d - z[Z_PSI])
    speed_d *= _pmin(1.0, _pmax(0.2, math.cos(err)))
    r_d = _pmax(-cp[G_MAX_R], _pmin(cp[G_MAX_R], cp[G_HDG] * err))
    er = r_d - z[Z_R]
    st[R_INT] = _pmax(-0.5, _pmin(0.5, st[R_INT] + dt * er))
    yaw_n = cp[C_M + 5] * (cp[G_R_BW] * er + cp[G_R_I] * st[R_INT]) + cp[C_D + 5] * r_d
    eu = speed_d - z[Z_UW]
    st[U_INT] = _pmax(-1.0, _pmin(1.0, st[U_INT] + dt * eu))
    surge_n = (
        cp[C_M + 0] * (cp[G_U_BW] * eu + cp[G_U_I] * st[U_INT])
        + cp[C_D + 0] * math.exp(-3.0 * speed_d) * speed_d
        + cp[C_XUU] * speed_d * abs(speed_d)
    )
    max_w = cp[G_MAX_W]
    if math.isnan(z[Z_ALT]):
        la_ = st[LAST_ALT]
        w_d = 0.5 * max_w * (1.0 if (la_ == la_ and la_ < 1.0) else -1.0)
    else:
        if st[ALT_F] != st[ALT_F]:
            st[ALT_F] = z[Z_ALT]
        st[ALT_F] += _pmin(dt / cp[G_ALT_T], 1.0) * (z[Z_ALT] - st[ALT_F])
        st[LAST_ALT] = st[ALT_F]
        w_d = _pmax(-max_w, _pmin(max_w, cp[G_ALT_G] * (alt_d - st[ALT_F])))
    if z[Z_WG] == z[Z_WG]:
        ew = w_d - z[Z_WG]
        st[W_INT] = _pmax(-2.0, _pmin(2.0, st[W_INT] + dt * ew))
    else:
        ew = w_d
    heave_n = cp[C_M + 2] * (cp[G_W_BW] * ew + cp[G_W_I] * st[W_INT]) + cp[C_D + 2] * w_d
    wn = cp[G_PITCH_WN]
    pitch_nm = -cp[C_M + 4] * (wn * wn * z[Z_PITCH] + 2.0 * cp[G_PITCH_Z] * wn * z[Z_Q])
    st[I_XTRACK], st[I_PSI_CMD], st[I_CRAB], st[I_W_CMD] = e, psi_d, st[CRAB], w_d
    out[0], out[1], out[2], out[3], out[4], out[5] = surge_n, 0.0, heave_n, 0.0, pitch_nm, yaw_n


@njit(cache=True)
def thrusters_allocate_step(w, tp, st, out):
    """ThrusterSet.allocate then ThrusterSet.step: the mean body wrench over the hold into out[0:6]."""
    n = int(tp[0])
    pinv, lo, hi = 1, 1 + 6 * n, 1 + 7 * n
    decay, mean_w, bcols = 1 + 8 * n, 1 + 9 * n, 1 + 10 * n
    thr, cmd_s = ST_THR, ST_THR + n
    alpha = 1.0
    t_mom = np.empty(n)
    t_force = np.empty(n)
    for j in range(n):
        r = pinv + 6 * j
        tm = tp[r + 3] * w[3] + tp[r + 4] * w[4] + tp[r + 5] * w[5]
        f = tp[r + 0] * w[0] + tp[r + 1] * w[1] + tp[r + 2] * w[2]
        t_mom[j] = tm
        t_force[j] = f
        if f > 1e-12:
            alpha = _pmin(alpha, (tp[hi + j] - tm) / f)
        elif f < -1e-12:
            alpha = _pmin(alpha, (tp[lo + j] - tm) / f)
    alpha = _pmax(alpha, 0.0)
    for i in range(6):
        out[i] = 0.0
    for j in range(n):
        c = _pmin(tp[hi + j], _pmax(tp[lo + j], t_mom[j] + alpha * t_force[j]))
        c = _pmin(tp[hi + j], _pmax(tp[lo + j], c))  # step() clips the command again
        x = st[thr + j]
        mean = c + (x - c) * tp[mean_w + j]
        st[thr + j] = c + (x - c) * tp[decay + j]
        st[cmd_s + j] = c
        for i in range(6):
            out[i] += tp[bcols + 6 * j + i] * mean


@njit(cache=True)
def _crossflow(hp, v, r):
    """FossenHydro.crossflow: (I, J, A, B) strip sums (or the exact integrals)."""
    length = hp[H_LEN]
    h = 0.5 * length
    if hp[H_EXACT] > 0.5:
        if abs(v) >= abs(r) * h:
            sgn = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
            i = sgn * (v * v * length + r * r * length**3 / 12.0)
            j = sgn * v * r * length**3 / 6.0
            return i, j, abs(v) * length, abs(v) * length**3 / 12.0
        y1, y2 = v - r * h, v + r * h
        a1, a2 = abs(y1), abs(y2)
        i = (a2**3 - a1**3) / (3.0 * r)
        j = ((y2**3 * a2 - y1**3 * a1) / 4.0 - v * (a2**3 - a1**3) / 3.0) / (r * r)
        x0 = -v / r
        lo0, lo1 = v * -h + 0.5 * r * -h * -h, v * (-h) ** 3 / 3.0 + r * (-h) ** 4 / 4.0
        mi0, mi1 = v * x0 + 0.5 * r * x0 * x0, v * x0**3 / 3.0 + r * x0**4 / 4.0
        hi0, hi1 = v * h + 0.5 * r * h * h, v * h**3 / 3.0 + r * h**4 / 4.0
        return i, j, abs(mi0 - lo0) + abs(hi0 - mi0), abs(mi1 - lo1) + abs(hi1 - mi1)
    if abs(v) >= abs(r) * h:
        sgn = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
        av = abs(v)
        s0, s2 = hp[H_S0], hp[H_S2]
        return sgn * (v * v * s0 + r * r * s2), 2.0 * av * r * s2, av * s0, av * s2
    ns = CROSSFLOW_STRIPS + 1
    k = np.searchsorted(hp[H_ST : H_ST + ns], -v / r)
    pk = H_PF + 4 * k
    pe = H_PF + 4 * (ns)
    i = j = a = b = 0.0
    for side in range(2):
        if side == 0:
            sgn = -1.0 if r > 0 else 1.0
            s0, s1, s2, s3 = hp[pk], hp[pk + 1], hp[pk + 2], hp[pk + 3]
        else:
            sgn = 1.0 if r > 0 else -1.0
            s0, s1 = hp[pe] - hp[pk], hp[pe + 1] - hp[pk + 1]
            s2, s3 = hp[pe + 2] - hp[pk + 2], hp[pe + 3] - hp[pk + 3]
        i += sgn * (v * v * s0 + 2.0 * v * r * s1 + r * r * s2)
        j += sgn * (v * v * s1 + 2.0 * v * r * s2 + r * r * s3)
        a += sgn * (v * s0 + r * s1)
        b += sgn * (v * s2 + r * s3)
    dx = hp[H_DX]
    return i * dx, j * dx, a * dx, b * dx


@njit(cache=True)
def held_force(tau_thr, qpos, qvel, cur_world, hp, hold_s, xfrc, acc_out):
    """VehicleSim.apply_forces: Fossen's forces for the state, held as a world wrench at the CoM in `xfrc`."""
    w_, x_, y_, z_ = qpos[3], qpos[4], qpos[5], qpos[6]
    r0, r1, r2 = 1 - 2 * (y_ * y_ + z_ * z_), 2 * (x_ * y_ - w_ * z_), 2 * (x_ * z_ + w_ * y_)
    r3, r4, r5 = 2 * (x_ * y_ + w_ * z_), 1 - 2 * (x_ * x_ + z_ * z_), 2 * (y_ * z_ - w_ * x_)
    r6, r7, r8 = 2 * (x_ * z_ - w_ * y_), 2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    u, vv, w = r0 * vx + r3 * vy + r6 * vz, r1 * vx + r4 * vy + r7 * vz, r2 * vx + r5 * vy + r8 * vz
    p, qq, r = qvel[3], qvel[4], qvel[5]
    gx, gy, gz = -r6, -r7, -r8
    hh = 0.5 * hold_s
    gmx = gx - hh * (qq * gz - r * gy)
    gmy = gy - hh * (r * gx - p * gz)
    gmz = gz - hh * (p * gy - qq * gx)
    # current_for_hydro
    cwx, cwy, cwz = cur_world[0], cur_world[1], cur_world[2]
    if hp[H_YAWONLY] < 0.5:
        uc = r0 * cwx + r3 * cwy + r6 * cwz
        vc = r1 * cwx + r4 * cwy + r7 * cwz
        wc = r2 * cwx + r5 * cwy + r8 * cwz
    else:
        hyp = math.hypot(r0, r3)
        if hyp > 1e-12:
            c, s = r0 / hyp, r3 / hyp
        else:
            c, s = 1.0, 0.0
        uc, vc, wc = c * cwx + s * cwy, -s * cwx + c * cwy, cwz
    # FossenHydro.forces
    ur, vr, wr = u - uc, vv - vc, w - wc
    speed_r = math.sqrt(ur * ur + vr * vr + wr * wr)
    a0, a1, a2, a3, a4, a5 = hp[H_A], hp[H_A + 1], hp[H_A + 2], hp[H_A + 3], hp[H_A + 4], hp[H_A + 5]
    if hp[H_ZMUNK] > 0.5:
        ca0 = 0.0
        ca1 = -p * a2 * wr
        ca2 = p * a1 * vr
        ca3 = (a2 - a1) * vr * wr + (a5 - a4) * qq * r
        ca4 = (a3 - a5) * p * r
        ca5 = (a4 - a3) * p * qq
    else:
        a1x, a1y, a1z = a0 * ur, a1 * vr, a2 * wr
        a2x, a2y, a2z = a3 * p, a4 * qq, a5 * r
        ca0 = qq * a1z - r * a1y
        ca1 = r * a1x - p * a1z
        ca2 = p * a1y - qq * a1x
        ca3 = vr * a1z - wr * a1y + qq * a2z - r * a2y
        ca4 = wr * a1x - ur * a1z + r * a2x - p * a2z
        ca5 = ur * a1y - vr * a1x + p * a2y - qq * a2x
    fade = math.exp(-hp[H_FADE] * speed_r)
    d0, d1 = hp[H_DL] * fade, hp[H_DL + 1] * fade
    d2, d3, d4, d5 = hp[H_DL + 2], hp[H_DL + 3], hp[H_DL + 4], hp[H_DL + 5]
    # lift_drag
    alpha = math.atan2(-wr, ur)
    cl = hp[H_CLA] * alpha
    cd = hp[H_CD0] + hp[H_IK] * cl * cl
    q_dyn = hp[H_HRS] * speed_r * speed_r
    f_drag, f_lift = q_dyn * cd, q_dyn * cl
    cal, sal = math.cos(alpha), math.sin(alpha)
    xq = -cal * f_drag + sal * f_lift
    zq = sal * f_drag + cal * f_lift
    kk = 2.0 * hp[H_HRS] * speed_r
    rate_x, rate_z = kk * cd, 0.5 * kk * (hp[H_CLA] + cd)
    cfc = hp[H_CFC]
    i_y, j_y, a_y, b_y = _crossflow(hp, vr, r)
    yq, nq = -cfc * i_y, -cfc * j_y
    rate_y, rate_n = 2.0 * cfc * a_y, 2.0 * cfc * b_y
    mq = rate_m = 0.0
    if hp[H_HPC] > 0.5:
        i_z, j_z, a_z, b_z = _crossflow(hp, wr, -qq)
        zq -= cfc * i_z
        mq = cfc * j_z
        rate_z += 2.0 * cfc * a_z
        rate_m = 2.0 * cfc * b_z
    wn, bn = hp[H_WN], hp[H_BN]
    fx, fy, fz = (wn - bn) * gmx, (wn - bn) * gmy, (wn - bn) * gmz
    rgx, rgy, rgz = hp[H_RGX], hp[H_RGY], hp[H_RGZ]
    rbx, rby, rbz = hp[H_RBX], hp[H_RBY], hp[H_RBZ]
    kx = wn * (rgy * gmz - rgz * gmy) - bn * (rby * gmz - rbz * gmy)
    ky = wn * (rgz * gmx - rgx * gmz) - bn * (rbz * gmx - rbx * gmz)
    kz = wn * (rgx * gmy - rgy * gmx) - bn * (rbx * gmy - rby * gmx)
    tau = np.empty(6)
    tau[0] = -ca0 - d0 * ur + xq + fx
    tau[1] = -ca1 - d1 * vr + yq + fy
    tau[2] = -ca2 - d2 * wr + zq + fz
    tau[3] = -ca3 - d3 * p + kx
    tau[4] = -ca4 - d4 * qq + mq + ky
    tau[5] = -ca5 - d5 * r + nq + kz
    m = hp[H_MASS]
    if uc != 0.0 or vc != 0.0 or wc != 0.0:
        if hp[H_YAWONLY] > 0.5:
            ox, oy, oz = qq * wc - r * vc, r * uc - p * wc, p * vc - qq * uc
            ncu, ncv = r * vc, -r * uc
            dc0, dc1, dc2 = ox, oy, oz
            dc3, dc4, dc5 = rgy * oz - rgz * oy, rgz * ox - rgx * oz, rgx * oy - rgy * ox
            tau[0] += m * dc0 + hp[H_MC0 + 0] * ncu + hp[H_MC1 + 0] * ncv
            tau[1] += m * dc1 + hp[H_MC0 + 1] * ncu + hp[H_MC1 + 1] * ncv
            tau[2] += m * dc2 + hp[H_MC0 + 2] * ncu + hp[H_MC1 + 2] * ncv
            tau[3] += m * dc3 + hp[H_MC0 + 3] * ncu + hp[H_MC1 + 3] * ncv
            tau[4] += m * dc4 + hp[H_MC0 + 4] * ncu + hp[H_MC1 + 4] * ncv
            tau[5] += m * dc5 + hp[H_MC0 + 5] * ncu + hp[H_MC1 + 5] * ncv
        else:
            tau[0] -= a0 * (qq * wc - r * vc)
            tau[1] -= a1 * (r * uc - p * wc)
            tau[2] -= a2 * (p * vc - qq * uc)
    k_u = hp[H_FADE] / speed_r if speed_r > 1e-9 else 0.0
    md = H_MD
    rates = np.empty(6)
    rates[0] = _pmax(d0 * (1.0 - k_u * ur * ur) + rate_x, 0.0) / hp[md]
    rates[1] = _pmax(d1 * (1.0 - k_u * vr * vr) + rate_y, 0.0) / hp[md + 1]
    rates[2] = (d2 + rate_z) / hp[md + 2]
    rates[3] = d3 / hp[md + 3]
    rates[4] = (d4 + rate_m) / hp[md + 4]
    rates[5] = (d5 + rate_n) / hp[md + 5]
    # crb_times_nu
    cx, cy, cz = qq * w - r * vv, r * u - p * w, p * vv - qq * u
    wrx, wry, wrz = qq * rgz - r * rgy, r * rgx - p * rgz, p * rgy - qq * rgx
    wwx, wwy, wwz = qq * wrz - r * wry, r * wrx - p * wrz, p * wry - qq * wrx
    io = H_IO
    lx = hp[io] * p + hp[io + 1] * qq + hp[io + 2] * r
    ly = hp[io + 3] * p + hp[io + 4] * qq + hp[io + 5] * r
    lz = hp[io + 6] * p + hp[io + 7] * qq + hp[io + 8] * r
    crb = np.empty(6)
    crb[0] = m * (cx + wwx)
    crb[1] = m * (cy + wwy)
    crb[2] = m * (cz + wwz)
    crb[3] = qq * lz - r * ly + m * (rgy * cz - rgz * cy)
    crb[4] = r * lx - p * lz + m * (rgz * cx - rgx * cz)
    crb[5] = p * ly - qq * lx + m * (rgx * cy - rgy * cx)
    total = np.empty(6)
    for i in range(6):
        total[i] = tau[i] + tau_thr[i] - crb[i]
    for i in range(6):
        s_ = 0.0
        for j in range(6):
            s_ += hp[H_MINV + 6 * i + j] * total[j]
        x = rates[i] * hold_s
        acc_out[i] = s_ * ((1.0 - math.exp(-x)) / x if x > 1e-9 else 1.0 - 0.5 * x)
    f = np.empty(6)
    for i in range(6):
        s_ = 0.0
        for j in range(6):
            s_ += hp[H_MRB + 6 * i + j] * acc_out[j]
        f[i] = s_
    wx, wy, wz = wn * gmx, wn * gmy, wn * gmz
    fx, fy, fz = f[0] + crb[0] - wx, f[1] + crb[1] - wy, f[2] + crb[2] - wz
    mx = f[3] + crb[3] - (rgy * wz - rgz * wy)
    my = f[4] + crb[4] - (rgz * wx - rgx * wz)
    mz = f[5] + crb[5] - (rgx * wy - rgy * wx)
    mx, my, mz = mx - (rgy * fz - rgz * fy), my - (rgz * fx - rgx * fz), mz - (rgx * fy - rgy * fx)
    xfrc[0] = r0 * fx + r1 * fy + r2 * fz
    xfrc[1] = r3 * fx + r4 * fy + r5 * fz
    xfrc[2] = r6 * fx + r7 * fy + r8 * fz
    xfrc[3] = r0 * mx + r1 * my + r2 * mz
    xfrc[4] = r3 * mx + r4 * my + r5 * mz
    xfrc[5] = r6 * mx + r7 * my + r8 * mz


@njit(cache=True)
def control_tick(z, st, cp, tp, hp, qpos, qvel, hold_s, xfrc, acc_out):
    """Controller -> allocation -> thrusters -> held Fossen force, one control period."""
    wrench = np.empty(6)
    tau = np.empty(6)
    controller_compute(z, st, cp, wrench)
    thrusters_allocate_step(wrench, tp, st, tau)
    held_force(tau, qpos, qvel, z[Z_CUR : Z_CUR + 3], hp, hold_s, xfrc, acc_out)


@njit(cache=True)
def ekf_predict(x, p, ea, dt_s, vx, vy, vz, phi, theta, psi_m, have_lock, sv, sh):
    """DeadReckoningEKF.predict on x (4), p (4 x 4) and the auxiliary state `ea`, in place."""
    if have_lock:
        cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        vlx = cth * vx + sth * (sph * vy + cph * vz)
        vly = cph * vy - sph * vz
    elif ea[EA_HAS_PREV] > 0.5:
        vlx, vly = ea[EA_VLX], ea[EA_VLY]
    else:
        vlx, vly = 0.0, 0.0
    has_prev = ea[EA_HAS_PREV] > 0.5
    px, py = (ea[EA_VLX], ea[EA_VLY]) if has_prev else (vlx, vly)
    psi_prev = ea[EA_PSI_PREV] if has_prev else psi_m
    b, s = x[2], x[3]
    k = 1.0 / (1.0 + s)
    c0, s0 = math.cos(psi_prev - b), math.sin(psi_prev - b)
    c1, s1 = math.cos(psi_m - b), math.sin(psi_m - b)
    w0x, w0y = c0 * px - s0 * py, s0 * px + c0 * py
    w1x, w1y = c1 * vlx - s1 * vly, s1 * vlx + c1 * vly
    vwx, vwy = 0.5 * (w0x + w1x) * k, 0.5 * (w0y + w1y) * k
    x[0] += vwx * dt_s
    x[1] += vwy * dt_s
    ea[EA_VWX], ea[EA_VWY] = vwx, vwy
    ea[EA_DIST] += math.hypot(vwx, vwy) * dt_s
    f = np.eye(4)
    f[0, 2], f[1, 2] = vwy * dt_s, -vwx * dt_s
    f[0, 3], f[1, 3] = -vwx * k * dt_s, -vwy * k * dt_s
    q = np.zeros((4, 4))
    q[0, 0] = (sv * dt_s) ** 2 + (sh * vwy * dt_s) ** 2
    q[1, 1] = (sv * dt_s) ** 2 + (sh * vwx * dt_s) ** 2
    q[0, 1] = q[1, 0] = -(sh**2) * vwx * vwy * dt_s**2
    fp = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += f[i, m] * p[m, j]
            fp[i, j] = acc
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += fp[i, m] * f[j, m]
            p[i, j] = acc + q[i, j]
    ea[EA_HAS_PREV] = 1.0
    ea[EA_VLX], ea[EA_VLY] = vlx, vly
    ea[EA_PSI_PREV] = psi_m


# ---- sensor parameters `sp` and the measurement array `ms`
(
    S_SV, S_SW, S_ALT_S, S_ALT_F, S_MIN_R, S_MAX_R, S_SH, S_SA, S_SR, S_SD, S_NOLOCK, S_SCALE, S_BIAS, S_SEABED,
    S_DT_NAV, S_DVL_X, S_DVL_Y, S_DVL_Z, S_TILE_M, S_RES_M, S_TILE_N, S_HAS_TERRAIN,
) = range(22)  # fmt: skip
SP_LEN = 22
M_ROLL, M_PITCH, M_YAW, M_DEPTH, M_ALT, M_VBX, M_VBY, M_VBZ, M_P, M_Q, M_R = range(11)
MS_LEN = 11
NAV_NORMALS = 13  # dvl 6, ahrs 6, depth 1


@njit(cache=True)
def terrain_lookup(keys, tiles, sp, x, y, miss):
    """TerrainCache(x, y) from the slots; NaN and the tile index in `miss` when the tile is not loaded."""
    if sp[S_HAS_TERRAIN] < 0.5:
        return 0.0
    tile_m, res_m, n = sp[S_TILE_M], sp[S_RES_M], int(sp[S_TILE_N])
    tx, ty = math.floor(x / tile_m), math.floor(y / tile_m)
    for k in range(keys.shape[0]):
        if keys[k, 0] == tx and keys[k, 1] == ty:
            t = tiles[k]
            fx = (x - tx * tile_m) / res_m
            fy = (y - ty * tile_m) / res_m
            i, j = min(int(fx), n - 1), min(int(fy), n - 1)
            ax, ay = fx - i, fy - j
            return (t[i, j] * (1 - ax) + t[i + 1, j] * ax) * (1 - ay) + (
                t[i, j + 1] * (1 - ax) + t[i + 1, j + 1] * ax
            ) * ay
    miss[0], miss[1] = tx, ty
    return math.nan


@njit(cache=True)
def nav_tick(qpos, qvel, cur_world, keys, tiles, normals, ni, sp, x, p, ea, ms, z, miss):
    """VehicleSim._nav_tick without a USBL fix: sensors from truth + normals[ni:ni+13], EKF predict, control input.

    Returns False, touching nothing, when the terrain tile under the DVL is not in the slots (see `miss`).
    """
    w_, x_, y_, z_ = qpos[3], qpos[4], qpos[5], qpos[6]
    r0, r1, r2 = 1 - 2 * (y_ * y_ + z_ * z_), 2 * (x_ * y_ - w_ * z_), 2 * (x_ * z_ + w_ * y_)
    r3, r4, r5 = 2 * (x_ * y_ + w_ * z_), 1 - 2 * (x_ * x_ + z_ * z_), 2 * (y_ * z_ - w_ * x_)
    r6, r7, r8 = 2 * (x_ * z_ - w_ * y_), 2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)
    px, py, pz = sp[S_DVL_X], sp[S_DVL_Y], sp[S_DVL_Z]
    ground = terrain_lookup(
        keys, tiles, sp, qpos[0] + r0 * px + r1 * py + r2 * pz, qpos[1] + r3 * px + r4 * py + r5 * pz, miss
    )
    if ground != ground:
        return False
    alt_true = qpos[2] + r6 * px + r7 * py + r8 * pz - ground
    n = normals[ni : ni + NAV_NORMALS]
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    vb0, vb1, vb2 = r0 * vx + r3 * vy + r6 * vz, r1 * vx + r4 * vy + r7 * vz, r2 * vx + r5 * vy + r8 * vz
    cx, cy, cz = cur_world[0], cur_world[1], cur_world[2]
    cb0, cb1 = r0 * cx + r3 * cy + r6 * cz, r1 * cx + r4 * cy + r7 * cz
    # NavSensors.dvl
    wu0 = (vb0 - cb0) + sp[S_SW] * n[0]
    wu1 = (vb1 - cb1) + sp[S_SW] * n[5]
    lock = sp[S_MIN_R] <= alt_true <= sp[S_MAX_R]
    if lock:
        k = 1.0 + sp[S_SCALE]
        sv = sp[S_SV]
        dv0, dv1, dv2 = k * vb0 + sv * n[1], k * vb1 + sv * n[2], k * vb2 + sv * n[3]
        alt = alt_true + (sp[S_ALT_S] + sp[S_ALT_F] * alt_true) * n[4]
    else:
        dv0 = dv1 = dv2 = 0.0
        alt = math.nan
    # quat_to_rpy, then NavSensors.ahrs
    roll = math.atan2(2 * (w_ * x_ + y_ * z_), 1 - 2 * (x_ * x_ + y_ * y_))
    pitch = math.asin(_pmax(-1.0, _pmin(1.0, 2 * (w_ * y_ - z_ * x_))))
    yaw = math.atan2(2 * (w_ * z_ + x_ * y_), 1 - 2 * (y_ * y_ + z_ * z_))
    sa = sp[S_SA]
    rm0, rm1 = roll + sa * n[6], pitch + sa * n[7]
    rm2 = _wrap(yaw + sp[S_BIAS] + sp[S_SH] * n[8])
    sr = sp[S_SR]
    rt0, rt1, rt2 = qvel[3] + sr * n[9], qvel[4] + sr * n[10], qvel[5] + sr * n[11]
    depth = (sp[S_SEABED] - qpos[2]) + sp[S_SD] * n[12]
    dt_nav = sp[S_DT_NAV]  # called only once navigation has started (the first tick has dt 0)
    ekf_predict(x, p, ea, dt_nav, dv0, dv1, dv2, rm0, rm1, rm2, lock, sp[S_SV] if lock else sp[S_NOLOCK], sp[S_SH])
    kk = 1.0 / (1.0 + x[3])
    if lock:
        ms[M_VBX], ms[M_VBY], ms[M_VBZ] = dv0 * kk, dv1 * kk, dv2 * kk
        ug, vg, wg = ms[M_VBX], ms[M_VBY], ms[M_VBZ]
    else:
        ug = vg = wg = math.nan
    ms[M_ROLL], ms[M_PITCH], ms[M_YAW], ms[M_DEPTH], ms[M_ALT] = rm0, rm1, rm2, depth, alt
    ms[M_P], ms[M_Q], ms[M_R] = rt0, rt1, rt2
    z[Z_X], z[Z_Y], z[Z_PSI], z[Z_PITCH] = x[0], x[1], _wrap(rm2 - x[2]), rm1
    z[Z_UG], z[Z_VG], z[Z_WG], z[Z_UW], z[Z_VW] = ug, vg, wg, wu0, wu1
    z[Z_Q], z[Z_R], z[Z_ALT] = rt1, rt2, alt
    return True


@intrinsic
def _call_mj_step(typingctx, fn_addr, model_addr, data_addr):
    """C `mj_step(m, d)` through its address (an intrinsic, not a ctypes global, so the caller stays cacheable)."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fn = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [ptr, ptr]).as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


_MJ_STEP_ADDR: list[int | None] = []


def mj_step_address() -> int | None:
    """Address of `mj_step` in the libmujoco the Python bindings loaded (dlopen of a loaded file reuses it).

    None where it cannot be found (a build of the bindings without the shared library beside them): the
    per-tick loop runs then. A MuJoCo error inside this `mj_step` (mju_error: never seen for a free body, it
    means a corrupt model) aborts the process instead of raising mujoco.FatalError as the bindings' call does.
    """
    if not _MJ_STEP_ADDR:
        here = Path(mujoco.__file__).parent
        libs = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
        addr = None
        if libs:
            try:
                addr = int(ctypes.cast(ctypes.CDLL(str(libs[0])).mj_step, ctypes.c_void_p).value)
            except (OSError, AttributeError):
                addr = None
        _MJ_STEP_ADDR.append(addr)
    return _MJ_STEP_ADDR[0]


# `frame_loop` status: the advance finished / a nav tick at the returned step needs Python (USBL fix due, a new
# block of normals, a terrain tile to load).
LOOP_DONE, LOOP_NAV_PENDING = 0, 1


@njit(cache=True)
def frame_loop(
    step_fn, model_addr, data_addr, s, end, kc, kn, dt, next_usbl_s, ni, n_normals,
    z, st, cp, tp, hp, qpos, qvel, hold_s, xfrc, acc, keys, tiles, normals, sp, x, p, ea, ms, miss, out,
):  # fmt: skip
    """VehicleSim._advance_compiled's loop (control ticks, mj_step, nav ticks) in one call, MuJoCo stepped in C.

    The same kernels in the same order as the per-tick loop, and `mj_step` one step at a time as the bindings'
    `nstep` does. Returns at `end` (out = [step, ni, LOOP_DONE]) or after the physics of a nav tick that only
    Python can run (out = [step, ni, LOOP_NAV_PENDING]; the caller runs that nav tick and calls again).
    """
    while s < end:
        if s % kc == 0:
            control_tick(z, st, cp, tp, hp, qpos, qvel, hold_s, xfrc, acc)
        nxt = min((s // kc + 1) * kc, (s // kn + 1) * kn, end)
        for _ in range(nxt - s):
            _call_mj_step(step_fn, model_addr, data_addr)
        s = nxt
        if nxt % kn == 0:
            if ni + NAV_NORMALS <= n_normals and s * dt < next_usbl_s:
                if nav_tick(qpos, qvel, z[Z_CUR:], keys, tiles, normals, ni, sp, x, p, ea, ms, z, miss):
                    ni += NAV_NORMALS
                    continue
            out[0], out[1], out[2] = s, ni, LOOP_NAV_PENDING
            return
    out[0], out[1], out[2] = s, ni, LOOP_DONE


def pack_controller(controller, default_speed_mps: float, default_altitude_m: float) -> np.ndarray:
    g = controller.g
    cp = np.zeros(CP_LEN)
    cp[:C_M] = (
        g.crab_filter_time_s, g.lookahead_m, g.los_integral_gain, g.max_yaw_rate_radps, g.heading_gain_per_s,
        g.yaw_rate_bandwidth_radps, g.yaw_rate_integral_per_s, g.speed_bandwidth_radps, g.speed_integral_per_s,
        g.altitude_filter_time_s, g.max_heave_mps, g.altitude_gain_per_s, g.heave_bandwidth_radps,
        g.heave_integral_per_s, g.pitch_natural_radps, g.pitch_damping_ratio, controller.dt, controller.x_uu,
        default_speed_mps, default_altitude_m,
    )  # fmt: skip
    cp[C_M : C_M + 6] = controller.m
    cp[C_D : C_D + 6] = controller.d_lin
    return cp


def pack_thrusters(thr) -> np.ndarray:
    n = thr.n
    return np.concatenate(
        [[float(n)], thr.pinv.ravel(), thr.lo, thr.hi, thr._decay, thr._mean_w, np.asarray(thr._b_cols).ravel()]
    ).astype(float)


def pack_hydro(hyd) -> np.ndarray:
    hp = np.zeros(HP_LEN)
    hp[:H_A] = (
        hyd.mass_kg, *hyd._rg, *hyd._rb, hyd.fade_per_mps, hyd.weight_n, hyd.buoyancy_n, hyd.crossflow_c,
        float(hyd.heave_pitch_crossflow), float(hyd.exact_crossflow), hyd.length_m, hyd.s0, hyd.s2,
        hyd.station_dx_m, float(hyd.zero_munk), float(hyd.current_yaw_only), hyd.cl_alpha, hyd.cd0, hyd.induced_k,
        hyd.half_rho_s,
    )  # fmt: skip
    hp[H_A : H_A + 6] = hyd._a
    hp[H_DL : H_DL + 6] = hyd._d
    hp[H_MD : H_MD + 6] = hyd._md
    hp[H_IO : H_IO + 9] = np.asarray(hyd._io).ravel()
    hp[H_MC0 : H_MC0 + 6] = hyd._m_cols[0]
    hp[H_MC1 : H_MC1 + 6] = hyd._m_cols[1]
    hp[H_MINV : H_MINV + 36] = hyd.m_inv.ravel()
    hp[H_MRB : H_MRB + 36] = hyd.m_rb.ravel()
    hp[H_ST : H_ST + CROSSFLOW_STRIPS + 1] = hyd.stations_m
    hp[H_PF:HP_LEN] = np.asarray(hyd._prefix).ravel()
    return hp


_CTRL_FIELDS = (
    (E_INT, "e_int"), (CRAB, "crab_rad"), (R_INT, "r_int"), (U_INT, "u_int"), (W_INT, "w_int"),
    (ALT_F, "alt_f"), (LAST_ALT, "last_alt"), (HOLD_PSI, "hold_heading_rad"),
)  # fmt: skip


class FastTick:
    """Flat arrays for the compiled tick, loaded from and stored to the reference objects around an advance."""

    def __init__(self, sim) -> None:
        self.cp = pack_controller(sim.controller, sim.cfg.speed_mps, sim.cfg.altitude_m)
        self.tp = pack_thrusters(sim.thrusters)
        self.hp = pack_hydro(sim.hydro)
        self.n = sim.thrusters.n
        self.st = np.zeros(ST_THR + 2 * self.n)
        self.z = np.zeros(Z_LEN)
        self.ea = np.zeros(7)
        self.acc = np.zeros(6)
        se = sim.params.sensors
        self.sp = np.zeros(SP_LEN)
        self.sp[:S_SCALE] = (
            se.dvl_velocity_sigma_mps, se.dvl_water_track_sigma_mps, se.dvl_altitude_sigma_m,
            se.dvl_altitude_sigma_frac, se.dvl_min_range_m, se.dvl_max_range_m, se.ahrs_heading_sigma_rad,
            se.ahrs_attitude_sigma_rad, se.ahrs_rate_sigma_radps, se.depth_sigma_m, se.no_lock_velocity_sigma_mps,
        )  # fmt: skip
        self.sp[S_SEABED] = sim.seabed_depth_m
        self.sp[S_DT_NAV] = sim.k_nav * sim.dt
        self.sp[S_DVL_X : S_DVL_Z + 1] = sim.dvl_pos_body
        tc = sim.terrain
        self.sp[S_TILE_M], self.sp[S_RES_M], self.sp[S_TILE_N] = tc.tile_m, tc.res_m, tc.n
        self.sp[S_HAS_TERRAIN] = float(tc.fn is not None)
        self.miss = np.zeros(2, np.int64)
        self.ms = np.zeros(MS_LEN)
        self.loop_out = np.zeros(3, np.int64)  # frame_loop: step, normals index, status

    def load(self, sim) -> None:
        c, st = sim.controller, self.st
        for i, name in _CTRL_FIELDS:
            st[i] = getattr(c, name)
        st[CUR_X], st[CUR_Y] = c.current_est
        st[HAVE_CUR] = float(c._have_current)
        tgt = c.target
        st[HAS_TGT] = 0.0 if tgt is None else 1.0
        if tgt is not None:
            st[L_SX : L_LEN + 1] = c._line
            st[SPEED_D], st[ALT_D] = tgt.speed_mps, tgt.altitude_m
        n = self.n
        st[ST_THR : ST_THR + n] = sim.thrusters.thrust_n
        st[ST_THR + n : ST_THR + 2 * n] = sim.thrusters.command_n
        self.sp[S_SCALE], self.sp[S_BIAS] = sim.sensors.scale_error, sim.sensors.heading_bias_rad
        m = sim._meas
        if m:
            self.ms[:] = (*m["rpy"], m["depth_m"], m["altitude_m"], *m["vel_body"], *m["rates"])
        ekf, ea = sim.ekf, self.ea
        ea[EA_HAS_PREV] = 0.0 if ekf._vl_prev is None else 1.0
        if ekf._vl_prev is not None:
            ea[EA_VLX], ea[EA_VLY] = ekf._vl_prev
        ea[EA_PSI_PREV] = ekf._psi_prev
        ea[EA_DIST] = ekf.distance_m
        ea[EA_VWX], ea[EA_VWY] = ekf.velocity_world

        ci = sim._ctrl_in
        if ci is not None:
            self.z[:Z_CUR] = (
                ci.x_m, ci.y_m, ci.heading_rad, ci.pitch_rad, ci.u_ground_mps, ci.v_ground_mps, ci.w_ground_mps,
                ci.u_water_mps, ci.v_water_mps, ci.q_radps, ci.r_radps, ci.altitude_m,
            )  # fmt: skip

    def store(self, sim) -> None:
        from auvsim.vehicle.control import ControlInput

        z = self.z.tolist()
        sim._ctrl_in = ControlInput(*z[:Z_CUR])
        sim._meas = self.meas()
        c, st = sim.controller, self.st
        for i, name in _CTRL_FIELDS:
            setattr(c, name, float(st[i]))
        c.current_est = [float(st[CUR_X]), float(st[CUR_Y])]
        c._have_current = bool(st[HAVE_CUR] > 0.5)
        c.info = {
            "cross_track_m": float(st[I_XTRACK]),
            "heading_cmd_rad": float(st[I_PSI_CMD]),
            "crab_rad": float(st[I_CRAB]),
            "w_cmd_mps": float(st[I_W_CMD]),
        }
        n = self.n
        sim.thrusters.thrust_n = st[ST_THR : ST_THR + n].tolist()
        sim.thrusters.command_n = st[ST_THR + n : ST_THR + 2 * n].tolist()
        ekf, ea = sim.ekf, self.ea
        ekf._vl_prev = (float(ea[EA_VLX]), float(ea[EA_VLY])) if ea[EA_HAS_PREV] > 0.5 else None
        ekf._psi_prev = float(ea[EA_PSI_PREV])
        ekf.distance_m = float(ea[EA_DIST])
        ekf.velocity_world = (float(ea[EA_VWX]), float(ea[EA_VWY]))

    def meas(self) -> dict:
        """VehicleSim._meas from the measurement array."""
        m = self.ms.tolist()
        return {
            "rpy": (m[M_ROLL], m[M_PITCH], m[M_YAW]),
            "depth_m": m[M_DEPTH],
            "altitude_m": m[M_ALT],
            "vel_body": (m[M_VBX], m[M_VBY], m[M_VBZ]),
            "rates": (m[M_P], m[M_Q], m[M_R]),
        }
