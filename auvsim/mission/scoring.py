"""Scoring a mission from ground truth: the exposed cable each frame's footprint and detection covered, and the results."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auvsim.geometry.intervals import intersect_intervals, total_length, union_intervals
from auvsim.metrics import (
    DETECTION_MATCH_TOLERANCE_M,
    coverage,
    distance_per_observed_m,
    efficiency_all_cable,
    first_detection_fraction,
    footprint_intervals,
    fraction_in_band,
    near_polyline_intervals,
    observation_efficiency,
)
from auvsim.types import Detection


class NavErrorTally:
    """Horizontal navigation error against truth, per frame: the dead-reckoned estimate and the mapper's.

    The mapper's is `CableMapper.vehicle_position_enu`: the estimate less the graph's estimated error (the
    navigation the cable corrects). The cable-normal component is the part a featureless cable observes.
    """

    def __init__(self) -> None:
        self.n = 0
        self.sum_sq_m2 = np.zeros(2)  # (dead reckoning, mapper)
        self.last_m = np.full((2, 2), np.nan)  # rows: dead reckoning, mapper; ENU error vectors

    def add(self, true_xy_enu_m: np.ndarray, nav_xy_enu_m: np.ndarray, mapper_xy_enu_m: np.ndarray) -> None:
        err = np.stack([nav_xy_enu_m - true_xy_enu_m, mapper_xy_enu_m - true_xy_enu_m])
        self.sum_sq_m2 += np.einsum("ij,ij->i", err, err)
        self.last_m = err
        self.n += 1

    def results(self, bearing_rad: float) -> dict[str, Any]:
        """End and RMS errors [m]; `bearing_rad`: the cable frame's along axis (for the normal component)."""
        if self.n == 0:
            return {}
        normal = np.array([-np.sin(bearing_rad), np.cos(bearing_rad)])
        end = np.linalg.norm(self.last_m, axis=1)
        rms = np.sqrt(self.sum_sq_m2 / self.n)
        end_normal = np.abs(self.last_m @ normal)
        return {
            "nav_error_end_m": float(end[0]),
            "nav_error_rms_m": float(rms[0]),
            "nav_error_normal_end_m": float(end_normal[0]),
            "nav_error_mapper_end_m": float(end[1]),
            "nav_error_mapper_rms_m": float(rms[1]),
            "nav_error_mapper_normal_end_m": float(end_normal[1]),
        }


