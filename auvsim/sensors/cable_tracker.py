"""Electromagnetic cable tracker (TSS 350 class): lateral offset and vertical range of a tone-energised cable.

The error model is the manufacturer's own trial data, not a fitted curve: TSS (International) Ltd,
"350 Cable Survey System" operation manual DPN 402197, Sec. 8.3.2, Table 8-1 (vertical measurement
errors) and Table 8-2 (lateral measurement errors), measured over a 60 m test loop carrying a 30 mA,
25 Hz tone at vertical ranges of 1-5 m and lateral offsets of 0-8 m; cells marked 'o/s' are where the
system fell back to one-sided calculation (which side the cable lies, not its offset). The manual's
Sec. 8.4 gives the update rate: one or four records per second.

- Systematic error: the tables, bilinearly interpolated in (vertical range, |lateral offset|); the
  response is symmetric about the array's axis (manual note 2), so the port-side tables serve both sides.
- Random error: the manual gives none. We take the cell-to-cell scatter of the same tables inside the
  +-2 m quality envelope (manual Sec. 6.2.1), per vertical-range row, as the 1-sigma of one reading
  (`_row_scatter_m`); `noise_scale` multiplies it for conditions worse than the manual's "ideal" ones.
- Drop-outs near ferrous or conductive clutter (chain, pipe, disused cable) distort the tone's field; no
  published rate exists, so `metal_dropout_radius_m` / `metal_dropout_prob` are assumptions to sweep.
- Only the energised conductor is seen: rope, rock and every other clutter class are invisible to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RegularGridInterpolator
from scipy.spatial import cKDTree

# Rows: vertical range (cm); columns: lateral offset (cm, port side shown; symmetric).
_VERTICAL_CM = np.array([100, 120, 140, 160, 180, 200, 250, 300, 350, 400, 500], float)
_LATERAL_CM = np.array([0, 20, 40, 60, 80, 100, 120, 140, 160, 180, 200, 220, 250, 300, 400, 600, 800], float)
_OS = np.nan  # 'o/s': one-sided calculation only
# Table 8-1 as printed (rows 500 ... 100 cm, columns -800 ... 0 cm), reordered below to ascending axes.
_TABLE_8_1_CM = [
    [-129, -95, -58, -27, -27, -28, -26, -22, -15, -14, -10, -10, -9, -7, -6, -2, -1],
    [-89, -74, -37, -12, -12, -11, -9, -6, -4, -4, -2, -4, -5, -4, 0, 3, 5],
    [-72, -64, -34, -11, -11, -7, -3, -2, -1, 1, 2, 2, 1, 3, 4, 7, 8],
    [-48, -44, -24, -7, -5, -2, 0, 2, 1, 2, 3, 2, 2, 1, 5, 8, 11],
    [-19, -34, -22, -7, -4, -3, -1, 0, 1, 2, 4, 3, 4, 4, 4, 4, 6],
    [-29, -27, -16, -4, -2, 1, 2, 3, 1, 4, 5, 4, 2, 1, 2, 1, 7],
    [_OS, _OS, -15, -4, -2, -1, 1, 2, 3, 5, 5, 5, 3, 2, -1, 2, 6],
    [_OS, -10, -14, -3, -2, 0, 2, 2, 2, 2, 3, 4, 3, 2, 0, 4, 6],
    [_OS, _OS, -9, -2, 0, 2, 3, 3, 3, 5, 6, 6, 5, 3, 0, 2, 4],
    [_OS, _OS, -4, -1, 1, 3, 4, 4, 5, 4, 3, 4, 4, 4, 2, 4, 4],
    [_OS, _OS, 1, 1, 0, 1, 2, 3, 3, 4, 6, 4, 3, 1, 0, 2, 1],
]
# Table 8-2 as printed (columns -800 ... -20 cm; the 0 cm column is '-': no lateral error at zero offset,
# which we take as 0).
_TABLE_8_2_CM = [
    [-48, -1, 13, 12, 18, 12, 8, 9, 10, 5, 3, 3, 3, 1, -1, -5],
    [-9, -3, 19, 13, 16, 12, 8, 1, 12, 4, 5, 4, 5, 1, -2, -5],
    [9, 14, 14, 13, 15, 12, 8, 9, 11, 4, 5, 4, 5, 1, -2, -5],
    [45, 28, 18, 15, 15, 12, 8, 9, 9, 4, 4, 4, 4, 1, -3, -6],
    [146, 46, 17, 15, 14, 14, 8, 9, 9, 4, 4, 4, 4, 2, -3, -6],
    [239, 60, 22, 18, 16, 14, 10, 10, 9, 3, 4, 4, 3, 1, -4, -6],
    [_OS, _OS, 24, 18, 16, 14, 11, 10, 10, 3, 4, 5, 3, 0, -4, -6],
    [_OS, 149, 32, 23, 18, 15, 12, 11, 11, 4, 5, 5, 2, 0, -5, -7],
    [_OS, _OS, 35, 23, 12, 16, 15, 11, 12, 4, 5, 5, 2, -1, -5, -7],
    [_OS, _OS, 58, 26, 25, 16, 17, 11, 14, 5, 7, 5, 2, -1, -5, -8],
    [_OS, _OS, 81, 36, 29, 17, 19, 12, 16, 5, 8, 5, 2, -2, -7, -8],
]
METAL_DEBRIS = ("chain", "pipe", "old_cable")  # auvsim.scene.linear.DEBRIS_KINDS that carry or bend the field
QUALITY_ENVELOPE_M = 2.0  # manual Sec. 6.2.1: "the quality envelope will still be at +-2m"
TABLE_MAX_VERTICAL_M = float(_VERTICAL_CM[-1]) / 100.0
TABLE_MAX_LATERAL_M = float(_LATERAL_CM[-1]) / 100.0
TABLE_MIN_VERTICAL_M = float(_VERTICAL_CM[0]) / 100.0


def _ascending(rows: list[list[float]], zero_column: bool) -> np.ndarray:
    """Printed table (rows 500 -> 100 cm, columns -800 -> 0 cm) as metres on ascending (vertical, |lateral|)."""
    t = np.array(rows, float)[::-1, ::-1] / 100.0
    if not zero_column:
        t = np.column_stack([np.zeros(len(t)), t])
    return t


VERTICAL_ERROR_M = _ascending(_TABLE_8_1_CM, zero_column=True)  # (11, 17)
LATERAL_ERROR_M = _ascending(_TABLE_8_2_CM, zero_column=False)  # (11, 17)
ONE_SIDED = np.isnan(VERTICAL_ERROR_M) | np.isnan(LATERAL_ERROR_M)


def _row_scatter_m(table_m: np.ndarray, first_column: int = 0) -> np.ndarray:
    """Per vertical-range row: the 1-sigma scatter of one reading, from neighbouring cells inside +-2 m.

    Adjacent cells of a row differ by the smooth trend plus two independent reading errors; second
    differences cancel the trend to first order, and var(e0 - 2 e1 + e2) = 6 sigma^2.
    """
    inside = (_LATERAL_CM / 100.0 <= QUALITY_ENVELOPE_M) & (np.arange(len(_LATERAL_CM)) >= first_column)
    rows = table_m[:, inside]
    d2 = rows[:, :-2] - 2.0 * rows[:, 1:-1] + rows[:, 2:]
    return np.sqrt(np.nanmean(d2**2, axis=1) / 6.0)


VERTICAL_SIGMA_M = _row_scatter_m(VERTICAL_ERROR_M)  # (11,)
LATERAL_SIGMA_M = _row_scatter_m(LATERAL_ERROR_M, first_column=1)  # (11,): the 0 cm column is not a measurement


def _grid(values: np.ndarray) -> RegularGridInterpolator:
    return RegularGridInterpolator((_VERTICAL_CM / 100.0, _LATERAL_CM / 100.0), values, bounds_error=False)


_VERT_BIAS = _grid(np.nan_to_num(VERTICAL_ERROR_M))
_LAT_BIAS = _grid(np.nan_to_num(LATERAL_ERROR_M))
_ONE_SIDED = _grid(ONE_SIDED.astype(float))


def table_errors_m(vertical_m: float, lateral_abs_m: float) -> tuple[float, float, float, float, bool]:
    """(vertical bias, lateral bias, vertical sigma, lateral sigma, one-sided) at a true target position.

    Vertical ranges below the table's first row use that row (the manual measured from 1 m).
    """
    v = float(np.clip(vertical_m, TABLE_MIN_VERTICAL_M, TABLE_MAX_VERTICAL_M))
    lat = float(np.clip(lateral_abs_m, 0.0, TABLE_MAX_LATERAL_M))
    pt = np.array([[v, lat]])
    one_sided = bool(_ONE_SIDED(pt)[0] > 0.0)
    vb = float(_VERT_BIAS(pt)[0])
    lb = float(_LAT_BIAS(pt)[0])
    vs = float(np.interp(v, _VERTICAL_CM / 100.0, VERTICAL_SIGMA_M))
    ls = float(np.interp(v, _VERTICAL_CM / 100.0, LATERAL_SIGMA_M))
    return vb, lb, vs, ls, one_sided


@dataclass(frozen=True)
class TrackerReading:
    """One tracker record in the vehicle body frame (x forward, y left, z up), as the autonomy receives it.

    `lateral_left_m` is the measured offset of the cable from the coil array's centre along body +y (the TSS
    LAT field is starboard-positive: LAT = -lateral_left_m); `vertical_m` the range below the array (VRT);
    `cover_m` the depth of burial (COV = VRT - coil altitude). One-sided readings carry the side only.
    """

    t_s: float
    lateral_left_m: float
    vertical_m: float
    cover_m: float
    lateral_sigma_m: float
    vertical_sigma_m: float
    one_sided: bool


@dataclass(frozen=True)
class TrackerTruth:
    """Where the energised conductor really crosses the coil array's transverse plane (simulator side)."""

    lateral_left_m: float
    vertical_m: float
    arc_m: float


