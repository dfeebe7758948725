"""Fossen 6-DOF hydrodynamics (added mass, Coriolis, damping, restoring, current) for a rigid AUV body.

Body frame x forward, y port, z up, origin at the centre of buoyancy; nu = [u, v, w, p, q, r].
The equations are M nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau + M_A nu_c_dot,
with M = M_RB + M_A and nu_r = nu - nu_c (Fossen 2021, ch. 6-8; remus100.m in the MSS toolbox).
"""

from __future__ import annotations

import math

import numpy as np

from auvsim.vehicle.params import VehicleParams


def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rigid_body_mass(mass_kg: float, inertia_cg_kgm2: np.ndarray, r_g_m: np.ndarray) -> np.ndarray:
    """M_RB about the body origin for a CG at r_g (Fossen eq. 3.44)."""
    s = skew(r_g_m)
    inertia_o = np.diag(inertia_cg_kgm2) - mass_kg * s @ s
    m = np.zeros((6, 6))
    m[:3, :3] = mass_kg * np.eye(3)
    m[:3, 3:] = -mass_kg * s
    m[3:, :3] = mass_kg * s
    m[3:, 3:] = inertia_o
    return m


class FossenHydro:
    """Fossen's forces for one vehicle; `forces` returns the generalised hydrodynamic + restoring force.

    All returned wrenches are in the body frame about the body origin (CB). Thrust is not included.
    """

    def __init__(self, params: VehicleParams, mass_kg: float, inertia_cg_kgm2: np.ndarray, gravity_mps2: float):
        rb = params.rigid_body
        self.mass_kg = float(mass_kg)
        self.r_g = np.asarray(rb.cg_body_m, float)
        self.r_b = np.asarray(rb.cb_body_m, float)
        self.m_rb = rigid_body_mass(self.mass_kg, np.asarray(inertia_cg_kgm2, float), self.r_g)
        self.inertia_o = self.m_rb[3:, 3:].copy()
        self.added = np.asarray(params.added_mass, float)
        self.m_a = np.diag(self.added)
        self.m_total = self.m_rb + self.m_a
        self.m_inv = np.linalg.inv(self.m_total)
        self.weight_n = self.mass_kg * gravity_mps2
        self.buoyancy_n = self.weight_n + rb.net_buoyancy_n
        d = params.damping
        mdiag = np.diag(self.m_total)
        bg_m = float(self.r_b[2] - self.r_g[2])  # metacentric height of a submerged body
        restoring = self.weight_n * max(bg_m, 0.0)
        w_roll = math.sqrt(restoring / mdiag[3]) if restoring > 0 else 0.0
        w_pitch = math.sqrt(restoring / mdiag[4]) if restoring > 0 else 0.0
        self.restoring_omega_radps = max(w_roll, w_pitch)
        self.d_lin = np.array(
            [
                mdiag[0] / d.surge_time_constant_s,
                mdiag[1] / d.sway_time_constant_s,
                mdiag[2] / d.heave_time_constant_s,
                2.0 * d.roll_damping_ratio * w_roll * mdiag[3],
                2.0 * d.pitch_damping_ratio * w_pitch * mdiag[4],
                mdiag[5] / d.yaw_time_constant_s,
            ]
        )
        self.fade_per_mps = d.linear_fade_per_mps
        rho = params.water_density_kgpm3
        length, diam = params.hull.length_m, params.hull.diameter_m
        self.x_uu = 0.5 * rho * d.drag_coefficient * math.pi * diam**2 / 4.0
        self.length_m = length
        # Cross-flow drag per unit length and unit squared speed (Fossen's crossFlowDrag, strip theory).
        self.crossflow_c = 0.5 * rho * d.crossflow_drag_coefficient * diam
        self.crossflow_trans = 0.5 * rho * d.crossflow_drag_coefficient * diam * length
        self.crossflow_rot = 0.5 * rho * d.crossflow_drag_coefficient * diam * length**4 / 32.0
        self.zero_munk = d.zero_munk_terms
        self.mdiag = mdiag

    def linear_damping(self, speed_rel_mps: float) -> tuple[float, ...]:
        """Diagonal linear damping; surge and sway fade with relative speed as in remus100.m."""
        fade = math.exp(-self.fade_per_mps * speed_rel_mps)
        d = self.d_lin
        return (d[0] * fade, d[1] * fade, d[2], d[3], d[4], d[5])

    def crb_times_nu(self, nu: tuple[float, ...]) -> tuple[float, ...]:
        """C_RB(nu) nu about the body origin."""
        u, v, w, p, q, r = nu
        m = self.mass_kg
        gx, gy, gz = self.r_g
        # w x v and w x (w x r_g)
        cx, cy, cz = q * w - r * v, r * u - p * w, p * v - q * u
        wrx, wry, wrz = q * gz - r * gy, r * gx - p * gz, p * gy - q * gx
        wwx, wwy, wwz = q * wrz - r * wry, r * wrx - p * wrz, p * wry - q * wrx
        io = self.inertia_o
        lx = io[0, 0] * p + io[0, 1] * q + io[0, 2] * r
        ly = io[1, 0] * p + io[1, 1] * q + io[1, 2] * r
        lz = io[2, 0] * p + io[2, 1] * q + io[2, 2] * r
        return (
            m * (cx + wwx),
            m * (cy + wwy),
            m * (cz + wwz),
            q * lz - r * ly + m * (gy * cz - gz * cy),
            r * lx - p * lz + m * (gz * cx - gx * cz),
            p * ly - q * lx + m * (gx * cy - gy * cx),
        )

    def forces(
        self,
        nu: tuple[float, ...],
        g_body: tuple[float, float, float],
        current_body_mps: tuple[float, float, float],
    ) -> tuple[tuple[float, ...], dict[str, float]]:
        """Hydrodynamic + restoring generalised force (everything except thrust and C_RB).

        Args:
            nu: body velocity [u, v, w, p, q, r] (m/s, rad/s).
            g_body: unit gravity direction in the body frame (R^T [0, 0, -1]).
            current_body_mps: water velocity in the body frame.
        Returns:
            (tau, info) with info["phi_rate"] the per-DOF linearised damping rates d_i / M_ii [1/s].
        """
        u, v, w, p, q, r = nu
        uc, vc, wc = current_body_mps
        ur, vr, wr = u - uc, v - vc, w - wc
        speed_r = math.sqrt(ur * ur + vr * vr + wr * wr)
        a = self.added
        # Added-mass Coriolis C_A(nu_r) nu_r.
        if self.zero_munk:
            ca = (
                0.0,
                -p * a[2] * wr,
                p * a[1] * vr,
                (a[2] - a[1]) * vr * wr + (a[5] - a[4]) * q * r,
                (a[3] - a[5]) * p * r,
                (a[4] - a[3]) * p * q,
            )
        else:
            a1x, a1y, a1z = a[0] * ur, a[1] * vr, a[2] * wr
            a2x, a2y, a2z = a[3] * p, a[4] * q, a[5] * r
            ca = (
                q * a1z - r * a1y,
                r * a1x - p * a1z,
                p * a1y - q * a1x,
                vr * a1z - wr * a1y + q * a2z - r * a2y,
                wr * a1x - ur * a1z + r * a2x - p * a2z,
                ur * a1y - vr * a1x + p * a2y - q * a2x,
            )
        d0, d1, d2, d3, d4, d5 = self.linear_damping(speed_r)
        # Quadratic: axial drag on the frontal area, cross-flow drag by strip theory (Fossen's crossFlowDrag).
        xq = -self.x_uu * abs(ur) * ur
        c = self.crossflow_c
        i_y, j_y = crossflow_integrals(vr, r, self.length_m)
        i_z, j_z = crossflow_integrals(wr, -q, self.length_m)
        yq, nq = -c * i_y, -c * j_y
        zq, mq = -c * i_z, c * j_z
        # Restoring: weight at the CG, buoyancy at the CB, both along gravity.
        gx, gy, gz = g_body
        wn, bn = self.weight_n, self.buoyancy_n
        fx, fy, fz = (wn - bn) * gx, (wn - bn) * gy, (wn - bn) * gz
        rgx, rgy, rgz = self.r_g
        rbx, rby, rbz = self.r_b
        kx = wn * (rgy * gz - rgz * gy) - bn * (rby * gz - rbz * gy)
        ky = wn * (rgz * gx - rgx * gz) - bn * (rbz * gx - rbx * gz)
        kz = wn * (rgx * gy - rgy * gx) - bn * (rbx * gy - rby * gx)
        # M_A nu_c_dot for a current fixed in the world: nu_c_dot (body) = -omega x v_c.
        ncx, ncy, ncz = -(q * wc - r * vc), -(r * uc - p * wc), -(p * vc - q * uc)
        tau = (
            -ca[0] - d0 * ur + xq + fx + a[0] * ncx,
            -ca[1] - d1 * vr + yq + fy + a[1] * ncy,
            -ca[2] - d2 * wr + zq + fz + a[2] * ncz,
            -ca[3] - d3 * p + kx,
            -ca[4] - d4 * q + mq + ky,
            -ca[5] - d5 * r + nq + kz,
        )
        md = self.mdiag
        rates = (
            (d0 + 2.0 * self.x_uu * abs(ur)) / md[0],
            (d1 + 2.0 * self.crossflow_trans * abs(vr)) / md[1],
            (d2 + 2.0 * self.crossflow_trans * abs(wr)) / md[2],
            d3 / md[3],
            (d4 + 2.0 * self.crossflow_rot * abs(q)) / md[4],
            (d5 + 2.0 * self.crossflow_rot * abs(r)) / md[5],
        )
        return tau, {"rates": rates, "speed_rel_mps": speed_r}