class MissionScoring:
    """The truth-side half of `Mission` (a mixin): with the simulator and renderer, the only code that reads truth.

    Its methods use the mission's route, scene, vehicle and log (`self.route`, `self._cable_xy`, `self._exposed`, ...).
    """

    def _score(self, truth_pose: Any, returning: bool) -> np.ndarray:
        from auvsim.perception import footprint_quad

        quad = footprint_quad(truth_pose, self.intrinsics)
        (x0, y0), (x1, y1), (x2, y2), (x3, y3) = quad.tolist()
        cx, cy = 0.25 * (x0 + x1 + x2 + x3), 0.25 * (y0 + y1 + y2 + y3)
        # A box around the query ball below (1 mm wider than its float radius): no sample in it, no query.
        r = max(math.dist((cx, cy), p) for p in ((x0, y0), (x1, y1), (x2, y2), (x3, y3))) + self._spacing_m + 1e-3
        if not self._cable_cells.may_hold(cx - r, cy - r, cx + r, cy + r):
            return np.zeros((0, 2))
        centre = quad.mean(axis=0)
        radius = float(np.max(np.linalg.norm(quad - centre, axis=1))) + self._spacing_m
        idx = np.sort(np.asarray(self._cable_tree.query_ball_point(centre, radius), dtype=int))
        if len(idx) == 0:
            return np.zeros((0, 2))
        iv = footprint_intervals(self._arc_m[idx], self._cable_xy[idx], quad, self._spacing_m)
        seen = intersect_intervals(iv, self._exposed)
        if len(seen):
            (self.log.observed_return_m if returning else self.log.observed_m).append(seen)
        return seen

    def _score_detection(self, det: Detection, est_pose: Any, true_pose: Any, returning: bool) -> None:
        """The exposed cable a detection actually lay on (not the footprint): its points through the true pose."""
        if returning:
            return
        from auvsim.perception.projection import pixel_to_seafloor, seafloor_to_pixel

        pts = np.asarray(det.observation.points_enu_m, float)
        if len(pts) == 0:
            return
        # The detector placed its pixels on the seabed from the estimated pose; undo that and place them
        # from the true one, so navigation error does not count as a missed detection.
        uv = seafloor_to_pixel(pts, est_pose, self.intrinsics)
        true_pts = pixel_to_seafloor(uv, true_pose, self.intrinsics)[:, :2]
        centre = true_pts.mean(axis=0)
        radius = (
            float(np.max(np.linalg.norm(true_pts - centre, axis=1))) + DETECTION_MATCH_TOLERANCE_M + self._spacing_m
        )
        idx = np.sort(np.asarray(self._cable_tree.query_ball_point(centre, radius), dtype=int))
        if len(idx) == 0:
            return
        iv = near_polyline_intervals(
            self._arc_m[idx], self._cable_xy[idx], true_pts, DETECTION_MATCH_TOLERANCE_M, self._spacing_m
        )
        hit = intersect_intervals(iv, self._exposed)
        if len(hit):
            self.log.detected_m.append(hit)

    def _results(self, end_status: str, wall_s: float) -> dict[str, Any]:
        observed = union_intervals(np.vstack(self.log.observed_m)) if self.log.observed_m else np.zeros((0, 2))
        eff = observation_efficiency(observed, self._exposed, self.log.first_observation_m, self.route.length_m)
        traj = self.log.trajectory_columns("true_x_m", "true_y_m")
        distance = float(np.sum(np.linalg.norm(np.diff(traj, axis=0), axis=1))) if len(traj) > 1 else 0.0
        mission_time = float(self.log.trajectory[-1].t_s) if self.log.trajectory else 0.0
        res: dict[str, Any] = {
            "observation_efficiency": float(eff),
            "time_to_first_detection_s": self.log.first_observation_t_s,
            "distance_m": distance,
            "n_observations": self.log.n_detections,
            "n_true_detections": self.log.n_true_detections,
            "n_frames_cable_in_view": self.log.n_frames_cable_in_view,
            # In-the-loop detection quality: how often exposed cable in the footprint was detected.
            "detection_recall": (
                self.log.n_true_detections / self.log.n_frames_cable_in_view
                if self.log.n_frames_cable_in_view
                else None
            ),
            "detection_precision": (
                self.log.n_true_detections / self.log.n_detections if self.log.n_detections else None
            ),
            "mission_time_s": mission_time,
            "wall_time_s": float(wall_s),
            "real_time_factor": float(mission_time / wall_s) if wall_s > 0 else None,
            "end_status": end_status,
            "physics_warnings": int(sum(w.number for w in self.phys_data.warning)),
            "observed_length_m": float(np.sum(np.diff(observed, axis=1))) if len(observed) else 0.0,
            **self._extra_metrics(observed, distance),
            "route": self.route.name,
            "displacement": self.cfg.displacement.level,
            "trial": self.cfg.displacement.trial,
            "planner": self.cfg.planner.kind,
            "detector": self.cfg.detector.kind,
        }
        if self.cfg.planner.return_pass:
            both = self.log.observed_m + self.log.observed_return_m
            all_obs = union_intervals(np.vstack(both)) if both else np.zeros((0, 2))
            res["return_pass_efficiency"] = float(
                observation_efficiency(all_obs, self._exposed, self.log.first_observation_m, self.route.length_m)
            )
            res["return_pass_coverage_exposed"] = float(coverage(all_obs, self._exposed))
        self.observed_intervals_m = observed
        return res

    def _extra_metrics(self, observed: np.ndarray, distance_m: float) -> dict[str, Any]:
        """The metrics eq. (3) leaves out (definitions in auvsim/metrics.py), main pass only."""
        length = self.route.length_m
        detected = union_intervals(np.vstack(self.log.detected_m)) if self.log.detected_m else np.zeros((0, 2))
        # Bands in the prior's cable frame; the posterior's absolute sigma refers to its world (survey) mean.
        truth_an = self.prior.frame.to_cable(self._cable_xy)
        post = self.posterior
        mean_w = post.world_mean_m if post.world_mean_m is not None else post.normal_mean_m
        prior_post = self.mapper_prior_band()
        both = self.log.observed_m + self.log.observed_return_m
        observed_all = union_intervals(np.vstack(both)) if both else np.zeros((0, 2))
        return {
            "coverage_exposed": float(coverage(observed, self._exposed)),
            "first_detection_arc_m": self.log.first_observation_m,
            "first_detection_arc_frac": first_detection_fraction(self.log.first_observation_m, length),
            # The whole mission's travel per metre observed in it (both passes when there is a return pass).
            "distance_per_observed_m": distance_per_observed_m(distance_m, total_length(observed_all)),
            "truth_in_band_frac": fraction_in_band(truth_an, post.along_m, mean_w, post.normal_sigma_m, 3.0),
            "truth_in_relative_band_frac": self._truth_in_relative_band(truth_an),
            "truth_in_prior_band_frac": fraction_in_band(truth_an, *prior_post, 3.0),
            "detected_length_m": float(total_length(detected)),
            "detected_coverage_exposed": float(coverage(detected, self._exposed)),
            # Eq. (3) with the denominator read as all cable after the first find (metrics.efficiency_all_cable).
            "efficiency_all_cable_frac": float(efficiency_all_cable(observed, self.log.first_observation_m, length)),
            # Eq. (3) counted from the camera's own first find: equal to eq. (3) without a tracker; with one,
            # eq. (3) starts at the first find by either sensor (the paper: "after the AUV finds the cable").
            "efficiency_from_camera_find_frac": float(
                observation_efficiency(observed, self._exposed, self.log.first_camera_observation_m, length)
            ),
            "detected_efficiency": float(
                observation_efficiency(detected, self._exposed, self.log.first_observation_m, length)
            ),
            # Buried cable is where a camera-only map bridges; 0.5 m is a cable-repair grapnel's working tolerance.
            "buried_within_0p5m_frac": self._buried_within_frac(truth_an, mean_w, 0.5),
            # The same in the vehicle's navigation frame (where the autonomy would look for it now).
            "buried_within_0p5m_relative_frac": self._buried_within_frac(
                truth_an + self._nav_shift_an(), post.normal_mean_m, 0.5
            ),
            **self._tracker_metrics(),
            **self._nav_metrics(),
            "exposed_length_m": float(total_length(self._exposed)),
            "route_length_m": float(length),
            "prior_model": self.cfg.displacement.prior_model,
        }

    def _buried_within_frac(self, truth_an: np.ndarray, mean_m: np.ndarray, tol_m: float) -> float | None:
        """Fraction of the buried true cable (inside the map's along extent) whose posterior mean is within tol_m."""
        buried = self.route.is_buried(self._arc_m)
        a = self.posterior.along_m
        sel = buried & (truth_an[:, 0] >= a[0]) & (truth_an[:, 0] <= a[-1])
        if not sel.any():
            return None
        err = truth_an[sel, 1] - np.interp(truth_an[sel, 0], a, mean_m)
        return float(np.mean(np.abs(err) <= tol_m))

    def _tracker_metrics(self) -> dict[str, Any]:
        """Tracker records and the burial-depth map against the scene's true cover (with a tracker only)."""
        rig = self.tracker_rig
        if rig is None:
            return {}
        along, cover, _ = rig.burial.estimate()
        rms = None
        if len(along):
            prof = self.scene.profile
            mound = prof.mound_m if prof.mound_m is not None else 0.0
            true_cover = prof.surface_z_m + mound - prof.centre_enu_m[:, 2]
            truth_an = self.prior.frame.to_cable(prof.centre_enu_m[:, :2])
            order = np.argsort(truth_an[:, 0])
            true_at = np.interp(along, truth_an[order, 0], true_cover[order])
            rms = float(np.sqrt(np.mean((cover - true_at) ** 2)))
        return {
            "tracker_records": rig.log.n_records,
            "tracker_first_contact_arc_m": rig.log.first_contact_arc_m,
            "burial_cover_rms_m": rms,
            "burial_stations_mapped": len(along),
        }

    def _nav_metrics(self) -> dict[str, Any]:
        """Navigation error (NavErrorTally) and the true and estimated heading bias and DVL scale error."""
        tally = getattr(self, "nav_tally", None)
        if tally is None:
            return {}
        beta, sigma = self.mapper.nav_bias
        return {
            **tally.results(self.prior.frame.bearing_rad),
            "nav_heading_bias_rad": float(self.vehicle.sensors.heading_bias_rad),
            "nav_heading_bias_est_rad": float(beta[0]),
            "nav_heading_bias_sigma_rad": float(sigma[0]),
            "nav_dvl_scale_error": float(self.vehicle.sensors.scale_error),
            "nav_dvl_scale_error_est": float(beta[1]),
        }

    def _nav_shift_an(self) -> np.ndarray:
        """The navigation error now (estimate - truth) in the prior's cable frame."""
        nav, truth = self.vehicle.nav(), self.vehicle.truth()
        shift_enu = np.asarray(nav.position_enu_m[:2], float) - np.asarray(truth.position_enu_m[:2], float)
        b = self.prior.frame.bearing_rad
        return np.array(
            [shift_enu[0] * np.cos(b) + shift_enu[1] * np.sin(b), -shift_enu[0] * np.sin(b) + shift_enu[1] * np.cos(b)]
        )

    def _truth_in_relative_band(self, truth_an: np.ndarray) -> float:
        """The planner's hard bound at the end: the truth as the vehicle's navigation would find it."""
        post = self.posterior
        return fraction_in_band(
            truth_an + self._nav_shift_an(), post.along_m, post.normal_mean_m, post.relative_sigma_m, 3.0
        )

    def mapper_prior_band(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(along, normal mean, 1-sigma) of the prior map in its own cable frame, sorted along."""
        an = self.prior.frame.to_cable(self.prior.points_enu_m)
        order = np.argsort(an[:, 0])
        return an[order, 0], an[order, 1], np.asarray(self.prior.sigma_m, float)[order]
