"""Thrusters: allocation with saturation (moments first) and first-order thrust dynamics under a held command."""

from __future__ import annotations

import math

import numpy as np

from auvsim.vehicle.params import Thruster


class ThrusterSet:
    """Fixed thrusters on the body; forces in the body frame about the body origin."""

    def __init__(self, specs: tuple[Thruster, ...], positions_body_m: np.ndarray, hold_s: float):
        self.specs = specs
        n = len(specs)
        self.n = n
        axes = np.array([np.asarray(s.axis_body, float) / np.linalg.norm(s.axis_body) for s in specs])
        pos = np.asarray(positions_body_m, float).reshape(n, 3)
        # B maps thrusts [N] to the body wrench [X, Y, Z, K, M, N].
        self.b = np.vstack([axes.T, np.cross(pos, axes).T])
        self.pinv = np.linalg.pinv(self.b)
        self.pinv_force = self.pinv[:, :3].copy()
        self.pinv_moment = self.pinv[:, 3:].copy()
        self.lo = np.array([-s.max_reverse_n for s in specs])
        self.hi = np.array([s.max_forward_n for s in specs])
        self._pinv_rows = self.pinv.tolist()
        self._lo = self.lo.tolist()
        self._hi = self.hi.tolist()
        self._b_cols = self.b.T.tolist()
        self.hold_s = hold_s
        tc = np.array([s.time_constant_s for s in specs])
        decay = np.exp(-hold_s / tc)
        self._decay = decay.tolist()
        # Mean of a first-order response over the hold: cmd + (x0 - cmd) * tc/h (1 - e^-h/tc).
        self._mean_w = (tc / hold_s * (1.0 - decay)).tolist()
        self.thrust_n = [0.0] * n
        self.command_n = [0.0] * n

    def reset(self) -> None:
        self.thrust_n = [0.0] * self.n
        self.command_n = [0.0] * self.n

    def allocate(self, wrench_body: np.ndarray) -> np.ndarray:
        """Thrust commands for a desired body wrench; keeps moments when the forces must be scaled down."""
        w = [float(x) for x in wrench_body]
        alpha = 1.0
        t_mom = []
        t_force = []
        for row, lo, hi in zip(self._pinv_rows, self._lo, self._hi, strict=True):
            tm = row[3] * w[3] + row[4] * w[4] + row[5] * w[5]
            f = row[0] * w[0] + row[1] * w[1] + row[2] * w[2]
            t_mom.append(tm)
            t_force.append(f)
            if f > 1e-12:
                alpha = min(alpha, (hi - tm) / f)
            elif f < -1e-12:
                alpha = min(alpha, (lo - tm) / f)
        alpha = max(alpha, 0.0)
        return [
            min(hi, max(lo, tm + alpha * f)) for tm, f, lo, hi in zip(t_mom, t_force, self._lo, self._hi, strict=True)
        ]

    def step(self, command_n) -> list[float]:
        """Apply a command for one hold; returns the mean body wrench over the hold and advances the state."""
        cmd = [min(hi, max(lo, float(c))) for c, lo, hi in zip(command_n, self._lo, self._hi, strict=True)]
        mean = [c + (x - c) * mw for c, x, mw in zip(cmd, self.thrust_n, self._mean_w, strict=True)]
        self.thrust_n = [c + (x - c) * dk for c, x, dk in zip(cmd, self.thrust_n, self._decay, strict=True)]
        self.command_n = cmd
        out = [0.0] * 6
        for j, t in enumerate(mean):
            col = self._b_cols[j]
            for i in range(6):
                out[i] += col[i] * t
        return out

    @staticmethod
    def first_order_mean(x0: float, cmd: float, tc_s: float, hold_s: float) -> float:
        """Closed-form mean thrust over a hold (for tests and documentation)."""
        return cmd + (x0 - cmd) * tc_s / hold_s * (1.0 - math.exp(-hold_s / tc_s))