def crossflow_integrals(v: float, r: float, length_m: float) -> tuple[float, float]:
    """Exact I = int |v + r x| (v + r x) dx and J = int x |v + r x| (v + r x) dx over x in [-L/2, L/2]."""
    h = 0.5 * length_m
    if abs(v) >= abs(r) * h:
        sgn = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
        return sgn * (v * v * length_m + r * r * length_m**3 / 12.0), sgn * v * r * length_m**3 / 6.0
    # The flow changes side along the hull: integrate in y = v + r x (r != 0 here).
    y1, y2 = v - r * h, v + r * h
    a1, a2 = abs(y1), abs(y2)
    i = (a2**3 - a1**3) / (3.0 * r)
    j = ((y2**3 * a2 - y1**3 * a1) / 4.0 - v * (a2**3 - a1**3) / 3.0) / (r * r)
    return i, j


def etd_factors(rates_per_s: tuple[float, ...], hold_s: float) -> tuple[float, ...]:
    """Exponential-Euler factors (1 - e^-x) / x, x = rate * hold: exact for linear damping under a held force."""
    out = []
    for k in rates_per_s:
        x = k * hold_s
        out.append((1.0 - math.exp(-x)) / x if x > 1e-9 else 1.0 - 0.5 * x)
    return tuple(out)
