"""GraphSLAM cable-route estimator on GTSAM ISAM2 with catenary-bounded, vehicle-relative uncertainty.

The graph (all variables `gtsam.Point2` in the PRIOR's cable frame, metres, (along, normal)):

- ``s0``: one survey offset shared by the whole prior map. Independent per-node priors would
  average a survey error that is in truth common to the route and make the marginals
  over-confident; a shared offset lets five observations on one side move the whole path
  (paper Fig. 3) while a local term still lets individual nodes shift.
- ``c_i``: the cable at along station ``a_i`` (node spacing, 1 m default). Its along coordinate is
  pinned to the station: correspondence is by the along coordinate of the cable frame (II-A),
  so a node only estimates the cable's lateral position there. Factors: ``c_i - s0 = prior_i``
  with the local (non-shared) part of the prior variance, and ``c_{i+1} - c_i = prior_{i+1} -
  prior_i`` whose lateral noise is the catenary envelope over one spacing (the cable's shape
  between consecutive nodes).
- ``v_k``: the vehicle's true horizontal position at the k-th observation frame, and ``d0``: the
  navigation drift rate (m per m travelled, prior sigma = drift fraction). The first pose has the
  navigation covariance as prior; consecutive ones are joined by odometry-like linear factors
  ``e_k - e_{k-1} = dD * d0 + w`` (``e = x_hat - v``; ``w`` the drift over that distance), so the
  absolute covariance grows with distance as dead reckoning reports it while frame-to-frame
  motion stays tight. Frames of one mission share their navigation error instead of each
  pretending to carry an independent one, which would average out a drift common to them.
  ``Posterior.normal_mean_m`` is the cable where the vehicle's navigation will find it (world
  estimate shifted by the estimated current navigation error); ``world_mean_m`` is the survey frame.
- observation factors ``c_i - v_k = r``: a detected point, relative to the vehicle estimate,
  moved along the local cable tangent to the station it corresponds to. A featureless cable
  tells nothing about where along itself a point is, so the noise is uninformative along the
  local tangent (only the cross-track component is observed; where the cable bends that
  component also involves the along axis). A point more than ``gate_sigma`` innovation sigmas off
  the current map is rejected; a Huber or Cauchy loss (width in innovation sigmas) bounds the
  pull of the rest. The survey-offset prior is Huber too (displaced priors are heavy-tailed).

ISAM2 receives only the new factors each update.

Uncertainty reported per node (closed form on top of the graph; why: ISAM2 gives one-variable
marginals for ~20 us each, but the bound the planner needs is the joint ``cov(c_i - v_now)``
for every node at every update, hundreds of joint marginals per second, which does not fit a
10 ms budget; the closed form below uses the graph's marginals only at the stations observed in
the update and is exact for its dominant terms):

- absolute 1-sigma: ``min(prior sigma, sqrt(var(s0) + local prior variance), min_j sqrt(sigma_j**2 +
  (E(|a_i - a_j|) / 3)**2))`` over observed stations ``j``, with ``sigma_j`` the graph marginal at
  ``j`` (which holds the vehicle's uncertainty at observation time through the pose chain) and
  ``E`` the catenary envelope (`catenary.py`). Growth away from observations follows the
  envelope and saturates at the prior. Cached ``sigma_j`` are refreshed when ``j`` is observed
  again; in a linear-Gaussian graph new factors only shrink marginals, so the cache errs wide.
- relative 1-sigma (the planner's bound, ``3 * relative_sigma``): the cable relative to the
  vehicle's CURRENT estimate. Near station ``j`` last observed at distance travelled ``D_j`` this is
  the detection error plus the navigation drift accumulated since then, ``max((f (D_now - D_j))**2,
  lambda_max(P_now - P_j))`` (``f`` = drift fraction, ``P`` the reported navigation covariance:
  whichever of a bias-like drift and the reported covariance growth is larger), not the
  absolute covariance since the dive began; away from it the catenary envelope grows it, and it
  is capped by the absolute sigma combined with the current navigation covariance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gtsam
import numpy as np

from auvsim.cable_frame import CableFrame
from auvsim.config import MapperConfig
from auvsim.errors import ConfigError
from auvsim.mapping.catenary import envelope_from_config
from auvsim.routes import PriorMap
from auvsim.types import CableObservation, NavEstimate, Posterior

_PIN_SIGMA_M = 1e-3  # along coordinate of a cable node: fixed to its station
_TANGENT_SIGMA_M = 100.0  # along the cable tangent a featureless detection carries no information
_MIN_VAR_M2 = 1e-8


def _sym(ch: str, i: int) -> int:
    return gtsam.symbol(ch, i)


def _lambda_max_2x2(m: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of symmetric (..., 2, 2) matrices."""
    a, b, d = m[..., 0, 0], 0.5 * (m[..., 0, 1] + m[..., 1, 0]), m[..., 1, 1]
    return 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b**2)


