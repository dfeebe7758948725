"""Scoring from ground truth: observed cable intervals and the observation efficiency of eq. (3)."""

from __future__ import annotations

import numpy as np


def union_intervals(intervals: np.ndarray) -> np.ndarray:
    """Merge (K, 2) [start, end] intervals into a sorted disjoint union."""
    iv = np.asarray(intervals, float).reshape(-1, 2)
    iv = iv[iv[:, 1] > iv[:, 0]]
    if len(iv) == 0:
        return np.zeros((0, 2))
    iv = iv[np.argsort(iv[:, 0])]
    out = [iv[0].copy()]
    for a, b in iv[1:]:
        if a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append(np.array([a, b]))
    return np.array(out)


def intersect_intervals(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection of two interval sets (each unioned first)."""
    a, b = union_intervals(a), union_intervals(b)
    out = []
    i = j = 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i, 0], b[j, 0]), min(a[i, 1], b[j, 1])
        if hi > lo:
            out.append((lo, hi))
        if a[i, 1] < b[j, 1]:
            i += 1
        else:
            j += 1
    return np.array(out, float).reshape(-1, 2)


def total_length(intervals: np.ndarray) -> float:
    u = union_intervals(intervals)
    return float(np.sum(u[:, 1] - u[:, 0]))


def observation_efficiency(
    observed: np.ndarray, exposed: np.ndarray, first_observation_m: float | None, end_m: float
) -> float:
    """Eq. (3): observed length / observable length remaining after the first observation.

    Args:
        observed: (K, 2) arc-length intervals of cable that fell inside captured footprints.
        exposed: (J, 2) arc-length intervals where the cable is exposed (observable).
        first_observation_m: arc-length position where the cable was first observed; None if never.
        end_m: arc length of the route's far end.

    Returns:
        Efficiency in [0, 1]; 0.0 when the cable was never observed.
    """
    if first_observation_m is None:
        return 0.0
    remaining = intersect_intervals(exposed, np.array([[first_observation_m, end_m]]))
    denom = total_length(remaining)
    if denom <= 0:
        return 1.0
    num = total_length(intersect_intervals(observed, remaining))
    return num / denom


def points_in_quad(points_xy: np.ndarray, quad_xy: np.ndarray) -> np.ndarray:
    """Which (N, 2) points lie inside a convex quadrilateral (4, 2) given in either winding."""
    q = np.asarray(quad_xy, float)
    p = np.asarray(points_xy, float)
    signs = []
    for k in range(4):
        a, b = q[k], q[(k + 1) % 4]
        signs.append((b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0]))
    s = np.stack(signs)
    return np.all(s >= 0, axis=0) | np.all(s <= 0, axis=0)


def footprint_intervals(
    arc_m: np.ndarray, cable_xy: np.ndarray, quad_xy: np.ndarray, spacing_m: float | None = None
) -> np.ndarray:
    """Arc-length intervals of the cable polyline inside one camera footprint quad.

    Each polyline sample inside the footprint stands for half a spacing either side, so a
    run of inside samples becomes one interval; this is exact to the sample spacing.
    """
    arc = np.asarray(arc_m, float)
    inside = points_in_quad(cable_xy, quad_xy)
    if not inside.any():
        return np.zeros((0, 2))
    h = 0.5 * (spacing_m if spacing_m is not None else float(np.median(np.diff(arc))))
    idx = np.flatnonzero(inside)
    # A gap in index or in arc length (a subset of the polyline was passed in) splits the run.
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(arc[idx]) > 3.0 * h))
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    lo = np.maximum(arc[starts] - h, arc[0])
    hi = np.minimum(arc[ends] + h, arc[-1])
    return np.column_stack([lo, hi])