class CableTracker:
    """Senses the energised cable's axis (`conductor_xyz_m`, burial included) from a belly-mounted coil array.

    Args:
        conductor_xyz_m: (N, 3) ENU axis of the energised cable (the scene's cable profile, burial depth in z).
        conductor_arc_m: (N,) arc length of those samples.
        metal_xy_m: (M, 2) points on ferrous / conductive clutter (chain, pipe, disused cable) that distort
            the field; empty for none.
        cfg: the tracker section of the config.
        rng: the seeded generator of this run's tracker noise and drop-outs.
    """

    def __init__(
        self,
        conductor_xyz_m: np.ndarray,
        conductor_arc_m: np.ndarray,
        metal_xy_m: np.ndarray,
        cfg,
        rng: np.random.Generator,
    ) -> None:
        self.cfg = cfg
        self.rng = rng
        self._xyz = np.asarray(conductor_xyz_m, float)
        self._arc = np.asarray(conductor_arc_m, float)
        self._tree = cKDTree(self._xyz[:, :2])
        metal = np.asarray(metal_xy_m, float).reshape(-1, 2)
        self._metal_tree = cKDTree(metal) if len(metal) else None
        self.max_lateral_m = min(float(cfg.max_lateral_m), TABLE_MAX_LATERAL_M)
        self.max_vertical_m = min(float(cfg.max_vertical_m), TABLE_MAX_VERTICAL_M)

    def coil_position(self, position_enu_m: np.ndarray, rot_body_to_enu: np.ndarray) -> np.ndarray:
        """ENU position of the coil array's centre: `mount_below_m` under the vehicle origin, in the body frame."""
        return np.asarray(position_enu_m, float) + rot_body_to_enu @ np.array([0.0, 0.0, -self.cfg.mount_below_m])

    def true_target(self, position_enu_m: np.ndarray, rot_body_to_enu: np.ndarray) -> TrackerTruth | None:
        """The conductor's crossing of the array's transverse (body y-z) plane nearest the array, if in range.

        The array measures where the cable passes under its transverse line; a cable that ends or turns
        back before crossing that plane within range gives no record.
        """
        coil = self.coil_position(position_enu_m, rot_body_to_enu)
        reach = float(np.hypot(self.max_lateral_m, self.max_vertical_m))
        idx = np.sort(np.asarray(self._tree.query_ball_point(coil[:2], reach), int))
        if len(idx) == 0:
            return None
        body = (self._xyz[idx] - coil) @ rot_body_to_enu  # rows: body-frame coordinates of the samples
        x = body[:, 0]
        contiguous = np.diff(idx) == 1
        cross = np.flatnonzero(contiguous & (np.sign(x[:-1]) != np.sign(x[1:])))
        if len(cross) == 0:
            return None  # beyond a cable end, or a cable that does not pass under the array within range
        t = x[cross] / (x[cross] - x[cross + 1])
        pts = body[cross] + t[:, None] * (body[cross + 1] - body[cross])
        arcs = self._arc[idx[cross]] + t * (self._arc[idx[cross + 1]] - self._arc[idx[cross]])
        k = int(np.argmin(np.hypot(pts[:, 1], pts[:, 2])))
        p, arc = pts[k], float(arcs[k])
        lateral, vertical = float(p[1]), float(-p[2])
        if vertical <= 0.0 or vertical > self.max_vertical_m or abs(lateral) > self.max_lateral_m:
            return None
        return TrackerTruth(lateral, vertical, arc)

    def _near_metal(self, coil_xy: np.ndarray) -> bool:
        if self._metal_tree is None or self.cfg.metal_dropout_radius_m <= 0:
            return False
        return bool(self._metal_tree.query_ball_point(coil_xy, self.cfg.metal_dropout_radius_m, return_length=True))

    def measure(
        self, t_s: float, position_enu_m: np.ndarray, rot_body_to_enu: np.ndarray, altitude_m: float
    ) -> TrackerReading | None:
        """One record from the TRUE vehicle pose (the sensor is on the vehicle), or None: out of range / drop-out.

        `altitude_m` is the vehicle's measured (DVL) altitude, from which the array's altitude and the cover
        follow, as the 350 computes COV from its altimeter input.
        """
        return self.read(
            t_s, self.true_target(position_enu_m, rot_body_to_enu), position_enu_m, rot_body_to_enu, altitude_m
        )

    def read(
        self,
        t_s: float,
        truth: TrackerTruth | None,
        position_enu_m: np.ndarray,
        rot_body_to_enu: np.ndarray,
        altitude_m: float,
    ) -> TrackerReading | None:
        """`measure` for a target already found by `true_target` at this pose (a caller that logs it finds it once)."""
        # Draw every frame's random numbers in a fixed order so that drop-outs do not shift later noise.
        u_drop, u_metal = self.rng.random(2)
        n_v, n_l = self.rng.standard_normal(2)
        if truth is None:
            return None
        coil = self.coil_position(position_enu_m, rot_body_to_enu)
        if u_drop < self.cfg.dropout_prob:
            return None
        if u_metal < self.cfg.metal_dropout_prob and self._near_metal(coil[:2]):
            return None
        vb, lb, vs, ls, one_sided = table_errors_m(truth.vertical_m, abs(truth.lateral_left_m))
        vs, ls = vs * self.cfg.noise_scale, ls * self.cfg.noise_scale
        vertical = max(truth.vertical_m + vb + vs * n_v, 0.0)
        side = 1.0 if truth.lateral_left_m >= 0 else -1.0
        lateral = side * max(abs(truth.lateral_left_m) + lb + ls * n_l, 0.0)
        coil_altitude_m = float(altitude_m) - self.cfg.mount_below_m
        if one_sided:
            # The system reports the side, not the offset: no usable position.
            return TrackerReading(t_s, side * np.inf, vertical, vertical - coil_altitude_m, np.inf, vs, True)
        # The sigma the autonomy is told: the manual's whole error at the MEASURED position (its systematic
        # part too, which the manual says not to correct for), not the scatter alone: at 2 m range and 8 m
        # offset the table's error is 2.4 m while its scatter is 1 cm.
        mvb, mlb, mvs, mls, _ = table_errors_m(vertical, abs(lateral))
        lat_sigma = float(np.hypot(mlb, mls * self.cfg.noise_scale))
        vert_sigma = float(np.hypot(mvb, mvs * self.cfg.noise_scale))
        return TrackerReading(t_s, lateral, vertical, vertical - coil_altitude_m, lat_sigma, vert_sigma, False)


def metal_points_xy(clutter) -> np.ndarray:
    """(M, 2) vertices of the scene's ferrous / conductive linear debris (chain, pipe, disused cable).

    `clutter`: a scene's `Clutter`, or a lazy `ClutterSource` (a tiled scene's), whose debris alone is then drawn
    along the whole route (the same items, in the same order, as the whole scene's clutter holds).
    """
    if clutter is None:
        return np.zeros((0, 2))
    if hasattr(clutter, "gather"):
        clutter = clutter.gather(kinds=("debris",))
    pts = []
    for mesh in clutter.meshes:
        if any(mesh.material.startswith(f"debris_{k}_") for k in METAL_DEBRIS):
            pts.append(np.asarray(mesh.vertices, float)[:, :2])
    return np.vstack(pts)[::4] if pts else np.zeros((0, 2))
