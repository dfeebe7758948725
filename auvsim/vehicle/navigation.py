"""Navigation sensors (DVL, AHRS, depth, USBL) with systematic errors, and a dead-reckoning EKF.

The truth-side error states (DVL scale factor, heading bias) live in `NavSensors`; the estimator only sees
the measurements. EKF state: [x_enu_m, y_enu_m, heading_bias_rad, dvl_scale_error].
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from auvsim.geometry.angles import wrap_angle_scalar
from auvsim.vehicle.params import Sensors


@dataclass(frozen=True)
class DriftModel:
    """1-sigma of the systematic errors, split from the configured drift per distance."""

    heading_bias_sigma_rad: float
    scale_sigma: float

    @classmethod
    def from_drift(cls, drift_frac: float, heading_share: float) -> DriftModel:
        # A heading bias b moves the position by b * d across track, a scale error s by s * d along it, so
        # b^2 + s^2 = frac^2 makes the RMS horizontal drift frac * distance.
        return cls(
            heading_bias_sigma_rad=drift_frac * math.sqrt(heading_share),
            scale_sigma=drift_frac * math.sqrt(1.0 - heading_share),
        )


class TileStore:
    """Terrain tiles that the `TerrainCache`s of one terrain share (the missions of a process on one route).

    A tile is a pure function of the terrain, the tile size and the resolution (the key), so a stored tile
    equals a recomputed one bit for bit; least recently used tiles go beyond `cap` (one is ~0.2 MB).
    """

    def __init__(self, cap: int = 128) -> None:
        self.cap = max(1, int(cap))
        self._tiles: OrderedDict[tuple[float, float, int, int], np.ndarray] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._tiles)

    def get(self, key: tuple[float, float, int, int]) -> np.ndarray | None:
        tile = self._tiles.get(key)
        if tile is None:
            self.misses += 1
            return None
        self.hits += 1
        self._tiles.move_to_end(key)
        return tile

    def put(self, key: tuple[float, float, int, int], tile: np.ndarray) -> None:
        tile.flags.writeable = False  # shared by every mission that asks: nobody may change it
        self._tiles[key] = tile
        self._tiles.move_to_end(key)
        while len(self._tiles) > self.cap:
            self._tiles.popitem(last=False)


class TerrainCache:
    """Bilinear lookup of a terrain callable on cached 0.1 m tiles (the callable is slow per point).

    With a `store`, tiles come from and go to it (shared with other caches of the same terrain callable).
    """

    def __init__(self, height_fn, tile_m: float = 16.0, res_m: float = 0.1, store: TileStore | None = None):
        self.fn = height_fn
        self.tile_m = tile_m
        self.res_m = res_m
        self.n = round(tile_m / res_m)
        self.store = store if height_fn is not None else None
        self.tiles: dict[tuple[int, int], np.ndarray] = {}
        # The compiled nav tick's copy: the same tiles in a few fixed slots, filled on a miss (round robin).
        self.slot_keys = np.full((16, 2), np.iinfo(np.int64).min, np.int64)
        self.slot_tiles = np.zeros((16, self.n + 1, self.n + 1)) if height_fn is not None else np.zeros((16, 1, 1))
        self._next_slot = 0

    def _tile_values(self, tx: int, ty: int) -> np.ndarray:
        key = (float(self.tile_m), float(self.res_m), int(tx), int(ty))
        if self.store is not None and (hit := self.store.get(key)) is not None:
            return hit
        g = np.arange(self.n + 1) * self.res_m
        gx, gy = np.meshgrid(tx * self.tile_m + g, ty * self.tile_m + g, indexing="ij")
        tile = np.array(self.fn(gx, gy), float)
        if self.store is not None:
            self.store.put(key, tile)
        return tile

    def load_slot(self, tx: int, ty: int) -> None:
        """Put tile (tx, ty) into the next slot for the compiled lookup (from the Python tiles when there)."""
        k = self._next_slot
        have = self.tiles.get((tx, ty))
        self.slot_tiles[k] = have if have is not None else self._tile_values(tx, ty)
        self.slot_keys[k] = (tx, ty)
        self._next_slot = (k + 1) % len(self.slot_keys)

    def __call__(self, x: float, y: float) -> float:
        if self.fn is None:
            return 0.0
        tx, ty = math.floor(x / self.tile_m), math.floor(y / self.tile_m)
        tile = self.tiles.get((tx, ty))
        if tile is None:
            if len(self.tiles) > 64:
                self.tiles.clear()
            hit = np.flatnonzero((self.slot_keys[:, 0] == tx) & (self.slot_keys[:, 1] == ty))
            tile = (self.slot_tiles[hit[0]] if len(hit) else self._tile_values(tx, ty)).tolist()
            self.tiles[(tx, ty)] = tile
        fx = (x - tx * self.tile_m) / self.res_m
        fy = (y - ty * self.tile_m) / self.res_m
        i, j = min(int(fx), self.n - 1), min(int(fy), self.n - 1)
        ax, ay = fx - i, fy - j
        r0, r1 = tile[i], tile[i + 1]
        return (r0[j] * (1 - ax) + r1[j] * ax) * (1 - ay) + (r0[j + 1] * (1 - ax) + r1[j + 1] * ax) * ay


class NavSensors:
    """Simulated sensors: draws the per-run systematic errors and adds noise to truth."""

    def __init__(self, sensors: Sensors, drift: DriftModel, rng: np.random.Generator):
        self.s = sensors
        self.drift = drift
        self.rng = rng
        self.heading_bias_rad = 0.0
        self.scale_error = 0.0
        self._buf: list[float] = []
        self.buf_array = np.zeros(0)
        self._i = 0

    def _normals(self, k: int) -> list[float]:
        # Standard normals drawn in blocks: one Generator call per block instead of several per tick.
        if self._i + k > len(self._buf):
            self.buf_array = self.rng.standard_normal(4096)  # the compiled nav tick reads the block as an array
            self._buf = self.buf_array.tolist()
            self._i = 0
        out = self._buf[self._i : self._i + k]
        self._i += k
        return out

    def draw_errors(self) -> None:
        self.heading_bias_rad = float(self.rng.normal(0.0, self.drift.heading_bias_sigma_rad))
        self.scale_error = float(self.rng.normal(0.0, self.drift.scale_sigma))

    def dvl(self, v_body_mps, v_rel_body_mps, altitude_m: float) -> tuple[tuple | None, tuple, float]:
        """Bottom-track velocity (None without lock), water-track (surge, sway) and altitude (nan without lock)."""
        s = self.s
        n = self._normals(6)
        sw = s.dvl_water_track_sigma_mps
        water_u = (v_rel_body_mps[0] + sw * n[0], v_rel_body_mps[1] + sw * n[5])
        if not (s.dvl_min_range_m <= altitude_m <= s.dvl_max_range_m):
            return None, water_u, math.nan
        k = 1.0 + self.scale_error
        sv = s.dvl_velocity_sigma_mps
        vel = (k * v_body_mps[0] + sv * n[1], k * v_body_mps[1] + sv * n[2], k * v_body_mps[2] + sv * n[3])
        alt_sigma = s.dvl_altitude_sigma_m + s.dvl_altitude_sigma_frac * altitude_m
        return vel, water_u, altitude_m + alt_sigma * n[4]

    def ahrs(self, rpy_rad, omega_body_radps) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        s = self.s
        n = self._normals(6)
        rpy = (
            rpy_rad[0] + s.ahrs_attitude_sigma_rad * n[0],
            rpy_rad[1] + s.ahrs_attitude_sigma_rad * n[1],
            wrap_angle_scalar(rpy_rad[2] + self.heading_bias_rad + s.ahrs_heading_sigma_rad * n[2]),
        )
        sr = s.ahrs_rate_sigma_radps
        w = omega_body_radps
        return rpy, (w[0] + sr * n[3], w[1] + sr * n[4], w[2] + sr * n[5])

    def depth(self, depth_m: float) -> float:
        return depth_m + self.s.depth_sigma_m * self._normals(1)[0]

    def usbl(self, position_enu_m, depth_m: float, transceiver_xy_m) -> tuple[np.ndarray, float]:
        """A USBL fix from a surface transceiver: sigma = max(min_sigma, frac * slant range)."""
        dx = position_enu_m[0] - transceiver_xy_m[0]
        dy = position_enu_m[1] - transceiver_xy_m[1]
        slant = math.sqrt(dx * dx + dy * dy + depth_m * depth_m)
        sigma = max(self.s.usbl_min_sigma_m, self.s.usbl_range_frac * slant)
        fix = np.array([position_enu_m[0], position_enu_m[1]]) + self.rng.normal(0.0, sigma, 2)
        return fix, sigma


class DeadReckoningEKF:
    """DVL/AHRS dead reckoning with heading-bias and scale-error states; optional USBL position updates."""

    def __init__(self, sensors: Sensors, drift: DriftModel):
        self.s = sensors
        self.drift = drift
        self.x = np.zeros(4)
        self.p = np.zeros((4, 4))
        self._vl_prev: tuple[float, float] | None = None
        self._psi_prev = 0.0
        self.distance_m = 0.0
        self.velocity_world = (0.0, 0.0)
        self._f = np.eye(4)
        self._q = np.zeros((4, 4))

    def reset(self, xy_m, start_sigma_m: float) -> None:
        self.x[:] = (xy_m[0], xy_m[1], 0.0, 0.0)
        self.p[:] = np.diag(
            [start_sigma_m**2, start_sigma_m**2, self.drift.heading_bias_sigma_rad**2, self.drift.scale_sigma**2]
        )
        self._vl_prev = None
        self.distance_m = 0.0
        self.velocity_world = (0.0, 0.0)

    @property
    def heading_bias_rad(self) -> float:
        return float(self.x[2])

    @property
    def scale_error(self) -> float:
        return float(self.x[3])

    def predict(self, dt_s: float, v_body_mps, rpy_meas_rad, have_lock: bool) -> None:
        """Propagate over dt with the latest DVL velocity (trapezoid between samples)."""
        phi, theta, psi_m = rpy_meas_rad
        if have_lock:
            vx, vy, vz = v_body_mps
            # Body -> level frame with measured roll and pitch (ZYX Euler), horizontal part only.
            cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
            lx = cth * vx + sth * (sph * vy + cph * vz)
            ly = cph * vy - sph * vz
            vl = (lx, ly)
        else:
            vl = self._vl_prev if self._vl_prev is not None else (0.0, 0.0)
        prev = self._vl_prev if self._vl_prev is not None else vl
        psi_prev = self._psi_prev if self._vl_prev is not None else psi_m
        b, s = self.x[2], self.x[3]
        k = 1.0 / (1.0 + s)
        c0, s0 = math.cos(psi_prev - b), math.sin(psi_prev - b)
        c1, s1 = math.cos(psi_m - b), math.sin(psi_m - b)
        w0x, w0y = c0 * prev[0] - s0 * prev[1], s0 * prev[0] + c0 * prev[1]
        w1x, w1y = c1 * vl[0] - s1 * vl[1], s1 * vl[0] + c1 * vl[1]
        vwx, vwy = 0.5 * (w0x + w1x) * k, 0.5 * (w0y + w1y) * k
        self.x[0] += vwx * dt_s
        self.x[1] += vwy * dt_s
        self.velocity_world = (vwx, vwy)
        self.distance_m += math.hypot(vwx, vwy) * dt_s
        # d/db of R(psi - b) v = -(dR/dpsi) v = (vwy, -vwx); d/ds of v/(1+s) = -v k.
        f = self._f
        f[0, 2], f[1, 2] = vwy * dt_s, -vwx * dt_s
        f[0, 3], f[1, 3] = -vwx * k * dt_s, -vwy * k * dt_s
        sv = self.s.dvl_velocity_sigma_mps if have_lock else self.s.no_lock_velocity_sigma_mps
        sh = self.s.ahrs_heading_sigma_rad
        q = self._q
        # DVL white noise, plus heading white noise moving the position perpendicular to the velocity.
        q[0, 0] = (sv * dt_s) ** 2 + (sh * vwy * dt_s) ** 2
        q[1, 1] = (sv * dt_s) ** 2 + (sh * vwx * dt_s) ** 2
        q[0, 1] = q[1, 0] = -(sh**2) * vwx * vwy * dt_s**2
        self.p = f @ self.p @ f.T + q
        self._vl_prev = vl
        self._psi_prev = psi_m

    def update_position(self, fix_xy_m, sigma_m: float) -> float:
        """USBL (or any absolute) 2-D position fix; returns the innovation NIS."""
        h = np.zeros((2, 4))
        h[0, 0] = h[1, 1] = 1.0
        r = np.eye(2) * sigma_m**2
        innov = np.asarray(fix_xy_m, float) - self.x[:2]
        s = h @ self.p @ h.T + r
        k = self.p @ h.T @ np.linalg.inv(s)
        self.x = self.x + k @ innov
        ikh = np.eye(4) - k @ h
        self.p = ikh @ self.p @ ikh.T + k @ r @ k.T
        return float(innov @ np.linalg.solve(s, innov))

    def heading(self, psi_meas_rad: float) -> float:
        return wrap_angle_scalar(psi_meas_rad - self.x[2])
