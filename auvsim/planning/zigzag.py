"""Map-guided zig-zag search and cable tracking (paper section II-C), and our improved variant.

Both planners work in the prior's cable frame (along a, normal n) and see only estimates: the
navigation estimate, the prior map, the mapper's posterior and the detector's output. Each call
to `step` (once per camera frame) returns a line for the vehicle's LOS guidance to follow.

The paper planner by default is the paper as stated (Sec. II-C, Sec. III):
- search bearing `alpha = sign * delta_alpha + cable_bearing` (eqs. 1-2), the cable bearing
  taken from the posterior mean between the stations either side of the vehicle;
- `delta_alpha = min(max_angle * bound / scale, max_angle)`: linear in the local 3-sigma bound up
  to the 70 deg cap, no floor. The paper leaves the scale open; our reading (`full_angle_bound_m
  = 0`, auto) is the route's initial uncertainty U: the full angle where the map is as uncertain
  as the prior, proportionally less where observations have narrowed it;
- `sign` is negative when the vehicle is above the posterior mean (positive normal) and positive
  below it, so each leg runs to the opposite boundary; a leg ends when the vehicle crosses that
  boundary, comes within `leg_end_tolerance_m` of the leg's end point or passes it along;
- outside the bound (by more than `outside_margin_m`) the vehicle is guided back to the nearest
  prior cable point (Sec. III) along the prior ahead of it, and the zig-zag continues once inside;
- while detected, track: follow the detected line `track_lookahead_m` ahead in the positive along
  direction; after `track_hold_frames` frames without detection, search from the updated posterior.

Behaviours the paper does not state are switches of `PlannerConfig`, off for the paper planner
and on for the improved one (`config.KIND_DEFAULTS`): an angle floor (`min_search_angle_deg`),
leg steepening until a leg can reach the opposite boundary (`leg_steepening`), a cap on a leg's
reach (`leg_reach_factor`) and the return target (`return_target`). One is on for both:
searching back if the far end is reached before any detection (`reverse_search`), because
without it the paper's method never found the cable in 2 of 9 deep-route runs of the ablation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvsim.cable_frame import CableFrame
from auvsim.config import PlannerConfig
from auvsim.planning.cable_fit import CablePointMemory
from auvsim.routes import PriorMap
from auvsim.types import Detection, NavEstimate, Posterior

SEARCH, TRACK, RETURN, BACKTRACK, RETURN_PASS, DONE = "search", "track", "return", "backtrack", "return_pass", "done"


@dataclass(frozen=True)
class PlanCommand:
    """A line for the guidance to follow (ENU metres), the planner mode, and whether the mission ended."""

    start_xy_enu_m: np.ndarray
    end_xy_enu_m: np.ndarray
    mode: str
    done: bool = False
    end_status: str = ""
    info: dict = field(default_factory=dict)


class PosteriorView:
    """Interpolation helpers over a `Posterior` on its along-axis stations."""

    def __init__(self, post: Posterior) -> None:
        self.a = post.along_m
        self.n = post.normal_mean_m
        self.b = post.bound_3sigma_m
        # The full bound: the larger of the vehicle-relative and the absolute 3-sigma.
        self.b_full = np.maximum(self.b, 3.0 * post.normal_sigma_m)

    def full_bound(self, a: np.ndarray | float) -> np.ndarray | float:
        return np.interp(a, self.a, self.b_full)

    def mean(self, a: np.ndarray | float) -> np.ndarray | float:
        return np.interp(a, self.a, self.n)

    def bound(self, a: np.ndarray | float) -> np.ndarray | float:
        return np.interp(a, self.a, self.b)

    def chord_bearing(self, a: float, length_m: float) -> float:
        """Bearing of the mean's chord from `a` to `a + length_m` (negative length: behind)."""
        b = a + length_m
        lo, hi = (a, b) if b > a else (b, a)
        return float(np.arctan2(self.mean(hi) - self.mean(lo), hi - lo))

    def bearing(self, a: float) -> float:
        """Cable bearing in the cable frame between the stations either side of `a` (eq. 2)."""
        i = int(np.clip(np.searchsorted(self.a, a, side="right") - 1, 0, len(self.a) - 2))
        return float(np.arctan2(self.n[i + 1] - self.n[i], self.a[i + 1] - self.a[i]))


