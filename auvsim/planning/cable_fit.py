"""A short memory of detected cable points (cable frame) and the local curve fitted through them."""

from __future__ import annotations

import numpy as np

# Fewer points, or a shorter along span, do not fix a bearing: a single tracker record is one point.
MIN_POINTS = 2
MIN_SPAN_M = 0.3
# A quadratic (curvature, so no lag of the tangent behind a bend) needs enough points over enough span.
QUADRATIC_MIN_POINTS = 6
QUADRATIC_MIN_SPAN_FRAC = 0.5
# A fitted bearing this steep to the cable frame is not the cable (the frame assumes a well-aligned route).
MAX_BEARING_RAD = np.radians(75.0)


class CablePointMemory:
    """Cable points from any sensor in the prior's cable frame (along a, normal n), the latest `window_m` along.

    Tracker records are single points 0.25 m apart at 4 Hz x 0.25 m/s (one kept per camera frame); a
    camera line adds its few points. `fit` gives the cable's normal and bearing at the newest point from
    a least-squares polynomial n(a) over the window: a line while the window holds few points, a
    quadratic once it spans half the window.
    """

    def __init__(self, window_m: float, max_points: int = 512) -> None:
        if not window_m > 0:
            raise ValueError(f"window_m = {window_m!r}: expected > 0")
        self.window_m = float(window_m)
        self.max_points = int(max_points)
        self.points_an = np.zeros((0, 2))
        self.newest_a_m: float | None = None

    def add(self, points_an: np.ndarray) -> None:
        """Remember `points_an` (K, 2) as the newest; forget points more than the window along from them."""
        pts = np.asarray(points_an, float).reshape(-1, 2)
        if len(pts) == 0:
            return
        self.newest_a_m = float(pts[:, 0].mean())
        keep = np.vstack([self.points_an, pts])
        keep = keep[np.abs(keep[:, 0] - self.newest_a_m) <= self.window_m]
        self.points_an = keep[-self.max_points :]

    def clear(self) -> None:
        self.points_an = np.zeros((0, 2))
        self.newest_a_m = None

    def fit(self, a_m: float | None = None) -> tuple[np.ndarray, float] | None:
        """(point (a, n) on the fitted curve, its bearing [rad] in the cable frame) at `a_m` (default: newest).

        None when the window holds too few points or too short a span to fix a bearing, or the fit is steeper
        than a cable along the frame can be.
        """
        pts = self.points_an
        if self.newest_a_m is None or len(pts) < MIN_POINTS:
            return None
        span = float(np.ptp(pts[:, 0]))
        if span < MIN_SPAN_M:
            return None
        quadratic = len(pts) >= QUADRATIC_MIN_POINTS and span >= QUADRATIC_MIN_SPAN_FRAC * self.window_m
        ref = self.newest_a_m
        coef = np.polyfit(pts[:, 0] - ref, pts[:, 1], 2 if quadratic else 1)
        a = ref if a_m is None else float(a_m)
        x = a - ref
        n = float(np.polyval(coef, x))
        slope = float(np.polyval(np.polyder(coef), x))
        bearing = float(np.arctan(slope))
        if abs(bearing) > MAX_BEARING_RAD:
            return None
        return np.array([a, n]), bearing