@dataclass
class UpdateInfo:
    """What one `update` did (decomposed timings for benchmarks and logs)."""

    new_frames: int
    new_factors: int
    rejected_points: int
    isam_s: float
    sigma_s: float
    total_s: float


class CableMapper:
    """Incremental GraphSLAM estimate of the cable's lateral position along the prior's cable frame."""

    def __init__(self, prior: PriorMap, cfg: MapperConfig | None = None):
        self.cfg = cfg or MapperConfig()
        self.prior = prior
        self.frame: CableFrame = prior.frame
        h = float(self.cfg.node_spacing_m)
        pc = self.frame.to_cable(prior.points_enu_m)
        order = np.argsort(pc[:, 0])
        a_sorted, n_sorted = pc[order, 0], pc[order, 1]
        extent = float(a_sorted[-1] - a_sorted[0])
        if extent < 2 * h:
            raise ConfigError(
                f"mapper.node_spacing_m = {h!r}: the prior spans {extent:.2f} m along; accepted: at most half of that"
            )
        n = int(np.floor(extent / h + 1e-9)) + 1
        self.h_m = h
        self.along_m = a_sorted[0] + h * np.arange(n)
        self.prior_normal_m = np.interp(self.along_m, a_sorted, n_sorted)
        self.prior_sigma_m = np.maximum(
            np.interp(self.along_m, a_sorted, np.asarray(prior.sigma_m, float)[order]), 1e-6
        )
        self.n_nodes = n

        # Catenary envelope as 1-sigma per whole number of spacings (stations lie on a grid).
        self._env_sigma_m = envelope_from_config(h * np.arange(n), self.cfg) / 3.0
        self._tan_psi = float(np.tan(np.radians(self.cfg.heading_error_deg)))

        sig_p = float(np.median(self.prior_sigma_m))
        self.shared_sigma_m = np.sqrt(self.cfg.shared_offset_frac) * sig_p
        self.local_var_m2 = np.maximum(self.prior_sigma_m**2 - self.shared_sigma_m**2, _MIN_VAR_M2)
        # Unary + chain precisions form a discrete Ornstein-Uhlenbeck prior on the local survey error
        # with correlation length `prior_correlation_m`: a shorter one would let hundreds of nodes
        # average their priors into a falsely certain map. The unary is chosen so the stationary
        # marginal variance 1 / sqrt(alpha**2 + 4 alpha beta) equals the local variance.
        local_sigma = float(np.sqrt(np.median(self.local_var_m2)))
        chain_sigma = max(local_sigma * np.sqrt(2.0 * h / self.cfg.prior_correlation_m), 1e-4)
        beta = 1.0 / chain_sigma**2
        alpha = -2.0 * beta + np.sqrt(4.0 * beta**2 + 1.0 / self.local_var_m2**2)
        unary_sigma = 1.0 / np.sqrt(np.maximum(alpha, 1e-30))

        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.cfg.relinearize_threshold)
        params.relinearizeSkip = 1
        self.isam = gtsam.ISAM2(params)
        self.all_factors = gtsam.NonlinearFactorGraph()  # kept for the batch comparison
        self._initial = gtsam.Values()

        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        s_key = _sym("s", 0)
        # Survey offsets are heavy-tailed (priors are displaced by up to 0.9 U, a 2.7-sigma event): a
        # Huber kernel at 1 sigma keeps a large offset from pulling accurate observations to the prior.
        s_noise = gtsam.noiseModel.Robust.Create(
            gtsam.noiseModel.mEstimator.Huber.Create(1.0),
            gtsam.noiseModel.Diagonal.Sigmas(np.array([_PIN_SIGMA_M, self.shared_sigma_m])),
        )
        graph.add(gtsam.PriorFactorPoint2(s_key, np.zeros(2), s_noise))
        values.insert(s_key, np.zeros(2))
        b_key = _sym("d", 0)  # navigation drift rate [m per m travelled], shared by the mission
        graph.add(
            gtsam.PriorFactorPoint2(
                b_key, np.zeros(2), gtsam.noiseModel.Isotropic.Sigma(2, max(self.cfg.nav_drift_frac, 1e-6))
            )
        )
        values.insert(b_key, np.zeros(2))
        pts = np.column_stack([self.along_m, self.prior_normal_m])
        for i in range(n):
            graph.add(
                gtsam.BetweenFactorPoint2(
                    s_key,
                    _sym("c", i),
                    pts[i],
                    gtsam.noiseModel.Diagonal.Sigmas(np.array([_PIN_SIGMA_M, unary_sigma[i]])),
                )
            )
            values.insert(_sym("c", i), pts[i])
            if i + 1 < n:
                graph.add(
                    gtsam.BetweenFactorPoint2(
                        _sym("c", i),
                        _sym("c", i + 1),
                        pts[i + 1] - pts[i],
                        gtsam.noiseModel.Diagonal.Sigmas(np.array([_PIN_SIGMA_M, chain_sigma])),
                    )
                )
        self._add(graph, values)
        self._pending: list[tuple[CableObservation, NavEstimate]] = []
        self.observations: list[CableObservation] = []
        self.n_poses = 0
        self._prev_pose: tuple[np.ndarray, float, np.ndarray] | None = None

        self.mean_m = self.prior_normal_m.copy()
        self._slope = np.gradient(self.mean_m, h)
        self.observed = np.zeros(n, bool)
        self._graph_sigma_m = self.prior_sigma_m.copy()  # graph marginal at observed stations
        self._last_dist_m = np.zeros(n)  # distance travelled at the latest observation of a station
        self._last_cov_m2 = np.zeros((n, 2, 2))  # navigation covariance then (ENU)
        self._last_det_var_m2 = np.zeros(n)  # lateral detection variance of that observation
        self._var_s_m2 = self.shared_sigma_m**2
        self._nav_err_last = np.zeros(2)  # estimated navigation error (x_hat - v) at the last frame, cable frame
        self._drift_rate = np.zeros(2)
        self._dist_last = 0.0
        self.last_info: UpdateInfo | None = None
        self._posterior = self._make_posterior(None, 0.0)

    # ----------------------------------------------------------------------------------------
    def _add(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> None:
        self.isam.update(graph, values)
        self.all_factors.push_back(graph)
        self._initial.insert(values)

    def _noise(self, cov: np.ndarray, width_gain: float = 1.0) -> gtsam.noiseModel.Base:
        base = gtsam.noiseModel.Gaussian.Covariance(cov)
        k = self.cfg.robust_k * width_gain
        if self.cfg.robust_loss == "huber":
            return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(k), base)
        if self.cfg.robust_loss == "cauchy":
            return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(k), base)
        return base

    def _drift_var_m2(self, dist_m: float | np.ndarray, cov_m2: np.ndarray, dist_now_m: float, cov_now_m2: np.ndarray):
        """Navigation drift variance accumulated between an earlier estimate and now (per axis)."""
        bias_like = (self.cfg.nav_drift_frac * np.maximum(dist_now_m - np.asarray(dist_m), 0.0)) ** 2
        grown = np.maximum(_lambda_max_2x2(cov_now_m2 - cov_m2), 0.0)
        return np.maximum(bias_like, grown)

    # ----------------------------------------------------------------------------------------
    def add_observation(self, obs: CableObservation, nav: NavEstimate) -> None:
        """Queue one observation frame; `nav` is the navigation estimate at the observation time."""
        self.observations.append(obs)
        if len(obs.points_enu_m):
            self._pending.append((obs, nav))

    def _frame_factors(
        self, obs: CableObservation, nav: NavEstimate, graph, values, dirty: set[int]
    ) -> tuple[int, int]:
        k = self.n_poses
        vk = _sym("v", k)
        x_c = self.frame.to_cable(np.asarray(nav.position_enu_m, float)[:2])
        cov_enu = np.asarray(obs.nav_cov_m2, float)
        dist = float(nav.distance_travelled_m)
        values.insert(vk, x_c)
        nf = 1
        if self._prev_pose is None:
            cov_c = self.frame.cov_to_cable(cov_enu) + _MIN_VAR_M2 * np.eye(2)
            graph.add(gtsam.PriorFactorPoint2(vk, x_c, gtsam.noiseModel.Gaussian.Covariance(cov_c)))
        else:
            x_prev, d_prev, _ = self._prev_pose
            # Dead-reckoning error e = x_hat - v grows like a heading/scale bias: e_k - e_{k-1} =
            # dD * b + w, with b the drift rate (prior sigma f per axis) and a white part w of the
            # same size per step. Linear in (v_{k-1}, v_k, b); a zero linearisation point keeps it exact.
            d_d = max(dist - d_prev, 0.0)
            sigma_w = np.sqrt((self.cfg.nav_drift_frac * d_d) ** 2 + _MIN_VAR_M2)
            eye = np.eye(2)
            jf = gtsam.JacobianFactor(
                _sym("v", k - 1),
                eye,
                vk,
                -eye,
                _sym("d", 0),
                -d_d * eye,
                -(x_c - x_prev),
                gtsam.noiseModel.Isotropic.Sigma(2, sigma_w),
            )
            lin = gtsam.Values()
            for key in (_sym("v", k - 1), vk, _sym("d", 0)):
                lin.insert(key, np.zeros(2))
            graph.add(gtsam.LinearContainerFactor(jf, lin))
        self._prev_pose = (x_c, dist, cov_enu)
        self.n_poses += 1

        pts_c = self.frame.to_cable(np.asarray(obs.points_enu_m, float))
        det = np.asarray(obs.detection_cov_m2, float).reshape(-1, 2, 2)
        det_c = self.frame.cov_to_cable(det)
        floor = self.cfg.detection_sigma_m**2
        rejected = 0
        for j, p in enumerate(pts_c):
            i = int(np.rint((p[0] - self.along_m[0]) / self.h_m))
            if i < 0 or i >= self.n_nodes:
                rejected += 1  # beyond the mapped stretch: no node corresponds
                continue
            s = float(self._slope[i])
            da = float(self.along_m[i] - p[0])
            tangent = np.array([1.0, s]) / np.hypot(1.0, s)
            normal = np.array([-tangent[1], tangent[0]])
            sd = det_c[j] if j < len(det_c) and np.trace(det_c[j]) > 0 else floor * np.eye(2)
            # Moving the point to its station along a tangent known to within psi adds lateral error.
            snap_var = (abs(da) * self._tan_psi / 3.0) ** 2
            perp_var = float(normal @ sd @ normal) + snap_var
            cov = sd + snap_var * np.outer(normal, normal) + _TANGENT_SIGMA_M**2 * np.outer(tangent, tangent)
            r = p + da * np.array([1.0, s]) - x_c
            # The kernel width counts sigmas of the innovation (map + detection), not of the detection
            # alone: ISAM2 weighs a new factor at the current estimate, and the first sighting of a
            # cable 70 m from its prior must count fully while a point far off a mapped cable must not.
            pred_var = float(self._posterior.relative_sigma_m[i]) ** 2
            innov = float(p[1] + da * s - self._posterior.normal_mean_m[i])
            if self.cfg.gate_sigma > 0 and innov**2 > self.cfg.gate_sigma**2 * (pred_var + perp_var):
                rejected += 1  # outside the gate of the current map: a false detection, not this cable
                continue
            gain = np.sqrt(1.0 + pred_var / max(perp_var, _MIN_VAR_M2))
            graph.add(gtsam.BetweenFactorPoint2(vk, _sym("c", i), r, self._noise(cov, gain)))
            nf += 1
            self.observed[i] = True
            self._last_dist_m[i] = dist
            self._last_cov_m2[i] = cov_enu
            self._last_det_var_m2[i] = perp_var * (1.0 + s * s)  # perpendicular -> normal-axis error
            dirty.add(i)
        return nf, rejected

    def update(self, nav: NavEstimate) -> Posterior:
        """Add the queued observations to ISAM2 (new factors only) and return the posterior.

        Args:
            nav: the current navigation estimate (for the vehicle-relative bound).
        """
        t0 = time.perf_counter()
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        dirty: set[int] = set()
        n_frames, n_factors, rejected = len(self._pending), 0, 0
        for obs, nav_k in self._pending:
            nf, rj = self._frame_factors(obs, nav_k, graph, values, dirty)
            n_factors += nf
            rejected += rj
        self._pending.clear()
        if n_frames:
            self._add(graph, values)
            est = self.isam.calculateEstimate()
            self.mean_m = gtsam.utilities.extractPoint2(est)[: self.n_nodes, 1]
            x_last, d_last, _ = self._prev_pose
            self._nav_err_last = x_last - est.atPoint2(_sym("v", self.n_poses - 1))
            self._drift_rate = np.asarray(est.atPoint2(_sym("d", 0)), float)
            self._dist_last = d_last
            self._slope = np.gradient(self.mean_m, self.h_m)
            for i in dirty:
                self._graph_sigma_m[i] = np.sqrt(self.isam.marginalCovariance(_sym("c", i))[1, 1])
            self._var_s_m2 = float(self.isam.marginalCovariance(_sym("s", 0))[1, 1])
        t1 = time.perf_counter()
        self._posterior = self._make_posterior(nav, float(nav.t_s))
        t2 = time.perf_counter()
        self.last_info = UpdateInfo(n_frames, n_factors, rejected, t1 - t0, t2 - t1, t2 - t0)
        return self._posterior

    def _make_posterior(self, nav: NavEstimate | None, t_s: float) -> Posterior:
        far = np.sqrt(self._var_s_m2 + self.local_var_m2)
        sigma = np.minimum(self.prior_sigma_m, far)
        idx = np.flatnonzero(self.observed)
        cov_now = np.asarray(nav.position_cov_m2, float) if nav is not None else np.zeros((2, 2))
        slope_gain = 1.0 + self._slope**2  # a vehicle error along the cable shifts a sloped cable laterally
        if len(idx):
            env2 = self._env_sigma_m[np.abs(np.arange(self.n_nodes)[:, None] - idx[None, :])] ** 2  # (N, M)
            sigma = np.minimum(sigma, np.sqrt(np.min(self._graph_sigma_m[idx] ** 2 + env2, axis=1)))
        rel = np.sqrt(sigma**2 + float(_lambda_max_2x2(cov_now)) * slope_gain)
        if len(idx) and nav is not None:
            drift = self._drift_var_m2(
                self._last_dist_m[idx], self._last_cov_m2[idx], nav.distance_travelled_m, cov_now
            )
            anchor = self._last_det_var_m2[idx] + drift * slope_gain[idx]
            rel = np.minimum(rel, np.sqrt(np.min(anchor + env2, axis=1)))
        # The vehicle will find the cable shifted by its current navigation error, extrapolated with
        # the estimated drift rate; a sloped cable also shifts laterally by an along error.
        nav_mean = self.mean_m.copy()
        if nav is not None and self.n_poses:
            e_now = self._nav_err_last + max(nav.distance_travelled_m - self._dist_last, 0.0) * self._drift_rate
            nav_mean += e_now[1] - self._slope * e_now[0]
        return Posterior(
            along_m=self.along_m.copy(),
            normal_mean_m=nav_mean,
            world_mean_m=self.mean_m.copy(),
            normal_sigma_m=sigma,
            relative_sigma_m=rel,
            t_s=t_s,
        )

    # ----------------------------------------------------------------------------------------
    def posterior(self) -> Posterior:
        """The last posterior (the prior before the first update)."""
        return self._posterior

    def posterior_enu(self) -> np.ndarray:
        """(N, 2) posterior mean path in ENU metres."""
        return self.frame.to_world(np.column_stack([self.along_m, self.mean_m]))

    def snapshot(self) -> dict:
        """JSON-able record of the last posterior."""
        p = self._posterior
        return {
            "t_s": float(p.t_s),
            "along_m": p.along_m.round(4).tolist(),
            "normal_mean_m": p.normal_mean_m.round(5).tolist(),
            "normal_sigma_m": p.normal_sigma_m.round(5).tolist(),
            "relative_sigma_m": p.relative_sigma_m.round(5).tolist(),
            "n_observations": len(self.observations),
            "n_poses": self.n_poses,
            "n_factors": int(self.all_factors.size()),
        }

    def batch_solve(self) -> tuple[np.ndarray, float]:
        """Re-solve the whole graph from scratch with Levenberg-Marquardt (the baseline ISAM2 saves).

        Returns:
            (normal mean per node [m], seconds taken).
        """
        t0 = time.perf_counter()
        lm = gtsam.LevenbergMarquardtOptimizer(self.all_factors, self._initial, gtsam.LevenbergMarquardtParams())
        est = lm.optimize()
        mean = gtsam.utilities.extractPoint2(est)[: self.n_nodes, 1]
        return mean, time.perf_counter() - t0