def full_angle_bound_m(cfg: PlannerConfig, initial_uncertainty_m: float) -> float:
    """The 3-sigma bound at which delta_alpha reaches the cap: the configured one, or auto (0) = frac x U."""
    if cfg.full_angle_bound_m > 0:
        return float(cfg.full_angle_bound_m)
    if not initial_uncertainty_m > 0:
        raise ValueError(f"initial uncertainty {initial_uncertainty_m!r} m: the auto angle scale needs U > 0")
    return float(cfg.full_angle_u_frac * initial_uncertainty_m)


def search_angle_rad(bound_m: float, cfg: PlannerConfig, scale_m: float) -> float:
    """delta_alpha: linear in the local 3-sigma bound (full angle at `scale_m`), clipped to [floor, cap]."""
    hi = np.radians(cfg.max_search_angle_deg)
    lo = np.radians(cfg.min_search_angle_deg)
    return float(np.clip(hi * bound_m / scale_m, lo, hi))


def search_bearing_rad(
    sign: float, bound_m: float, cable_bearing_rad: float, cfg: PlannerConfig, scale_m: float
) -> float:
    """Eqs. (1)-(2): alpha = sign * delta_alpha + cable bearing (cable frame)."""
    return sign * search_angle_rad(bound_m, cfg, scale_m) + cable_bearing_rad


def leg_end(
    start_an: np.ndarray,
    heading_rad: float,
    sign: float,
    centre: callable,
    half_width: callable,
    max_len_m: float = 400.0,
    step_m: float = 0.1,
) -> tuple[np.ndarray, bool]:
    """March along the ray until it crosses the boundary `centre(a) + sign * half_width(a)`.

    Returns the crossing point (or the ray's end) and whether the boundary was reached.
    """
    s = np.arange(step_m, max_len_m, step_m)
    a = start_an[0] + s * np.cos(heading_rad)
    n = start_an[1] + s * np.sin(heading_rad)
    beyond = sign * (n - (centre(a) + sign * half_width(a))) >= 0
    k = int(np.argmax(beyond)) if beyond.any() else len(s) - 1
    return np.array([a[k], n[k]]), bool(beyond.any())


def detected_line_cable(det: Detection, frame: CableFrame, fallback_bearing_rad: float) -> tuple[np.ndarray, float]:
    """A point on the detected cable and its bearing in the cable frame, oriented along +a."""
    pts = frame.to_cable(det.observation.points_enu_m)
    centre = pts.mean(axis=0)
    d = det.observation.direction_enu
    if d is not None:
        bearing = float(frame.heading_to_cable(np.arctan2(d[1], d[0])))
    elif len(pts) >= 2 and np.ptp(pts, axis=0).max() > 0.2:
        _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
        bearing = float(np.arctan2(vt[0][1], vt[0][0]))
    else:
        bearing = fallback_bearing_rad
    if np.cos(bearing) < 0:
        bearing = float(np.arctan2(-np.sin(bearing), -np.cos(bearing)))
    return centre, bearing


