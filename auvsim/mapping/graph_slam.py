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
- ``v_k``: the vehicle's true horizontal position at the start of the k-th pose interval, and
  ``d0``: the navigation drift rate (m per m travelled, prior sigma = drift fraction). A new pose
  is opened when an observation frame comes ``pose_spacing_m`` of travel after the current pose;
  frames in between share it, their relative measurement widened by the drift over the distance
  since the pose (a few mm per metre: negligible against the detection error, and it keeps the
  graph to one pose per metre instead of one per frame). The first pose has the navigation
  covariance as prior; consecutive ones are joined by odometry-like linear factors
  ``e_k - e_{k-1} = dD * d0 + w`` (``e = x_hat - v``; ``w`` the drift over that distance), so the
  absolute covariance grows with distance as dead reckoning reports it while pose-to-pose
  motion stays tight. Frames of one mission share their navigation error instead of each
  pretending to carry an independent one, which would average out a drift common to them.
  ``Posterior.normal_mean_m`` is the cable where the vehicle's navigation will find it (world
  estimate shifted by the estimated current navigation error); ``world_mean_m`` is the survey frame.
- ``u0`` (with ``nav_bias_states``, off by default): the vehicle's constant heading bias [rad] and DVL scale
  error, prior sigmas from the drift split (``nav_heading_share``). The pose chain starts at the earliest
  navigation estimate seen (the anchor, with its covariance as prior) and joins consecutive poses by
  ``e_k - e_{k-1} = A(dx_hat) u0 + w`` (`nav_bias.py`: a constant bias rotates and scales the dead-reckoned
  track about the start) with a random-walk white part ``f sqrt(dD)``; the drift rate ``d0`` then stays at
  its prior. The current error is carried forward by ``A(x_hat_now - x_hat_last) u0``
  (`vehicle_position_enu`, and the vehicle-relative mean). The camera's relative vector also turns by the
  bias (a few mm over a 1.7 m footprint at 3.5 mrad): left out. The bias is observable only against an
  absolute reference at different places (the prior's shape): revisiting a place returns the same error.
- observation factors ``c_i - v_k = r``: a detected point, relative to the pose's navigation
  estimate, moved along the local cable tangent to the station it corresponds to. A featureless
  cable tells nothing about where along itself a point is, so the noise is uninformative along
  the local tangent (only the cross-track component is observed; where the cable bends that
  component also involves the along axis). A point more than ``gate_sigma`` innovation sigmas off
  the current map is rejected.

Robust loss and linearity: every factor above is linear in its variables, so the only thing
relinearisation would do is re-evaluate robust weights; it is what made ISAM2 re-eliminate the
whole graph (every variable moves by more than any threshold when the shared offset is learnt).
Instead the robust loss is applied when a point enters the graph, as one iteratively-reweighted
least-squares step at the current estimate: the Huber (or Cauchy) weight of the point's
innovation in innovation sigmas (map + detection, so the first sighting of a cable 70 m from its
prior counts fully while a point far off a mapped cable does not) scales its information. ISAM2
then solves a linear-Gaussian graph exactly with relinearisation off and receives only the new
factors each update; the batch re-solve of the same graph gives the same answer.

Uncertainty reported per node (closed form on top of the graph; why: ISAM2 gives one-variable
marginals for ~20 us each, but the bound the planner needs is the joint ``cov(c_i - v_now)``
for every node at every update, hundreds of joint marginals per second, which does not fit a
10 ms budget; the closed form below uses the graph's marginals only at the stations observed in
the update and is exact for its dominant terms):

- absolute 1-sigma: ``min(prior sigma, sqrt(var(s0) + local prior variance), min_j sqrt(sigma_j**2 +
  (E(|a_i - a_j|) / 3)**2))`` over observed stations ``j``, with ``sigma_j`` the graph marginal at
  ``j`` (which holds the vehicle's uncertainty at observation time through the pose chain) and
  ``E`` the catenary envelope (`catenary.py`). Growth away from observations follows the
  envelope and saturates at the prior. The envelope's heading term is the configured angle or,
  with ``heading_from_data``, three times the RMS slope of the posterior's departure from the
  prior over consecutive observed stations where that is larger (a deep-water prior displaced by
  70 m is also shifted metres along a meandering cable, so its direction disagrees by 20-40 deg). Cached ``sigma_j`` are refreshed when ``j`` is observed
  again; in a linear-Gaussian graph new factors only shrink marginals, so the cache errs wide.
  ``sigma_j`` is floored at the combination of the reported navigation variance at the
  observation (normal-axis, with the slope coupling) and the prior variance: below it the graph
  would be claiming absolute knowledge drawn only from matching the observed meander to the
  prior's shape, whose along registration is off by metres on a displaced deep-water prior.
  It changes only when observations enter the graph and is cached between updates.
- relative 1-sigma (the planner's bound, ``3 * relative_sigma``): the cable relative to the
  vehicle's CURRENT estimate. Near station ``j`` last observed at distance travelled ``D_j`` this is
  the detection error plus the navigation drift accumulated since then, ``max((f (D_now - D_j))**2,
  lambda_max(P_now - P_j))`` (``f`` = drift fraction, ``P`` the reported navigation covariance:
  whichever of a bias-like drift and the reported covariance growth is larger), not the
  absolute covariance since the dive began; away from it the catenary envelope grows it, and it
  is capped by the absolute sigma combined with the current navigation covariance. An update with
  no new observation skips ISAM2 and recomputes only this bound (one vectorised pass).

Switches (`MapperConfig`; off by default, as the paper states its graph, on for the improved
planner via `config.KIND_DEFAULTS`): ``shared_offset_frac`` (the shared survey offset ``s0``; 0 =
none), ``correlated_prior`` (the Ornstein-Uhlenbeck local prior; off: independent node priors
joined by catenary edges over one spacing), ``drift_rate_variable`` (``d0`` in the pose chain;
off: poses joined by white drift only), ``vehicle_relative_map`` (off: the posterior is the map's
own mean and absolute 3-sigma bound, the relative bound above is not used), ``gate_sigma`` (0 =
no gate) and ``heading_from_data``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gtsam
import numpy as np
from numba import njit

from auvsim.cable_frame import CableFrame
from auvsim.config import MapperConfig
from auvsim.errors import ConfigError
from auvsim.mapping.catenary import envelope_from_config
from auvsim.mapping.envelope_min import dense_min, lower_envelope_min
from auvsim.mapping.nav_bias import bias_jacobian, bias_prior_sigmas, extrapolate_error, white_sigma_m
from auvsim.routes import PriorMap
from auvsim.types import CableObservation, NavEstimate, Posterior

_PIN_SIGMA_M = 1e-3  # along coordinate of a cable node: fixed to its station
_TANGENT_SIGMA_M = 100.0  # along the cable tangent a featureless detection carries no information
_MIN_VAR_M2 = 1e-8
_MIN_WEIGHT = 1e-6
_QR = type(gtsam.ISAM2Params().factorization).QR  # the enum is not exported under a name of its own
_BUILD_CHUNK_NODES = 2000  # prior nodes per ISAM2 update while the graph is built
_CHAIN_AHEAD_NODES = 200  # prior nodes built beyond the furthest observed station


@njit(cache=True)
def _tail_messages(unary_var: np.ndarray, chain_var: float) -> tuple[np.ndarray, np.ndarray]:
    """What a prior-only chain tail tells its attachment node, per station (one axis of the local error u).

    Local errors ``u_i = c_i - s0 - prior_i`` have unary variances `unary_var` and are joined by
    ``u_{i+1} - u_i ~ N(0, chain_var)``. Eliminating the nodes after ``m`` leaves a zero-mean Gaussian
    on ``u_m`` of precision ``msg[m]`` (``msg[-1] = 0``), and with no data there the tail's conditional
    mean is ``E[u_i | u_{i-1}] = gain[i] u_{i-1}``.
    """
    n = len(unary_var)
    beta = 1.0 / chain_var
    lam = np.empty(n)  # precision of u_i from its own unary and everything after it
    msg = np.zeros(n)
    gain = np.zeros(n)
    lam[n - 1] = 1.0 / unary_var[n - 1]
    for i in range(n - 2, -1, -1):
        msg[i] = beta * lam[i + 1] / (beta + lam[i + 1])
        lam[i] = 1.0 / unary_var[i] + msg[i]
    for i in range(1, n):
        gain[i] = beta / (beta + lam[i])
    return msg, gain


def _sym(ch: str, i: int) -> int:
    return gtsam.symbol(ch, i)


def _lambda_max_2x2(m: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of symmetric (..., 2, 2) matrices."""
    a, b, d = m[..., 0, 0], 0.5 * (m[..., 0, 1] + m[..., 1, 0]), m[..., 1, 1]
    return 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b**2)


def _dense_capped(g: np.ndarray, idx: np.ndarray, c: np.ndarray, n: int, cap_max: float) -> np.ndarray:
    return dense_min(g, idx, c, n)


def _prior_error_split(
    prior: PriorMap, cfg: MapperConfig, prior_sigma_m: np.ndarray, along_m: np.ndarray
) -> tuple[float, np.ndarray, float]:
    """(shared offset 1-sigma, local variance per node, local correlation length) of the prior's error.

    With `correlated_prior` off (the literal reading of the paper's graph): no shared offset, every node
    its whole stated sigma.
    `config`: `shared_offset_frac` of the median prior
    variance is the shared offset, the rest local, correlated over `prior_correlation_m`.
    `prior_map`: what the prior map states about its own error, where it states it; the shared
    offset is then always part of the model (its variable exists in every graph) and the local
    nodes take the stated local sigma, interpolated at the stations `along_m`.
    """
    if not cfg.correlated_prior:
        # The literal reading: independent node priors of the whole stated sigma and no shared variable. A
        # shared offset beside independent nodes on a stiff catenary chain leaves the offset and the chain's
        # common mode indistinguishable (GTSAM: "indeterminate linear system" at s0).
        return 0.0, np.maximum(prior_sigma_m**2, _MIN_VAR_M2), float(cfg.prior_correlation_m)
    if cfg.prior_error_model == "prior_map" and prior.offset_sigma_m is not None and prior.local_sigma_m is not None:
        a = prior.frame.to_cable(prior.points_enu_m)[:, 0]
        order = np.argsort(a)
        local = np.interp(along_m, a[order], np.asarray(prior.local_sigma_m, float)[order])
        corr = float(prior.correlation_m) if prior.correlation_m else cfg.prior_correlation_m
        return float(prior.offset_sigma_m), np.maximum(local**2, _MIN_VAR_M2), max(corr, 1e-3)
    shared = float(np.sqrt(cfg.shared_offset_frac) * np.median(prior_sigma_m))
    return shared, np.maximum(prior_sigma_m**2 - shared**2, _MIN_VAR_M2), float(cfg.prior_correlation_m)


def _use_qr(cfg: MapperConfig, chain_sigma_m: float, shared_sigma_m: float) -> bool:
    """QR elimination where Cholesky's 2^12 diagonal-ratio test can fire (see CableMapper.__init__)."""
    if cfg.factorization != "auto":
        return cfg.factorization == "qr"
    return cfg.pose_spacing_m < 0.5 or chain_sigma_m < 2e-3 * shared_sigma_m


@dataclass
class UpdateInfo:
    """What one `update` did (decomposed timings for benchmarks and logs)."""

    new_frames: int
    new_factors: int
    rejected_points: int
    isam_s: float
    sigma_s: float
    total_s: float
    new_poses: int = 0


class CableMapper:
    """Incremental GraphSLAM estimate of the cable's lateral position along the prior's cable frame."""

    def __init__(self, prior: PriorMap, cfg: MapperConfig | None = None, *, dense_bounds: bool = False):
        """Args:
        prior: the prior map.
        cfg: mapper settings.
        dense_bounds: compute the bounds by the full N x M table (the reference the fast path is tested
            against; O(N^2) time and memory per update).
        """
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

        # Catenary envelope as 1-sigma per whole number of spacings (stations lie on a grid). The bounds
        # are mins over observed stations of this kernel plus a per-station variance; `envelope_min` finds
        # them in O(M log N + N) instead of an N x M table (10^8 entries a frame at 10 km).
        self._min_fn = _dense_capped if dense_bounds else lower_envelope_min
        self._tan_psi_cfg = float(np.tan(np.radians(self.cfg.heading_error_deg)))
        self._obs_idx = np.zeros(0, int)
        self._set_heading(self._tan_psi_cfg)

        self.shared_sigma_m, self.local_var_m2, self.prior_correlation_m = _prior_error_split(
            prior, self.cfg, self.prior_sigma_m, self.along_m
        )
        reg = self.cfg.prior_registration
        self._rigid = reg == "rigid" or (reg == "auto" and self.cfg.nav_bias_states != "off")
        if self._rigid:
            self._init_rigid(prior)
        if self.cfg.prior_error_model == "prior_map":
            self.prior_sigma_m = np.sqrt(self.shared_sigma_m**2 + self.local_var_m2 + self._rigid_var_m2())
        # Unary + chain precisions form a discrete Ornstein-Uhlenbeck prior on the local survey error
        # with correlation length `prior_correlation_m`: a shorter one would let hundreds of nodes
        # average their priors into a falsely certain map. The unary is chosen so the stationary
        # marginal variance 1 / sqrt(alpha**2 + 4 alpha beta) equals the local variance.
        if self.cfg.correlated_prior:
            local_sigma = float(np.sqrt(np.median(self.local_var_m2)))
            chain_sigma = max(local_sigma * np.sqrt(2.0 * h / self.prior_correlation_m), 1e-4)
            beta = 1.0 / chain_sigma**2
            alpha = -2.0 * beta + np.sqrt(4.0 * beta**2 + 1.0 / self.local_var_m2**2)
            unary_sigma = 1.0 / np.sqrt(np.maximum(alpha, 1e-30))
        else:
            # Switch off (the paper's graph): independent node priors joined by edges whose lateral noise
            # is the catenary envelope over one spacing.
            unary_sigma = np.sqrt(self.local_var_m2)
            chain_sigma = max(float(self._env_sigma_m[1]), 1e-4)

        params = gtsam.ISAM2Params()
        # Linear-Gaussian graph (robust weights applied at insertion): nothing to relinearise.
        params.enableRelinearization = False
        # GTSAM's Cholesky (gtsam/base/cholesky.cpp, choleskyPartial) declares a clique "indeterminate" when
        # consecutive diagonal entries of its R differ by 2^12 or more, and some graphs legitimately span that:
        # relative links of 0.1 mm (a pure-offset prior's local error, frames of a slowing vehicle one pose
        # apart) beside an absolute sigma of 25 m. QR factors the whitened Jacobian itself (condition number
        # sqrt of the Hessian's), has no such test and gives the same estimate to rounding, but doubles the
        # p95 update with 10 Hz tracker factors; so `auto` takes it only where the graph can be that stiff.
        if _use_qr(self.cfg, chain_sigma, self.shared_sigma_m):
            params.factorization = _QR
        self.isam = gtsam.ISAM2(params)
        self.all_factors = gtsam.NonlinearFactorGraph()  # kept for the batch comparison
        self._initial = gtsam.Values()

        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        s_key = _sym("s", 0)
        # Survey offsets are heavy-tailed (priors are displaced by up to 0.9 U, a 2.7-sigma event): the
        # offset prior carries a Huber kernel at 1 sigma, so a large offset does not pull accurate
        # observations back to the prior. It is applied by IRLS: the prior factor is swapped for one
        # with the Huber weight of the current offset estimate whenever that weight changes (rarely:
        # only while the offset is being learnt). Kept out of `all_factors`; `batch_solve` adds it.
        self._s_weight = 1.0
        s_prior = self._s_prior_factor(1.0)
        self._s_graph = gtsam.NonlinearFactorGraph()
        self._s_graph.add(s_prior)
        s_values = gtsam.Values()
        s_values.insert(s_key, np.zeros(2))
        res = self.isam.update(self._s_graph, s_values)
        self._s_index = int(res.getNewFactorsIndices()[0])
        self._initial.insert(s_values)
        b_key = _sym("d", 0)  # navigation drift rate [m per m travelled], shared by the mission
        graph.add(
            gtsam.PriorFactorPoint2(
                b_key, np.zeros(2), gtsam.noiseModel.Isotropic.Sigma(2, max(self.cfg.nav_drift_frac, 1e-6))
            )
        )
        values.insert(b_key, np.zeros(2))
        self._rigid_est = (0.0, 0.0)  # (along shift [m], rotation [rad]) of the prior, with prior_registration rigid
        self._var_rot = self._rotation_sigma_rad**2 if self._rigid else 0.0
        if self._rigid:
            # Key char t sorts between s and u: the delta-vector positions read below stay as they are.
            sig = np.array([self._along_sigma_m, self._rotation_sigma_rad])  # (along shift [m], rotation [rad])
            graph.add(gtsam.PriorFactorPoint2(_sym("t", 0), np.zeros(2), gtsam.noiseModel.Diagonal.Sigmas(sig)))
            values.insert(_sym("t", 0), np.zeros(2))
        self._bias_mode = self.cfg.nav_bias_states
        self._beta = np.zeros(2)  # estimated (heading bias [rad], DVL scale [-]); see nav_bias.py
        self._beta_sigma: np.ndarray | None = bias_prior_sigmas(self.cfg.nav_drift_frac, self.cfg.nav_heading_share)
        if self._bias_mode != "off":
            # Key char u sorts between s and v: the delta-vector positions read below stay as they are.
            graph.add(
                gtsam.PriorFactorPoint2(
                    _sym("u", 0), np.zeros(2), gtsam.noiseModel.Diagonal.Sigmas(self._beta_sigma.copy())
                )
            )
            values.insert(_sym("u", 0), np.zeros(2))
        # The earliest navigation estimate seen (cable frame, distance, ENU covariance): with bias states the
        # pose chain starts here, so the first sighting's error is tied to the biases by the travel to it.
        self._anchor: tuple[np.ndarray, float, np.ndarray] | None = None
        # The chain is built lazily: stations ahead of the furthest observed one enter the graph only when
        # needed, the unobserved rest summarised exactly by one factor on the last built node (what
        # eliminating a prior-only tail leaves; see `_tail_messages`). A graph of the whole route made
        # every update and every read of the estimate O(N) (10 km: ~100 ms per update).
        self._pts = np.column_stack([self.along_m, self.prior_normal_m])
        self._prior_slope = np.gradient(self.prior_normal_m, h)  # d(normal)/d(along) of the prior per station
        self._unary_sigma_m = np.broadcast_to(np.asarray(unary_sigma, float), (n,)).copy()
        self._chain_sigma_m = float(chain_sigma)
        self._tail_msg_prec, self._tail_gain = _tail_messages(self._unary_sigma_m**2, self._chain_sigma_m**2)
        pin = np.full(n, _PIN_SIGMA_M**2)
        self._tail_msg_prec_along, _ = _tail_messages(pin, _PIN_SIGMA_M**2)
        self.n_built = 0
        self._tail_isam_index: int | None = None
        self._tail_all_index: int | None = None
        self._extend_chain(min(n, _CHAIN_AHEAD_NODES), graph, values)
        self._pending: list[tuple[CableObservation, NavEstimate]] = []
        self.observations: list[CableObservation] = []
        self.n_poses = 0
        # Current pose: (nav estimate in the cable frame, distance travelled, ENU covariance) when opened.
        self._prev_pose: tuple[np.ndarray, float, np.ndarray] | None = None
        # Linearisation point of every pose (relinearisation is off, so theta never changes).
        self._pose_theta: list[np.ndarray] = []

        self.mean_m = self.prior_normal_m.copy()
        self._slope = np.gradient(self.mean_m, h)
        self._slope_gain = 1.0 + self._slope**2
        self.observed = np.zeros(n, bool)
        self._graph_sigma_m = self.prior_sigma_m.copy()  # graph marginal at observed stations
        self._last_dist_m = np.zeros(n)  # distance travelled at the latest observation of a station
        self._last_cov_m2 = np.zeros((n, 2, 2))  # navigation covariance then (ENU)
        self._last_det_var_m2 = np.zeros(n)  # lateral detection variance of that observation
        self._var_s_m2 = self.shared_sigma_m**2
        self._nav_err_last = np.zeros(2)  # estimated navigation error (x_hat - v) at the last pose, cable frame
        self._x_last = np.zeros(2)  # the navigation estimate at the last pose, cable frame
        self._drift_rate = np.zeros(2)
        self._dist_last = 0.0
        self.last_info: UpdateInfo | None = None
        self._refresh_absolute()
        self._posterior = self._make_posterior(None, 0.0)

    def _init_rigid(self, prior: PriorMap) -> None:
        """The prior's rigid misregistration (``prior_registration`` rigid): along shift and rotation sigmas.

        Where the prior states its rotation (`PriorMap.rotation_sigma_rad`) the local error is its stated
        shape error (the rotation no longer hides in it); otherwise the rotation sigma comes from
        ``prior_rotation_sigma_frac`` (default 0: a prior that states only a local error claims its rotation
        lies within it) and the local error stays as stated (a rotation then counted twice: wide, not tight).
        """
        cfg = self.cfg
        median_sigma = float(np.median(self.prior_sigma_m))
        self._along_sigma_m = max(cfg.prior_along_sigma_frac * median_sigma, _PIN_SIGMA_M)
        half = max(0.5 * float(self.along_m[-1] - self.along_m[0]), self.h_m)
        stated = (
            cfg.prior_error_model == "prior_map"
            and cfg.correlated_prior
            and prior.rotation_sigma_rad is not None
            and prior.shape_sigma_m is not None
        )
        if stated:
            self._rotation_sigma_rad = max(float(prior.rotation_sigma_rad), 1e-9)
            a = prior.frame.to_cable(prior.points_enu_m)[:, 0]
            order = np.argsort(a)
            shape = np.interp(self.along_m, a[order], np.asarray(prior.shape_sigma_m, float)[order])
            self.local_var_m2 = np.maximum(shape**2, _MIN_VAR_M2)
            if prior.shape_correlation_m:
                self.prior_correlation_m = max(float(prior.shape_correlation_m), 1e-3)
        else:
            self._rotation_sigma_rad = max(cfg.prior_rotation_sigma_frac * median_sigma / half, 1e-9)
        # A rotation phi about the prior's centre (a_c, p_c) moves station i's normal by phi * (a_i - a_c) and
        # its point along by -phi * (p_i - p_c), which the slope p'_i turns into normal: phi * g_i in all.
        slope = np.gradient(self.prior_normal_m, self.h_m)
        a_c, p_c = float(np.mean(self.along_m)), float(np.mean(self.prior_normal_m))
        self._rot_lever_m = (self.along_m - a_c) + slope * (self.prior_normal_m - p_c)

    def _rigid_var_m2(self) -> np.ndarray | float:
        """Prior variance the rotation adds per station (0 when pinned)."""
        return (self._rotation_sigma_rad * self._rot_lever_m) ** 2 if self._rigid else 0.0

    def _rigid_part_m(self, along_shift_m: float, rotation_rad: float) -> np.ndarray:
        """Normal shift per station of the prior moved along by `along_shift_m` and rotated by `rotation_rad`."""
        return -self._prior_slope * along_shift_m + rotation_rad * self._rot_lever_m

    # ----------------------------------------------------------------------------------------
    def _add(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, remove: list[int] | None = None):
        res = self.isam.update(graph, values, remove) if remove else self.isam.update(graph, values)
        self.all_factors.push_back(graph)
        self._initial.insert(values)
        return res

    def _extend_chain(
        self, upto: int, graph: gtsam.NonlinearFactorGraph | None = None, values: gtsam.Values | None = None
    ) -> None:
        """Add prior nodes up to (not including) station `upto` and move the tail summary to the new end."""
        n = self.n_nodes
        upto = min(int(upto), n)
        if upto <= self.n_built:
            return
        graph = gtsam.NonlinearFactorGraph() if graph is None else graph
        values = gtsam.Values() if values is None else values
        remove = [] if self._tail_isam_index is None else [self._tail_isam_index]
        if self._tail_all_index is not None:
            self.all_factors.remove(self._tail_all_index)
        s_key, pts = _sym("s", 0), self._pts
        if self._rigid:
            self._extend_chain_rigid(upto, graph, values, remove)
            return
        for i in range(self.n_built, upto):
            graph.add(
                gtsam.BetweenFactorPoint2(
                    s_key,
                    _sym("c", i),
                    pts[i],
                    gtsam.noiseModel.Diagonal.Sigmas(np.array([_PIN_SIGMA_M, self._unary_sigma_m[i]])),
                )
            )
            values.insert(_sym("c", i), pts[i])
            if i > 0:
                graph.add(
                    gtsam.BetweenFactorPoint2(
                        _sym("c", i - 1),
                        _sym("c", i),
                        pts[i] - pts[i - 1],
                        gtsam.noiseModel.Diagonal.Sigmas(np.array([_PIN_SIGMA_M, self._chain_sigma_m])),
                    )
                )
            if (i + 1) % _BUILD_CHUNK_NODES == 0 and i + 1 < upto:
                # In chunks: one batch elimination of a long chain took superlinear time (100 km: 150 s).
                self._add(graph, values, remove)
                graph, values, remove = gtsam.NonlinearFactorGraph(), gtsam.Values(), []
        m = upto - 1
        has_tail = upto < n
        if has_tail:
            # The eliminated tail beyond m acts on c_m - s0 like one more unary prior (zero local error).
            sig = 1.0 / np.sqrt([self._tail_msg_prec_along[m], self._tail_msg_prec[m]])
            graph.add(gtsam.BetweenFactorPoint2(s_key, _sym("c", m), pts[m], gtsam.noiseModel.Diagonal.Sigmas(sig)))
        res = self._add(graph, values, remove)
        self._tail_isam_index = int(res.getNewFactorsIndices()[-1]) if has_tail else None
        self._tail_all_index = int(self.all_factors.size()) - 1 if has_tail else None
        self.n_built = upto

    def _extend_chain_rigid(self, upto: int, graph, values, remove: list[int]) -> None:
        """`_extend_chain` with the prior's along shift and rotation as variables (``prior_registration`` rigid).

        The nodes stay at their stations (along pinned absolutely); the prior says the cable's normal at
        station ``a_i`` is the prior's there after the lateral offset dn (s0's normal), the along shift da and
        the rotation phi (t0 = (da, phi)): ``p(a_i - da) + dn + phi g_i ~ p_i - p'_i da + dn + phi g_i``, so
        the local error is ``u_i = y_i - dn - p_i + p'_i da - phi g_i`` and the unary, chain (dn cancels) and
        tail factors act on it (linear in c_i, s0, t0; exact at a zero linearisation point). Pinning each
        node's along to a free shared along instead leaves that variable's weak prior as the small
        difference of 1 mm pins: GTSAM then finds the system indeterminate.
        """
        s_key, t_key, pts, slope, lever = _sym("s", 0), _sym("t", 0), self._pts, self._prior_slope, self._rot_lever_m
        eye = np.eye(2)

        def lin(*keys: int) -> gtsam.Values:
            v = gtsam.Values()
            for key in keys:
                v.insert(key, np.zeros(2))
            return v

        def unary(i: int, sig: np.ndarray) -> gtsam.LinearContainerFactor:
            a_s = np.array([[0.0, 0.0], [0.0, -1.0]])
            a_t = np.array([[0.0, 0.0], [slope[i], -lever[i]]])
            jf = gtsam.JacobianFactor(
                _sym("c", i), eye, s_key, a_s, t_key, a_t, pts[i], gtsam.noiseModel.Diagonal.Sigmas(sig)
            )
            return gtsam.LinearContainerFactor(jf, lin(_sym("c", i), s_key, t_key))

        for i in range(self.n_built, upto):
            graph.add(unary(i, np.array([_PIN_SIGMA_M, self._unary_sigma_m[i]])))
            values.insert(_sym("c", i), pts[i])
            if i > 0:
                keys = (_sym("c", i - 1), _sym("c", i), t_key)
                a_t = np.array([[0.0, 0.0], [slope[i] - slope[i - 1], -(lever[i] - lever[i - 1])]])
                noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([_PIN_SIGMA_M, self._chain_sigma_m]))
                jf = gtsam.JacobianFactor(keys[0], -eye, keys[1], eye, t_key, a_t, pts[i] - pts[i - 1], noise)
                graph.add(gtsam.LinearContainerFactor(jf, lin(*keys)))
            if (i + 1) % _BUILD_CHUNK_NODES == 0 and i + 1 < upto:
                self._add(graph, values, remove)
                graph, values, remove = gtsam.NonlinearFactorGraph(), gtsam.Values(), []
        m = upto - 1
        has_tail = upto < self.n_nodes
        if has_tail:
            graph.add(unary(m, 1.0 / np.sqrt([self._tail_msg_prec_along[m], self._tail_msg_prec[m]])))
        res = self._add(graph, values, remove)
        self._tail_isam_index = int(res.getNewFactorsIndices()[-1]) if has_tail else None
        self._tail_all_index = int(self.all_factors.size()) - 1 if has_tail else None
        self.n_built = upto

    def _with_tail(
        self, built_normal_m: np.ndarray, s_normal_m: float, rigid_m: np.ndarray | None = None
    ) -> np.ndarray:
        """Normal mean at every station from the built nodes' and the offset's estimate (tail: its conditional mean).

        `rigid_m`: the normal shift per station of the prior's estimated along shift and rotation (rigid).
        """
        nb = len(built_normal_m)
        mean = self.prior_normal_m.copy()
        mean[:nb] = built_normal_m
        if nb < self.n_nodes:
            u_m = built_normal_m[-1] - s_normal_m - self.prior_normal_m[nb - 1]  # local error at the last node
            if rigid_m is not None:
                u_m -= rigid_m[nb - 1]
                mean[nb:] += rigid_m[nb:]
            # The tail's gain product depends on the built count only: one O(N) cumprod per build, not per update
            # (it was the mapper's largest cost at 100 km: 13 ms an update).
            cached = getattr(self, "_tail_cumprod", None)
            if cached is None or cached[0] != nb or cached[1] is not self._tail_gain:
                cached = (nb, self._tail_gain, np.cumprod(self._tail_gain[nb:]))
                self._tail_cumprod = cached
            mean[nb:] += s_normal_m + u_m * cached[2]
        return mean

    def _set_heading(self, tan_psi: float) -> None:
        """Tabulate the envelope for a 3-sigma cable/map heading disagreement of atan(tan_psi)."""
        n = self.n_nodes
        self._tan_psi = tan_psi
        cfg = self.cfg
        self._env_sigma_m = (
            envelope_from_config(self.h_m * np.arange(n), cfg, heading_error_deg=float(np.degrees(np.arctan(tan_psi))))
            / 3.0
        )
        self._env2_m2 = self._env_sigma_m**2  # squared envelope per whole number of spacings

    def _heading_from_data(self) -> None:
        """Widen the envelope's heading term to the cable/map heading disagreement the observations show.

        The configured angle is a floor. A deep-water prior displaced by tens of metres at a small
        rotation is also shifted ALONG the cable by metres, so on a meandering route its local
        direction disagrees with the cable's by far more than a survey-grade map would (slopes of
        +-0.5 shifted by 5 m); where consecutive stations are both observed, the disagreement is the
        slope of the posterior's departure from the prior, and three times its RMS is the 3-sigma angle.
        """
        pairs = self.observed[:-1] & self.observed[1:]
        if not self.cfg.heading_from_data or "heading" not in self.cfg.growth_model or pairs.sum() < 5:
            return
        dev_slope = np.diff(self.mean_m - self.prior_normal_m)[pairs] / self.h_m
        t = max(self._tan_psi_cfg, 3.0 * float(np.sqrt(np.mean(dev_slope**2))))
        if abs(t - self._tan_psi) > 0.05 * self._tan_psi:
            self._set_heading(t)

    def _s_prior_factor(self, weight: float) -> gtsam.PriorFactorPoint2:
        sig = np.array([_PIN_SIGMA_M, self.shared_sigma_m / np.sqrt(weight)])
        return gtsam.PriorFactorPoint2(_sym("s", 0), np.zeros(2), gtsam.noiseModel.Diagonal.Sigmas(sig))

    def _reweight_offset(self, s_normal_m: float) -> bool:
        """One IRLS step of the offset prior's Huber kernel; True where the factor was swapped."""
        z = abs(s_normal_m) / max(self.shared_sigma_m, 1e-12)
        w = 1.0 if z <= 1.0 else 1.0 / z
        if abs(w - self._s_weight) <= 0.05 * self._s_weight:
            return False
        self._s_weight = w
        self._s_graph = gtsam.NonlinearFactorGraph()
        self._s_graph.add(self._s_prior_factor(w))
        res = self.isam.update(self._s_graph, gtsam.Values(), [self._s_index])
        self._s_index = int(res.getNewFactorsIndices()[0])
        return True

    def _robust_weight(self, z: float, source: str = "camera") -> float:
        """IRLS weight of a residual of `z` innovation sigmas under the loss configured for the source."""
        tracker = source == "tracker"
        k = self.cfg.tracker_robust_k if tracker else self.cfg.robust_k
        loss = self.cfg.tracker_robust_loss if tracker else self.cfg.robust_loss
        if loss == "huber":
            return 1.0 if z <= k else k / z
        if loss == "cauchy":
            return 1.0 / (1.0 + (z / k) ** 2)
        return 1.0

    def _drift_var_m2(self, dist_m: float | np.ndarray, cov_m2: np.ndarray, dist_now_m: float, cov_now_m2: np.ndarray):
        """Navigation drift variance accumulated between an earlier estimate and now (per axis)."""
        bias_like = (self.cfg.nav_drift_frac * np.maximum(dist_now_m - np.asarray(dist_m), 0.0)) ** 2
        grown = np.maximum(_lambda_max_2x2(cov_now_m2 - cov_m2), 0.0)
        return np.maximum(bias_like, grown)

    # ----------------------------------------------------------------------------------------
    def add_observation(self, obs: CableObservation, nav: NavEstimate) -> None:
        """Queue one observation frame; `nav` is the navigation estimate at the observation time."""
        self.observations.append(obs)
        self._see_nav(nav)
        if len(obs.points_enu_m):
            self._pending.append((obs, nav))

    def _see_nav(self, nav: NavEstimate) -> None:
        if self._anchor is None:
            x_c = self.frame.to_cable(np.asarray(nav.position_enu_m, float)[:2])
            self._anchor = (x_c, float(nav.distance_travelled_m), np.asarray(nav.position_cov_m2, float))

    def _pose_for(self, x_c: np.ndarray, dist: float, cov_enu: np.ndarray, graph, values) -> tuple[int, bool]:
        """The pose a frame at distance `dist` attaches to; opens a new one `pose_spacing_m` after the last."""
        if self._prev_pose is not None and dist - self._prev_pose[1] < self.cfg.pose_spacing_m:
            return self.n_poses - 1, False
        if self._prev_pose is None and self._bias_mode != "off" and self._anchor is not None:
            x_a, d_a, cov_a = self._anchor
            if d_a < dist:
                # The chain's first pose: the earliest estimate, with its covariance (the start's) as prior.
                values.insert(_sym("v", 0), x_a)
                cov_c = self.frame.cov_to_cable(cov_a) + _MIN_VAR_M2 * np.eye(2)
                graph.add(gtsam.PriorFactorPoint2(_sym("v", 0), x_a, gtsam.noiseModel.Gaussian.Covariance(cov_c)))
                self._prev_pose = (x_a, d_a, cov_a)
                self._pose_theta.append(x_a)
                self.n_poses = 1
        k = self.n_poses
        vk = _sym("v", k)
        values.insert(vk, x_c)
        if self._prev_pose is None:
            cov_c = self.frame.cov_to_cable(cov_enu) + _MIN_VAR_M2 * np.eye(2)
            graph.add(gtsam.PriorFactorPoint2(vk, x_c, gtsam.noiseModel.Gaussian.Covariance(cov_c)))
        elif self._bias_mode != "off":
            x_prev, d_prev, _ = self._prev_pose
            # e_k - e_{k-1} = A(dx_hat) beta + w (nav_bias.py): linear in (v_{k-1}, v_k, beta), exact at zero.
            jac = bias_jacobian(x_c - x_prev, self._bias_mode)
            sigma_w = np.sqrt(white_sigma_m(self.cfg.nav_drift_frac, dist - d_prev) ** 2 + _MIN_VAR_M2)
            eye = np.eye(2)
            jf = gtsam.JacobianFactor(
                _sym("v", k - 1),
                eye,
                vk,
                -eye,
                _sym("u", 0),
                -jac,
                -(x_c - x_prev),
                gtsam.noiseModel.Isotropic.Sigma(2, sigma_w),
            )
            lin = gtsam.Values()
            for key in (_sym("v", k - 1), vk, _sym("u", 0)):
                lin.insert(key, np.zeros(2))
            graph.add(gtsam.LinearContainerFactor(jf, lin))
        else:
            x_prev, d_prev, _ = self._prev_pose
            # Dead-reckoning error e = x_hat - v grows like a heading/scale bias: e_k - e_{k-1} =
            # dD * b + w, with b the drift rate (prior sigma f per axis) and a white part w of the
            # same size per step. Linear in (v_{k-1}, v_k, b); a zero linearisation point keeps it exact.
            d_d = max(dist - d_prev, 0.0)
            sigma_w = np.sqrt((self.cfg.nav_drift_frac * d_d) ** 2 + _MIN_VAR_M2)
            eye = np.eye(2)
            # drift_rate_variable off: the drift-rate column is zero, so b stays at its prior (0) and the
            # poses are joined by the white part only (a random walk).
            d_coeff = d_d if self.cfg.drift_rate_variable else 0.0
            jf = gtsam.JacobianFactor(
                _sym("v", k - 1),
                eye,
                vk,
                -eye,
                _sym("d", 0),
                -d_coeff * eye,
                -(x_c - x_prev),
                gtsam.noiseModel.Isotropic.Sigma(2, sigma_w),
            )
            lin = gtsam.Values()
            for key in (_sym("v", k - 1), vk, _sym("d", 0)):
                lin.insert(key, np.zeros(2))
            graph.add(gtsam.LinearContainerFactor(jf, lin))
        self._prev_pose = (x_c, dist, cov_enu)
        self._pose_theta.append(x_c)
        self.n_poses += 1
        return k, True

    def _frame_factors(
        self, obs: CableObservation, nav: NavEstimate, graph, values, dirty: set[int]
    ) -> tuple[int, int, int]:
        x_c = self.frame.to_cable(np.asarray(nav.position_enu_m, float)[:2])
        cov_enu = np.asarray(obs.nav_cov_m2, float)
        dist = float(nav.distance_travelled_m)
        pts_c = self.frame.to_cable(np.asarray(obs.points_enu_m, float).reshape(-1, 2))
        det = np.asarray(obs.detection_cov_m2, float).reshape(-1, 2, 2)
        det_c = self.frame.cov_to_cable(det) if len(det) else det
        floor = self.cfg.detection_sigma_m**2
        rejected = 0
        accepted: list[tuple[int, np.ndarray, np.ndarray, float, float]] = []
        for j, p in enumerate(pts_c):
            i = int(np.rint((p[0] - self.along_m[0]) / self.h_m))
            if i < 0 or i >= self.n_nodes:
                rejected += 1  # beyond the mapped stretch: no node corresponds
                continue
            if i >= self.n_built:
                self._extend_chain(i + 1 + _CHAIN_AHEAD_NODES)
            s = float(self._slope[i])
            da = float(self.along_m[i] - p[0])
            tangent = np.array([1.0, s]) / np.hypot(1.0, s)
            normal = np.array([-tangent[1], tangent[0]])
            sd = det_c[j] if j < len(det_c) and np.trace(det_c[j]) > 0 else floor * np.eye(2)
            # Moving the point to its station along a tangent known to within psi adds lateral error.
            snap_var = (abs(da) * self._tan_psi / 3.0) ** 2
            perp_var = float(normal @ sd @ normal) + snap_var
            # The innovation is measured in sigmas of map + detection, not of the detection alone:
            # the first sighting of a cable 70 m from its prior must count fully, a point far off a
            # mapped cable must not.
            pred_var = float(self._posterior.relative_sigma_m[i]) ** 2
            innov = float(p[1] + da * s - self._posterior.normal_mean_m[i])
            z2 = innov**2 / (pred_var + perp_var)
            if self.cfg.gate_sigma > 0 and z2 > self.cfg.gate_sigma**2:
                rejected += 1  # outside the gate of the current map: a false detection, not this cable
                continue
            w = max(self._robust_weight(float(np.sqrt(z2)), obs.source), _MIN_WEIGHT)
            cov = (sd + snap_var * np.outer(normal, normal)) / w + _TANGENT_SIGMA_M**2 * np.outer(tangent, tangent)
            accepted.append((i, p + da * np.array([1.0, s]), cov, perp_var, s))
        if not accepted:
            return 0, rejected, 0
        k, opened = self._pose_for(x_c, dist, cov_enu, graph, values)
        x_pose, d_pose, _ = self._prev_pose
        # A frame sharing an earlier pose sees the drift accumulated since then on top of its detection.
        drift_var = (self.cfg.nav_drift_frac * max(dist - d_pose, 0.0)) ** 2
        for i, p_station, cov, perp_var, s in accepted:
            cov_f = cov + drift_var * np.eye(2)
            if self._bias_mode == "off":
                graph.add(
                    gtsam.BetweenFactorPoint2(
                        _sym("v", k), _sym("c", i), p_station - x_pose, gtsam.noiseModel.Gaussian.Covariance(cov_f)
                    )
                )
            else:
                graph.add(self._biased_observation(k, i, p_station - x_pose, p_station - x_c, x_c - x_pose, cov_f))
            self.observed[i] = True
            self._last_dist_m[i] = dist
            self._last_cov_m2[i] = cov_enu
            self._last_det_var_m2[i] = (perp_var + drift_var) * (1.0 + s * s)  # perpendicular -> normal-axis error
            dirty.add(i)
        return len(accepted) + int(opened), rejected, int(opened)

    def _biased_observation(
        self, k: int, i: int, rel_m: np.ndarray, cam_m: np.ndarray, dr_m: np.ndarray, cov_m2: np.ndarray
    ) -> gtsam.LinearContainerFactor:
        """``c_i - v_k = rel`` with the bias states: the relative vector itself carries the biases.

        `rel_m` = the station's point less the pose's navigation estimate, made of the dead-reckoned travel
        since the pose (`dr_m`: turned by the heading bias and scaled by the DVL) and the camera's (or the
        tracker's) vector to the point (`cam_m`: measured in the body frame, so turned by the heading bias,
        not scaled): ``c_i - v_k = rel - (A(dr) + A_heading(cam)) beta``. Without the camera term the graph
        would read the agreement of one cable point seen from two poses 1.7 m apart (whose nav estimates
        differ by the biased travel, while their camera vectors turn with the same bias) as proof of a zero
        heading bias: it pulled the estimate to zero with a 1-sigma of ~1.3 mrad on any route.
        Whitened by hand (GTSAM's JacobianFactor takes a diagonal model).
        """
        jac = bias_jacobian(dr_m, self._bias_mode) + bias_jacobian(cam_m, "heading")
        w = np.linalg.cholesky(np.linalg.inv(cov_m2)).T  # w.T @ w = cov^-1
        jf = gtsam.JacobianFactor(
            _sym("c", i), w, _sym("v", k), -w, _sym("u", 0), w @ jac, w @ rel_m, gtsam.noiseModel.Unit.Create(2)
        )
        lin = gtsam.Values()
        for key in (_sym("c", i), _sym("v", k), _sym("u", 0)):
            lin.insert(key, np.zeros(2))
        return gtsam.LinearContainerFactor(jf, lin)

    def update(self, nav: NavEstimate) -> Posterior:
        """Add the queued observations to ISAM2 (new factors only) and return the posterior.

        With nothing queued ISAM2 is skipped and only the vehicle-relative bound is recomputed.

        Args:
            nav: the current navigation estimate (for the vehicle-relative bound).
        """
        t0 = time.perf_counter()
        self._see_nav(nav)
        n_frames, n_factors, rejected, n_poses = len(self._pending), 0, 0, 0
        if n_frames:
            graph = gtsam.NonlinearFactorGraph()
            values = gtsam.Values()
            dirty: set[int] = set()
            for obs, nav_k in self._pending:
                nf, rj, npz = self._frame_factors(obs, nav_k, graph, values, dirty)
                n_factors += nf
                rejected += rj
                n_poses += npz
            self._pending.clear()
            if graph.size():
                self._add(graph, values)
                self._refresh_from_graph(dirty)
        t1 = time.perf_counter()
        self._posterior = self._make_posterior(nav, float(nav.t_s))
        t2 = time.perf_counter()
        self.last_info = UpdateInfo(n_frames, n_factors, rejected, t1 - t0, t2 - t1, t2 - t0, n_poses)
        return self._posterior

    def _refresh_from_graph(self, dirty: set[int]) -> None:
        """Read the new estimate and the marginals of the stations just observed out of ISAM2."""
        # Relinearisation is off, so the estimate is theta + delta with theta as inserted; the delta
        # vector is ordered by key: c_0..c_{N-1}, d0, s0, v_0..v_{K-1} (symbol chars c < d < s < v).
        delta = self.isam.getDelta().vector()
        n = self.n_built
        for _ in range(3):  # IRLS on the offset prior; converges in one or two swaps
            if not self._reweight_offset(float(delta[2 * n + 3])):
                break
            delta = self.isam.getDelta().vector()
        rigid = None
        if self._rigid:
            t_est = self.isam.getDelta().at(_sym("t", 0))
            self._rigid_est = (float(t_est[0]), float(t_est[1]))
            rigid = self._rigid_part_m(*self._rigid_est)
        self.mean_m = self._with_tail(self.prior_normal_m[:n] + delta[1 : 2 * n : 2], float(delta[2 * n + 3]), rigid)
        self._drift_rate = delta[2 * n : 2 * n + 2].copy()
        if self.n_poses:
            x_last, d_last, _ = self._prev_pose
            v_last = self._pose_theta[-1] + delta[len(delta) - 2 :]
            self._nav_err_last = x_last - v_last
            self._x_last = x_last
            self._dist_last = d_last
        if self._bias_mode != "off":
            u_key = _sym("u", 0)
            # Inserted at zero with relinearisation off: the estimate is the delta.
            self._beta = np.asarray(self.isam.getDelta().at(u_key), float).copy()
            self._beta_sigma = None  # its marginal is computed when read (`nav_bias`), not every update
        self._slope = np.gradient(self.mean_m, self.h_m)
        self._slope_gain = 1.0 + self._slope**2
        # Floor on an observed station's absolute sigma: what the vehicle's reported navigation then
        # and the prior there can honestly say together. Below it the graph would be claiming
        # absolute knowledge it can only have drawn from matching the observed shape to the prior's,
        # whose along registration is in truth off by metres on a displaced deep-water prior.
        for i in dirty:
            cov_c = self.frame.cov_to_cable(self._last_cov_m2[i])
            s = float(self._slope[i])
            nav_var = cov_c[1, 1] - 2.0 * s * cov_c[0, 1] + s * s * cov_c[0, 0]
            floor = 1.0 / (1.0 / max(nav_var, _MIN_VAR_M2) + 1.0 / self.prior_sigma_m[i] ** 2)
            marg = float(self.isam.marginalCovariance(_sym("c", i))[1, 1])
            self._graph_sigma_m[i] = np.sqrt(max(marg, floor))
        self._var_s_m2 = float(self.isam.marginalCovariance(_sym("s", 0))[1, 1])
        if self._rigid:
            self._var_rot = float(self.isam.marginalCovariance(_sym("t", 0))[1, 1])
        self._obs_idx = np.flatnonzero(self.observed)
        self._heading_from_data()
        self._refresh_absolute()

    def _refresh_absolute(self) -> None:
        """Absolute sigma per node: changes only when observations enter the graph."""
        rot_var = self._var_rot * self._rot_lever_m**2 if self._rigid else 0.0
        far = np.sqrt(self._var_s_m2 + self.local_var_m2 + rot_var)
        sigma = np.minimum(self.prior_sigma_m, far)
        if len(self._obs_idx):
            c2 = self._graph_sigma_m[self._obs_idx] ** 2
            near = self._min_fn(self._env2_m2, self._obs_idx, c2, self.n_nodes, float(np.max(sigma) ** 2))
            sigma = np.minimum(sigma, np.sqrt(near))
        self._abs_sigma_m = sigma

    def _make_posterior(self, nav: NavEstimate | None, t_s: float) -> Posterior:
        sigma = self._abs_sigma_m
        if not self.cfg.vehicle_relative_map:
            # Switch off (the paper): the map's own mean and absolute 3-sigma, whatever the vehicle's drift.
            return Posterior(
                along_m=self.along_m.copy(),
                normal_mean_m=self.mean_m.copy(),
                world_mean_m=self.mean_m.copy(),
                normal_sigma_m=sigma.copy(),
                relative_sigma_m=sigma.copy(),
                t_s=t_s,
            )
        idx = self._obs_idx
        cov_now = np.asarray(nav.position_cov_m2, float) if nav is not None else np.zeros((2, 2))
        slope_gain = self._slope_gain  # a vehicle error along the cable shifts a sloped cable laterally
        rel2 = sigma**2 + float(_lambda_max_2x2(cov_now)) * slope_gain
        if len(idx) and nav is not None:
            drift = self._drift_var_m2(
                self._last_dist_m[idx], self._last_cov_m2[idx], nav.distance_travelled_m, cov_now
            )
            anchor = self._last_det_var_m2[idx] + drift * slope_gain[idx]
            rel2 = np.minimum(rel2, self._min_fn(self._env2_m2, idx, anchor, self.n_nodes, float(rel2.max())))
        # The vehicle will find the cable shifted by its current navigation error, extrapolated with
        # the estimated drift rate; a sloped cable also shifts laterally by an along error.
        nav_mean = self.mean_m.copy()
        if nav is not None and self.n_poses:
            e_now = self._nav_error_now(nav)
            nav_mean += e_now[1] - self._slope * e_now[0]
        return Posterior(
            along_m=self.along_m.copy(),
            normal_mean_m=nav_mean,
            world_mean_m=self.mean_m.copy(),
            normal_sigma_m=sigma.copy(),
            relative_sigma_m=np.sqrt(rel2),
            t_s=t_s,
        )

    def _nav_error_now(self, nav: NavEstimate) -> np.ndarray:
        """The estimated navigation error (estimate - truth) now, cable frame: the last pose's, carried forward.

        With bias states by the estimated biases over the dead-reckoned displacement since that pose;
        otherwise by the drift rate over the distance travelled (zero with drift_rate_variable off).
        """
        if not self.n_poses:
            return np.zeros(2)
        if self._bias_mode != "off":
            x_c = self.frame.to_cable(np.asarray(nav.position_enu_m, float)[:2])
            return extrapolate_error(self._nav_err_last, x_c - self._x_last, self._beta, self._bias_mode)
        return self._nav_err_last + max(nav.distance_travelled_m - self._dist_last, 0.0) * self._drift_rate

    def vehicle_position_enu(self, nav: NavEstimate) -> np.ndarray:
        """(2,) the vehicle's horizontal position [ENU m] as the graph has it now: `nav` less its estimated error.

        Before the first pose (no cable seen) it is the navigation estimate itself.
        """
        e_c = self._nav_error_now(nav)
        c, s = np.cos(self.frame.bearing_rad), np.sin(self.frame.bearing_rad)
        e_enu = np.array([c * e_c[0] - s * e_c[1], s * e_c[0] + c * e_c[1]])
        return np.asarray(nav.position_enu_m, float)[:2] - e_enu

    @property
    def nav_bias(self) -> tuple[np.ndarray, np.ndarray]:
        """(estimate, marginal 1-sigma) of (heading bias [rad], DVL scale error [-]); the prior without bias states.

        Sign as the vehicle model's: the AHRS reads heading + bias, the DVL (1 + scale) times the velocity.
        """
        if self._beta_sigma is None:
            cov = self.isam.marginalCovariance(_sym("u", 0))
            self._beta_sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
        return self._beta.copy(), self._beta_sigma.copy()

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
            "n_factors": int(self.all_factors.size()) + 1,
        }

    def batch_solve(self) -> tuple[np.ndarray, float]:
        """Re-solve the whole graph from scratch with Levenberg-Marquardt (the baseline ISAM2 saves).

        Returns:
            (normal mean per node [m], seconds taken).
        """
        t0 = time.perf_counter()
        graph = gtsam.NonlinearFactorGraph(self.all_factors)
        graph.push_back(self._s_graph)
        params = gtsam.LevenbergMarquardtParams()
        if self._rigid:
            # The shared rotation couples every node: LM's default 1e-5 relative-error stop halts short of the
            # linear solution (1e-5 m off the ISAM2 answer); the graph is linear, so iterate to rounding.
            params.setRelativeErrorTol(1e-14)
            params.setAbsoluteErrorTol(1e-14)
        lm = gtsam.LevenbergMarquardtOptimizer(graph, self._initial, params)
        est = lm.optimize()
        pts = gtsam.utilities.extractPoint2(est)  # key order: c_0.., d0, s0, v_0..
        nb = self.n_built
        rigid = self._rigid_part_m(float(pts[nb + 2, 0]), float(pts[nb + 2, 1])) if self._rigid else None
        mean = self._with_tail(pts[:nb, 1], float(pts[nb + 1, 1]), rigid)
        return mean, time.perf_counter() - t0
