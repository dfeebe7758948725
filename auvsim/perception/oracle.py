"""The paper's perfect detector: the true camera footprint intersected with the exposed ground-truth cable."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.labels import ExposureFn, visible_cable
from auvsim.camera.render import CameraFrame, CameraPose
from auvsim.config import DetectorConfig
from auvsim.geometry.point_grid import OccupiedCells
from auvsim.perception.projection import footprint_quad, pixel_cov_to_seafloor, pixel_to_seafloor, seafloor_to_pixel
from auvsim.routes import Route
from auvsim.types import CableObservation, Detection, NavEstimate


class OracleDetector:
    """No false positives or negatives where the cable is exposed; needs no image.

    It reads only `frame.true_pose` and the route (with the scene's exposure when given): the visible
    cable samples inside the true footprint are seen through the true camera (their pixels), then
    placed on the seabed from the ESTIMATED pose, exactly as a perfect image detector would report them.
    """

    def __init__(
        self,
        route: Route,
        intr: Intrinsics,
        cfg: DetectorConfig,
        exposure: ExposureFn | None = None,
        cable_top_z_m: np.ndarray | None = None,
        cable_radius_m: float = 0.0,
    ) -> None:
        self.intr = intr
        self.cfg = cfg
        self._xyz = route.points_enu_m
        self._threshold = cfg.oracle_exposure_threshold
        self._exposure = None if exposure is None else np.asarray(exposure(route.arc_m), float)
        self._visible = visible_cable(route, None) if self._exposure is None else self._exposure >= self._threshold
        self._spacing_m = route.spacing_m
        # The render sees the tube's top, up to a diameter over the bed, and its silhouette a radius beside the axis:
        # the footprint on the plane of the tops grown by the radius. (The exact silhouette, at the axis height and
        # r / cos of each edge plane's tilt out, agreed less with the render's pixel-centre sampling: 198 vs 199
        # of 200 frames with ripples, 199 vs 200 without; experiments/oraclefix/repro_agreement.py.)
        self._top_z = None if cable_top_z_m is None else np.asarray(cable_top_z_m, float)
        self._pad_m = float(cable_radius_m) if cable_top_z_m is not None else 0.0
        # Samples near the footprint come from a k-d tree: a scan of every sample per frame grows with the route.
        self._tree = cKDTree(self._xyz[:, :2])
        # Most frames see no visible cable: the cells of the visible samples rule that out before the tree query.
        self._cells = OccupiedCells(self._xyz[self._visible, :2])

    def visible_length_m(self, pose: CameraPose) -> tuple[float, np.ndarray]:
        """Exact length of visible cable inside the footprint (segments clipped to it) and the clipped midpoints.

        With the cable's top heights the footprint is the image's on the plane of the clipped samples' mean top,
        grown by the cable radius (the tube's silhouette beside its axis), else on the flat seabed at the pose's
        altitude.
        With the scene's exposure a segment with one visible end counts where its interpolated exposure reaches
        the threshold (the rippled bed makes such crossings short and frequent); without it, both ends must be.
        """
        length_m, mids, _ = self._clip(pose)
        return length_m, mids

    def _clip(self, pose: CameraPose) -> tuple[float, np.ndarray, float | None]:
        """(visible length, clipped midpoints, z of the plane they were clipped on or None for the seabed)."""
        quad = footprint_quad(pose, self.intr)
        if _signed_area(quad) < 0:
            quad = quad[::-1]
        (x0, y0), (x1, y1), (x2, y2), (x3, y3) = quad.tolist()
        sp = self._spacing_m
        lo_x, lo_y = min(x0, x1, x2, x3) - sp, min(y0, y1, y2, y3) - sp
        hi_x, hi_y = max(x0, x1, x2, x3) + sp, max(y0, y1, y2, y3) + sp
        if not self._cells.may_hold(lo_x, lo_y, hi_x, hi_y):
            return 0.0, np.zeros((0, 2)), None  # no visible sample in the box: the query below would find none
        lo, hi = np.array([lo_x, lo_y]), np.array([hi_x, hi_y])
        xy = self._xyz[:, :2]
        cand = np.asarray(self._tree.query_ball_point(0.5 * (lo + hi), 0.5 * float(np.hypot(*(hi - lo))) * 1.001), int)
        cand = np.sort(cand[np.all((xy[cand] >= lo) & (xy[cand] <= hi), axis=1)])
        seg = cand[:-1][np.diff(cand) == 1]
        vis = self._visible
        t_lo, t_hi = np.zeros(len(seg)), np.ones(len(seg))
        if self._exposure is None:
            seg = seg[vis[seg] & vis[seg + 1]]
            t_lo, t_hi = t_lo[: len(seg)], t_hi[: len(seg)]
        else:
            seg = seg[vis[seg] | vis[seg + 1]]
            e0, de = self._exposure[seg], self._exposure[seg + 1] - self._exposure[seg]
            with np.errstate(divide="ignore", invalid="ignore"):
                t_cross = (self._threshold - e0) / de
            t_lo = np.where(de > 0, np.clip(t_cross, 0.0, 1.0), 0.0)
            t_hi = np.where(de < 0, np.clip(t_cross, 0.0, 1.0), 1.0)
        if len(seg) == 0:
            return 0.0, np.zeros((0, 2)), None
        z_plane = None
        if self._top_z is not None:
            z_plane = float(np.mean(self._top_z[np.concatenate([seg, seg + 1])]))
            at_top = CameraPose(pose.position_enu_m, pose.R_world_cam, float(pose.position_enu_m[2]) - z_plane)
            quad = footprint_quad(at_top, self.intr)
            if _signed_area(quad) < 0:
                quad = quad[::-1]
        p0, d = xy[seg], xy[seg + 1] - xy[seg]
        for k in range(4):
            a, b = quad[k], quad[(k + 1) % 4]
            n = np.array([-(b - a)[1], (b - a)[0]])  # inward for a counter-clockwise quad
            f0 = (p0 - a) @ n + self._pad_m * float(np.hypot(*n))
            fd = d @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                t = -f0 / fd
            enter, leave = fd > 0, fd < 0
            t_lo = np.where(enter, np.maximum(t_lo, t), t_lo)
            t_hi = np.where(leave, np.minimum(t_hi, t), t_hi)
            t_hi = np.where((fd == 0) & (f0 < 0), -1.0, t_hi)
        keep = t_hi > t_lo
        lengths = np.linalg.norm(d, axis=1) * np.clip(t_hi - t_lo, 0.0, None)
        mids = p0[keep] + (0.5 * (t_lo + t_hi))[keep, None] * d[keep]
        return float(lengths[keep].sum()), mids, z_plane

    def detect(self, frame: CameraFrame, est_pose: CameraPose, nav: NavEstimate) -> Detection | None:
        if frame.true_pose is None:
            raise ValueError("the oracle detector needs frame.true_pose")
        length_m, mids, z_plane = self._clip(frame.true_pose)
        if length_m <= 0.0 or length_m < self.cfg.oracle_min_visible_m:
            return None
        step = max(1, round(self.cfg.observation_spacing_m / self._spacing_m))
        sel = np.arange(0, len(mids), step)
        if sel[-1] != len(mids) - 1:
            sel = np.append(sel, len(mids) - 1)
        z_seabed = frame.true_pose.position_enu_m[2] - frame.true_pose.altitude_m
        pts3 = np.column_stack([mids[sel], np.full(len(sel), z_seabed if z_plane is None else z_plane)])
        uv = seafloor_to_pixel(pts3, frame.true_pose, self.intr)
        pts = pixel_to_seafloor(uv, est_pose, self.intr)[:, :2]
        cov = pixel_cov_to_seafloor(uv, est_pose, self.intr, self.cfg.pixel_sigma_px)
        direction = None
        if len(pts) > 1:
            d = pts[-1] - pts[0]
            n = float(np.linalg.norm(d))
            direction = d / n if n > 0 else None
        obs = CableObservation(nav.t_s, pts, cov, np.asarray(nav.position_cov_m2, float), 1.0, direction)
        return Detection(obs, None, 1.0, {"kind": "oracle", "n_points": len(pts)})


def _signed_area(quad: np.ndarray) -> float:
    """Shoelace area of a (4, 2) quad: positive counter-clockwise (only its sign is used)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = quad.tolist()
    return 0.5 * ((x0 * y1 + x1 * y2 + x2 * y3 + x3 * y0) - (y0 * x1 + y1 * x2 + y2 * x3 + y3 * x0))