class PaperPlanner:
    """The paper's planner: zig-zag within the posterior 3-sigma bound, track while detected."""

    def __init__(self, cfg: PlannerConfig, prior: PriorMap, along_start_m: float, along_end_m: float) -> None:
        self.cfg = cfg
        self.frame = prior.frame
        self.along_end_m = along_end_m + cfg.end_margin_m
        self.along_start_m = along_start_m
        an = self.frame.to_cable(np.asarray(prior.points_enu_m, float)[:, :2])
        self.prior_an = an[np.argsort(an[:, 0])]  # the prior map in the cable frame, by along
        self.scale_m = full_angle_bound_m(cfg, float(prior.initial_uncertainty_m))
        self.mode = SEARCH
        self.sign = 0.0
        self.leg: tuple[np.ndarray, np.ndarray] | None = None  # (start_an, end_an)
        self.lost_frames = 0
        self.track_line: tuple[np.ndarray, np.ndarray] | None = None
        self.returning_pass = False
        self.direction = 1.0  # +1 towards the far end; -1 back (cable never found, or the return pass)
        self.ever_detected = False
        self.rp_tracking = False

    # --- helpers in the cable frame -------------------------------------------------------
    def _cmd(self, start_an: np.ndarray, end_an: np.ndarray, mode: str, **info) -> PlanCommand:
        w = self.frame.to_world(np.vstack([start_an, end_an]))
        return PlanCommand(w[0], w[1], mode, info=info)

    def _centre_and_width(self, view: PosteriorView, nav_an: np.ndarray):
        return view.mean, view.bound

    def _search_bearing(self, view: PosteriorView, a_v: float) -> float:
        """Eq. (2): the bearing between the stations either side of the vehicle."""
        return view.bearing(a_v)

    def _cable_line(self, det: Detection, fallback_bearing_rad: float) -> tuple[np.ndarray, float]:
        """A point on the detected cable and its bearing (cable frame): the detection's own line."""
        return detected_line_cable(det, self.frame, fallback_bearing_rad)

    def _track_target(self, det: Detection, view: PosteriorView, nav_an: np.ndarray, direction: float) -> PlanCommand:
        point, bearing = self._cable_line(det, view.bearing(nav_an[0]))
        if direction < 0:
            bearing = float(np.arctan2(-np.sin(bearing), -np.cos(bearing)))
        u = np.array([np.cos(bearing), np.sin(bearing)])
        # Start the line level with the vehicle so LOS pulls it onto the cable, not back along it.
        start = point + u * float(np.dot(nav_an - point, u))
        end = start + u * self.cfg.track_lookahead_m
        self.track_line = (start, end)
        return self._cmd(start, end, BACKTRACK if direction < 0 else TRACK, bearing_rad=bearing)

    def _search(self, view: PosteriorView, nav_an: np.ndarray) -> PlanCommand:
        direction = self.direction
        centre, width = self._centre_and_width(view, nav_an)
        a_v, n_v = nav_an
        c, b = float(centre(a_v)), float(width(a_v))
        if abs(n_v - c) > b + self.cfg.outside_margin_m:
            self.leg = None
            return self._return(view, centre, nav_an, direction)
        if self.leg is not None:
            start, end = self.leg
            leg_sign = self.sign
            boundary = float(centre(a_v)) + leg_sign * float(width(a_v))
            crossed = leg_sign * (n_v - boundary) >= 0
            passed = direction * (a_v - end[0]) >= 0
            if not (crossed or passed or np.linalg.norm(nav_an - end) < self.cfg.leg_end_tolerance_m):
                return self._cmd(start, end, SEARCH, sign=leg_sign)
        self.sign = -1.0 if n_v > c else 1.0
        bearing = self._search_bearing(view, a_v)
        if direction < 0:
            bearing = float(np.arctan2(-np.sin(bearing), -np.cos(bearing)))
        # Moving in -along mirrors the geometry: the same sign must still head to the other side.
        heading = search_bearing_rad(self.sign * direction, b, bearing, self.cfg, self.scale_m)
        cap = np.radians(self.cfg.max_search_angle_deg)
        end, reached = leg_end(nav_an, heading, self.sign, centre, width, self._max_leg_m(a_v, b, heading))
        if self.cfg.leg_steepening:
            # Every leg must reach the opposite boundary: where the bound widens ahead (catenary growth)
            # as fast as a shallow leg closes on it, steepen the leg in steps up to the cap.
            delta = abs(heading - bearing)
            while not reached and delta < cap:
                delta = min(delta + np.radians(self.cfg.angle_step_deg), cap)
                heading = bearing + self.sign * direction * delta
                end, reached = leg_end(nav_an, heading, self.sign, centre, width, self._max_leg_m(a_v, b, heading))
        self.leg = (nav_an.copy(), end)
        return self._cmd(nav_an, end, SEARCH, sign=self.sign, heading_rad=heading)

    def _max_leg_m(self, a_v: float, bound_m: float, heading_rad: float) -> float:
        """How far a leg may run before it ends without meeting the boundary."""
        if self.cfg.leg_reach_factor > 0:
            # A leg that meets the boundary only far beyond a cap-angle crossing of the band is no leg.
            return self.cfg.leg_reach_factor * (2.0 * bound_m + 1.0) / np.sin(np.radians(self.cfg.max_search_angle_deg))
        # Off: until it passes the far end of the route (or the start, searching back).
        left = self.along_end_m - a_v if self.direction > 0 else a_v - (self.along_start_m - self.cfg.end_margin_m)
        return float(max(left, 0.0) / max(abs(np.cos(heading_rad)), 0.05) + 1.0)

    def _return(self, view: PosteriorView, centre: callable, nav_an: np.ndarray, direction: float) -> PlanCommand:
        """Outside the bound: the line back that `return_target` names."""
        target = self.cfg.return_target
        if target == "posterior_ahead":
            ahead = view.a >= nav_an[0] if direction > 0 else view.a <= nav_an[0]
            cand_a = view.a[ahead] if ahead.any() else view.a
            cand = np.column_stack([cand_a, centre(cand_a)])
            point = cand[int(np.argmin(np.linalg.norm(cand - nav_an, axis=1)))]
            return self._cmd(nav_an, point, RETURN, target=target)
        if target == "nearest_prior":
            curve = self.prior_an
        else:
            curve = np.column_stack([view.a, centre(view.a)])
        i = int(np.argmin(np.linalg.norm(curve - nav_an, axis=1)))
        # Guided onto the curve at its nearest point and on along it in the search direction, so that a
        # vehicle already on a curve that lies outside the bound keeps moving instead of holding a point.
        a_ahead = curve[i, 0] + direction * self.cfg.track_lookahead_m
        ahead = np.array([a_ahead, float(np.interp(a_ahead, curve[:, 0], curve[:, 1]))])
        return self._cmd(curve[i], ahead, RETURN, target=target)

    # --- the state machine ------------------------------------------------------------------
    def step(self, nav: NavEstimate, posterior: Posterior, detection: Detection | None) -> PlanCommand:
        view = PosteriorView(posterior)
        nav_an = self.frame.to_cable(nav.position_enu_m[:2])
        if self.returning_pass:
            return self._return_pass(view, nav_an, detection)
        if detection is not None and not self.ever_detected:
            self.ever_detected = True
            self.direction = 1.0  # found: the rest of the cable lies ahead in +along
            self.leg = None
        if not self.ever_detected and self.cfg.reverse_search:
            # Not found by the far end (the first half-leg covers only half the band): search back.
            if self.direction > 0 and nav_an[0] >= self.along_end_m:
                self.direction, self.leg = -1.0, None
            elif self.direction < 0 and nav_an[0] <= self.along_start_m - self.cfg.end_margin_m:
                return self._done(nav_an, "cable_not_found")
            if self.direction < 0:
                self.mode = SEARCH
                return self._search(view, nav_an)
        if nav_an[0] >= self.along_end_m:
            if not self.ever_detected:
                return self._done(nav_an, "cable_not_found")
            if self.cfg.return_pass:
                self.returning_pass = True
                self.mode = RETURN_PASS
                self.leg = None
                return self._return_pass(view, nav_an, detection)
            return self._done(nav_an, "reached_end")
        return self._forward(view, nav_an, detection)

    def _done(self, nav_an: np.ndarray, status: str) -> PlanCommand:
        self.mode = DONE
        cmd = self._cmd(nav_an, nav_an + [1.0, 0.0], DONE)
        return PlanCommand(cmd.start_xy_enu_m, cmd.end_xy_enu_m, DONE, True, status)

    def _forward(self, view: PosteriorView, nav_an: np.ndarray, det: Detection | None) -> PlanCommand:
        if det is not None:
            self.mode, self.lost_frames, self.leg = TRACK, 0, None
            return self._track_target(det, view, nav_an, +1.0)
        if self.mode == TRACK:
            self.lost_frames += 1
            if self.lost_frames <= self.cfg.track_hold_frames and self.track_line is not None:
                return self._cmd(*self.track_line, TRACK, holding=True)
            self.mode = SEARCH
            self.leg = None
        self.mode = SEARCH
        return self._search(view, nav_an)

    def _return_pass(self, view: PosteriorView, nav_an: np.ndarray, det: Detection | None) -> PlanCommand:
        """Future work of the paper: come back in reverse, tracking where the cable is seen and
        zig-zagging within the posterior bound (narrow where the cable was seen) where it is not."""
        self.direction = -1.0
        if nav_an[0] <= self.along_start_m - self.cfg.end_margin_m:
            return self._done(nav_an, "reached_end_after_return_pass")
        if det is not None:
            self.lost_frames, self.leg, self.rp_tracking = 0, None, True
            cmd = self._track_target(det, view, nav_an, -1.0)
            return PlanCommand(cmd.start_xy_enu_m, cmd.end_xy_enu_m, RETURN_PASS, info=cmd.info)
        if self.rp_tracking:
            self.lost_frames += 1
            if self.lost_frames <= self.cfg.track_hold_frames and self.track_line is not None:
                cmd = self._cmd(*self.track_line, RETURN_PASS, holding=True)
                return cmd
            self.rp_tracking = False
        cmd = PaperPlanner._search(self, view, nav_an)
        return PlanCommand(cmd.start_xy_enu_m, cmd.end_xy_enu_m, RETURN_PASS, info=cmd.info)


