"""Synthetic kinematic observation streams (a tracking AUV with drifting navigation) for mapper tests and benchmarks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvsim.routes import Route, arc_length
from auvsim.types import CableObservation, NavEstimate

_WINDOW_M = 25.0  # arc length either side of the vehicle searched for cable inside the footprint


@dataclass(frozen=True)
class StreamFrame:
    """One 1 Hz frame: the observation (None where the cable is buried), nav estimate and truth offset."""

    observation: CableObservation | None
    nav: NavEstimate
    nav_error_enu_m: np.ndarray  # (2,) estimate minus truth (simulator side only)


def tracking_stream(
    route: Route,
    rng: np.random.Generator,
    speed_mps: float = 0.25,
    rate_hz: float = 1.0,
    footprint_m: tuple[float, float] = (1.7, 1.3),
    points_per_frame: int = 3,
    detection_sigma_m: float = 0.05,
    drift_frac: float = 0.005,
    initial_sigma_m: float = 0.1,
    tracking_sigma_m: float = 0.2,
    start_arc_m: float = 0.0,
    end_arc_m: float | None = None,
    heading_bias_rad: float | None = None,
    scale_error: float = 0.0,
) -> list[StreamFrame]:
    """Frames of an AUV flying along the true cable with a dead-reckoning error of `drift_frac` of distance.

    The navigation error is an initial offset plus a heading-bias-like drift `D * drift_frac * u`
    (u ~ N(0, I) per mission), so its reported covariance `(initial**2 + (f D)**2) I` is exact.
    With `heading_bias_rad` the error is instead the dead reckoning of a constant AHRS heading bias and DVL
    scale error (`scale_error`), as `auvsim.vehicle.navigation` simulates them: the estimated track is the true
    one rotated by the bias and scaled by ``1 + scale_error`` about the start, plus the initial offset
    (the reported covariance stays ``(initial**2 + (f D)**2) I``), and the camera's relative vectors turn
    with the biased heading.
    Observations hold `points_per_frame` exposed truth points inside the camera footprint
    (length along the heading x width), seen through that error and a detection error.
    """
    xy = route.points_enu_m[:, :2]
    s = arc_length(xy)
    buried = route.is_buried(s)
    end = s[-1] if end_arc_m is None else min(end_arc_m, s[-1])
    step = speed_mps / rate_hz
    e0 = rng.normal(0.0, initial_sigma_m, 2)
    u = rng.normal(0.0, 1.0, 2)
    lateral = 0.0
    frames = []
    rot = None
    if heading_bias_rad is not None:
        c, sn = np.cos(heading_bias_rad), np.sin(heading_bias_rad)
        rot = (1.0 + scale_error) * np.array([[c, -sn], [sn, c]])
    pos0 = None
    for k, arc in enumerate(np.arange(start_arc_m, end, step)):
        dist = arc - start_arc_m
        i = min(int(np.searchsorted(s, arc)), len(s) - 2)
        tangent = xy[i + 1] - xy[i]
        tangent /= np.linalg.norm(tangent)
        normal = np.array([-tangent[1], tangent[0]])
        lateral = 0.8 * lateral + rng.normal(0.0, tracking_sigma_m * 0.6)
        pos_true = xy[i] + lateral * normal
        if pos0 is None:
            pos0 = pos_true
        err = e0 + drift_frac * dist * u if rot is None else e0 + (rot - np.eye(2)) @ (pos_true - pos0)
        var = initial_sigma_m**2 + (drift_frac * dist) ** 2
        heading = float(np.arctan2(tangent[1], tangent[0]))
        nav = NavEstimate(
            t_s=k / rate_hz,
            position_enu_m=np.array([*(pos_true + err), -route.depth_m]),
            rpy_rad=np.array([0.0, 0.0, heading]),
            velocity_body_mps=np.array([speed_mps, 0.0, 0.0]),
            altitude_m=2.0,
            depth_m=route.depth_m - 2.0,
            position_cov_m2=var * np.eye(2),
            distance_travelled_m=float(dist),
        )
        # Only the route samples within a window of arc length can lie in the footprint (a route that does
        # not come back on itself within it): a scan of the whole route per frame made 10 km streams O(N^2).
        lo = int(np.searchsorted(s, arc - _WINDOW_M))
        hi = int(np.searchsorted(s, arc + _WINDOW_M))
        rel = xy[lo:hi] - pos_true
        fwd, side = rel @ tangent, rel @ normal
        inside = (np.abs(fwd) <= footprint_m[0] / 2) & (np.abs(side) <= footprint_m[1] / 2) & ~buried[lo:hi]
        obs = None
        idx = lo + np.flatnonzero(inside)
        if len(idx) >= 2:
            pick = idx[np.linspace(0, len(idx) - 1, points_per_frame).round().astype(int)]
            pts = xy[pick] + err + rng.normal(0.0, detection_sigma_m, (len(pick), 2))
            if rot is not None:  # the camera sees through the biased heading (its scale is not the DVL's)
                rel = xy[pick] - pos_true
                pts += rel @ (rot / (1.0 + scale_error)).T - rel
            obs = CableObservation(
                t_s=nav.t_s,
                points_enu_m=pts,
                detection_cov_m2=np.repeat((detection_sigma_m**2 * np.eye(2))[None], len(pick), axis=0),
                nav_cov_m2=nav.position_cov_m2,
                direction_enu=tangent.copy(),
            )
        frames.append(StreamFrame(obs, nav, err))
    return frames


def truth_normal_at(route: Route, frame, along_m: np.ndarray) -> np.ndarray:
    """The true cable's normal coordinate at the mapper's stations (in `frame`, e.g. the prior's)."""
    tc = frame.to_cable(route.points_enu_m[:, :2])
    order = np.argsort(tc[:, 0])
    return np.interp(along_m, tc[order, 0], tc[order, 1])