class ImprovedPlanner(PaperPlanner):
    """Our planner: the paper's, plus
    - through a gap, a weave centred on the frontier's slope faded into the posterior mean over
      `extrapolate_m`, `weave_sigma_factor` vehicle-relative sigmas wide (the catenary envelope plus
      the drift since the observation); no weave at all where the footprint already spans the band;
    - legs aimed by the posterior mean's chord over the leg, not its tangent at one meander;
    - after re-finding the cable more than `backtrack_min_gap_m` past the observed frontier, a turn
      back to track it backwards until it is buried, then forward again;
    - after `widen_after_m` without a detection, the full bound (absolute 3-sigma, up to the
      prior's) so that a cable that left the envelope is still found;
    - after the first detection (`backtrack_to_start`), back to the route start, tracking the cable
      where it is seen and zig-zagging within the posterior bound where it is not, then forward:
      the cable before a late first find is part of the inspection too;
    - on a cable-tracker record (one point, no line; mode `tracker`), the point and bearing of a curve
      fitted through the latest `tracker_fit_m` of cable points from either sensor, not the map's
      bearing: through a buried bend that bearing lags the cable, and tracking the record's point on it
      left the vehicle lookahead x tan(error) = 1-2 m off the cable, outside the camera's swath, where
      the cable emerged (path 1 High: 4.6-8.1 m of exposed cable missed per re-find);
    - with a tracker, the trip back to the start is also triggered by the camera's first find when the
      tracker's first contact came too near the start to trigger it: the vehicle was still converging
      from the side there, and the camera had not seen the cable eq. 3 counts from that contact.
    """

    def __init__(self, cfg: PlannerConfig, prior: PriorMap, along_start_m: float, along_end_m: float) -> None:
        super().__init__(cfg, prior, along_start_m, along_end_m)
        self.frontier_an: np.ndarray | None = None  # last detected point (cable frame) before the gap
        self.frontier_bearing = 0.0
        self.backtrack_to_m: float | None = None
        self.refind_a_m: float | None = None
        self.widened = False
        self.footprint_half_width_m = 0.8
        self.to_start = False  # going back to the start after the first detection
        self.trip_started = False  # that trip back has begun (once a mission)
        self.camera_found = False  # a camera (not tracker) detection has come
        # The latest cable points of either sensor: a tracker record is one point, so its line's bearing is
        # fitted through them instead of taken from the map (whose bearing lags a buried bend).
        self.cable_memory = CablePointMemory(cfg.tracker_fit_m) if cfg.tracker_fit_m > 0 else None

    def _cable_line(self, det: Detection, fallback_bearing_rad: float) -> tuple[np.ndarray, float]:
        """The camera's line as detected; a tracker record's point and bearing from the fitted recent cable."""
        if det.observation.source == "tracker" and self.cable_memory is not None:
            fitted = self.cable_memory.fit()
            if fitted is not None:
                return fitted
        return detected_line_cable(det, self.frame, fallback_bearing_rad)

    def _centre_and_width(self, view: PosteriorView, nav_an: np.ndarray):
        if self.widened:
            return view.mean, view.full_bound
        if self.frontier_an is None or self.direction < 0:
            return view.mean, view.bound
        fa, fn = self.frontier_an
        slope = np.tan(self.frontier_bearing)
        span = self.cfg.extrapolate_m

        def centre(a):
            # The frontier's slope, faded into the posterior mean over `extrapolate_m`: the slope
            # carries through short gaps, the mean (prior shape + observations) beyond them.
            a = np.asarray(a, float)
            d = np.clip(a - fa, 0.0, None)
            m, b = view.mean(a), view.bound(a)
            ext = np.clip(fn + slope * d, m - b, m + b)
            w = np.clip(1.0 - d / span, 0.0, 1.0) if span > 0 else 0.0
            # Behind the frontier (after a backtrack) the cable is mapped: the posterior mean.
            return m + np.where(a < fa, 0.0, w) * (ext - m)

        def width(a):
            rel = view.bound(a) / 3.0 * self.cfg.weave_sigma_factor
            return np.maximum(rel, 0.5 * self.footprint_half_width_m)

        return centre, width

    def _search_bearing(self, view: PosteriorView, a_v: float) -> float:
        # A leg runs tens of metres where the band is wide: aim by the mean's chord over the leg,
        # not the local tangent at one meander (which can turn a 70 deg leg into a 30 deg one).
        b = float(view.bound(a_v))
        chord = max(self.cfg.bearing_chord_m, 2.0 * b / np.tan(np.radians(self.cfg.max_search_angle_deg)))
        return view.chord_bearing(a_v, self.direction * chord)

    def _search(self, view: PosteriorView, nav_an: np.ndarray) -> PlanCommand:
        if self.direction < 0:
            return super()._search(view, nav_an)  # searching back: the plain posterior bound
        if (
            not self.widened
            and self.frontier_an is not None
            and nav_an[0] - self.frontier_an[0] > self.cfg.widen_after_m
        ):
            self.widened, self.leg = True, None
        centre, width = self._centre_and_width(view, nav_an)
        if not self.widened and float(width(nav_an[0])) <= self.footprint_half_width_m:
            # The footprint already covers the band: follow the centre line, no weave.
            a = nav_an[0]
            end = np.array([a + self.cfg.track_lookahead_m, float(centre(a + self.cfg.track_lookahead_m))])
            self.leg = None
            return self._cmd(np.array([a, float(centre(a))]), end, SEARCH, weave=False)
        return super()._search(view, nav_an)

    def step(self, nav: NavEstimate, posterior: Posterior, detection: Detection | None) -> PlanCommand:
        if detection is not None and self.cable_memory is not None:
            self.cable_memory.add(self.frame.to_cable(np.asarray(detection.observation.points_enu_m, float)))
        camera = detection is not None and detection.observation.source != "tracker"
        first_camera, self.camera_found = camera and not self.camera_found, self.camera_found or camera
        # The trip back is for the camera: a tracker contact too near the start to trigger it (the vehicle
        # still converging onto the cable from the side) leaves the camera's first find to trigger it
        # wherever it lies ahead of the trip's turning point: eq. 3 already counts from that contact.
        first = not self.ever_detected or first_camera
        if self.cfg.backtrack_to_start and detection is not None and first and not self.trip_started:
            point, _ = detected_line_cable(detection, self.frame, 0.0)
            if not self.ever_detected:
                trip = point[0] - self.along_start_m > self.cfg.backtrack_min_gap_m
            else:  # the camera's first find after a tracker contact: back to where the trip turns
                trip = point[0] > self.along_start_m - self.cfg.end_margin_m
            if trip:
                self.to_start, self.ever_detected, self.leg, self.trip_started = True, True, None, True
        if self.to_start:
            return self._back_to_start(PosteriorView(posterior), self.frame.to_cable(nav.position_enu_m[:2]), detection)
        return super().step(nav, posterior, detection)

    def _back_to_start(self, view: PosteriorView, nav_an: np.ndarray, det: Detection | None) -> PlanCommand:
        """Track back where the cable is seen, search back within the posterior bound where it is not."""
        if nav_an[0] <= self.along_start_m - self.cfg.end_margin_m:
            self.to_start, self.direction, self.leg, self.lost_frames = False, 1.0, None, self.cfg.track_hold_frames
            self.mode = SEARCH
            return self._forward(view, nav_an, det)
        self.direction = -1.0
        if det is not None:
            point, bearing = self._cable_line(det, view.bearing(nav_an[0]))
            if self.frontier_an is None or point[0] >= self.frontier_an[0]:
                self.frontier_an, self.frontier_bearing = point, bearing
            self.mode, self.lost_frames, self.leg = BACKTRACK, 0, None
            return self._track_target(det, view, nav_an, -1.0)
        if self.mode == BACKTRACK:
            self.lost_frames += 1
            if self.lost_frames <= self.cfg.track_hold_frames and self.track_line is not None:
                return self._cmd(*self.track_line, BACKTRACK, holding=True)
        self.mode = SEARCH
        return self._search(view, nav_an)

    def _forward(self, view: PosteriorView, nav_an: np.ndarray, det: Detection | None) -> PlanCommand:
        if self.mode == BACKTRACK:
            if det is not None and self.backtrack_to_m is not None and nav_an[0] > self.backtrack_to_m:
                self.lost_frames = 0
                return self._track_target(det, view, nav_an, -1.0)
            self.lost_frames += 1
            if det is None and self.lost_frames <= self.cfg.track_hold_frames and self.track_line is not None:
                return self._cmd(*self.track_line, BACKTRACK, holding=True)
            # Backtrack over: head forward again along the (now well-known) cable.
            self.mode, self.backtrack_to_m, self.leg = TRACK, None, None
            self.lost_frames = self.cfg.track_hold_frames  # hand straight to search if nothing seen
            a = nav_an[0]
            end = np.array([a + self.cfg.track_lookahead_m, float(view.mean(a + self.cfg.track_lookahead_m))])
            self.track_line = (np.array([a, float(view.mean(a))]), end)
            return self._cmd(*self.track_line, TRACK, resumed=True)
        if det is not None:
            point, bearing = self._cable_line(det, view.bearing(nav_an[0]))
            gap = None if self.frontier_an is None else point[0] - self.frontier_an[0]
            if self.mode != TRACK and gap is not None and gap > self.cfg.backtrack_min_gap_m:
                # Re-found ahead of the frontier: the stretch since the cable emerged is unseen.
                self.mode, self.lost_frames, self.leg = BACKTRACK, 0, None
                self.backtrack_to_m = float(self.frontier_an[0])
                self.refind_a_m = float(point[0])
                self.frontier_an, self.frontier_bearing = point, bearing
                self.widened = False
                return self._track_target(det, view, nav_an, -1.0)
            if self.frontier_an is None or point[0] >= self.frontier_an[0]:
                self.frontier_an, self.frontier_bearing = point, bearing
            self.widened = False
        return super()._forward(view, nav_an, det)


def make_planner(cfg: PlannerConfig, prior: PriorMap, along_start_m: float, along_end_m: float) -> PaperPlanner:
    """The planner chosen by `cfg.kind` ('paper' or 'improved') over the prior map and its along extent."""
    cls = ImprovedPlanner if cfg.kind == "improved" else PaperPlanner
    return cls(cfg, prior, along_start_m=along_start_m, along_end_m=along_end_m)
