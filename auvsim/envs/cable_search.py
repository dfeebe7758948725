"""CableSearch-v0: a Gymnasium environment over `Mission.reset` / `Mission.step` (one camera frame a step).

Observation (float32, estimates only, in the prior map's cable frame):
  - the posterior band at `band_stations` stations from `band_behind_m` behind to `band_ahead_m` ahead of the
    vehicle's estimated along position: the posterior mean's normal offset from the vehicle [m], then the
    planner's 3-sigma bound relative to the vehicle (`Posterior.bound_3sigma_m`) [m] at each station;
  - the vehicle: along progress (0 at the prior's start, 1 at its end), normal offset from the prior axis [m],
    cos and sin of the heading relative to the along axis, DVL altitude [m], surge speed [m/s], 1-sigma
    horizontal position uncertainty [m], detected this frame (0/1), elapsed fraction of the time limit.
Action (one number in [-1, 1]): the heading of this frame's guidance leg, `action * pi` rad from the prior's
  along axis (counter-clockwise; 0 follows the route ahead, +-1 turns back); the leg runs `leg_length_m` from the
  estimated position. `info["planner_action"]` is the mission planner's own next leg as such a heading (the
  direction from the vehicle to the planner's leg end: for planner-driven or imitation runs).
Action repeat (`action_repeat = k`, default 1): one env step holds the action's leg, laid out from the estimated
  position at the step's start, for k camera frames (a planner leg spans several frames anyway); the reward and
  its terms are summed over those frames, the observation is the last frame's, and `info["frames"]` says how
  many ran (fewer when the episode ends inside the step). The frame skip of Atari-style RL setups (Mnih et al.
  2015, "Human-level control through deep reinforcement learning", Nature 518: k = 4); a policy then decides
  every k seconds instead of every second.
Reward: `observed_m` - `time_cost_m`, both in cable metres. `observed_m` is the growth of eq. (3)'s numerator
  this frame: exposed cable newly inside a captured true footprint, main pass, from the first true detection on.
  `time_cost_m = time_cost_m_per_s * frame period`; by default 0.1 x the vehicle's speed per second (a vehicle
  tracking the cable at speed earns ~10x its time cost; one that searches and sees nothing pays it). This is a
  choice of this environment, not the paper's: eq. (3) has no time term. `info["reward_terms"]` holds both.
Episodes end (terminated) when the mission planner ends the mission (reached the end, cable not found) and are
truncated at the mission's time limit.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from auvsim.config import Config, load_config
from auvsim.geometry.angles import wrap_angle
from auvsim.geometry.intervals import intersect_intervals, total_length, union_intervals
from auvsim.mission import Mission, MissionObservation
from auvsim.planning import PlanCommand

VEHICLE_FEATURES = (
    "along_progress",
    "normal_m",
    "heading_cos",
    "heading_sin",
    "altitude_m",
    "surge_mps",
    "position_sigma_m",
    "detected",
    "time_frac",
)


class CableSearchEnv(gym.Env):
    """Search for, and follow, a partly buried cable inside the posterior band (see the module docstring)."""

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's convention: a class attribute)

    def __init__(
        self,
        config: Config | None = None,
        *,
        config_path: str | None = None,
        sets: list[str] | None = None,
        band_stations: int = 16,
        band_behind_m: float = 10.0,
        band_ahead_m: float = 30.0,
        leg_length_m: float = 30.0,
        time_cost_m_per_s: float | None = None,
        action_repeat: int = 1,
    ) -> None:
        if config is not None and (config_path is not None or sets):
            raise ValueError("CableSearchEnv: give either config or config_path / sets, not both")
        cfg = config if config is not None else load_config(config_path, list(sets or []))
        if band_stations < 2 or not band_ahead_m > -band_behind_m:
            raise ValueError(f"CableSearchEnv: band_stations = {band_stations} (>= 2) over a non-empty along span")
        if not leg_length_m > 0:
            raise ValueError(f"CableSearchEnv: leg_length_m = {leg_length_m!r} (must be > 0)")
        if isinstance(action_repeat, bool) or not isinstance(action_repeat, int | np.integer) or action_repeat < 1:
            raise ValueError(f"CableSearchEnv: action_repeat = {action_repeat!r} (an integer >= 1 frames)")
        self.action_repeat = int(action_repeat)
        speed = cfg.vehicle.speed_mps
        self.time_cost_m_per_s = 0.1 * speed if time_cost_m_per_s is None else float(time_cost_m_per_s)
        if not self.time_cost_m_per_s >= 0:
            raise ValueError(f"CableSearchEnv: time_cost_m_per_s = {self.time_cost_m_per_s!r} (must be >= 0)")
        self.offsets_m = np.linspace(-band_behind_m, band_ahead_m, band_stations)
        self.leg_length_m = float(leg_length_m)
        self.mission = Mission(cfg)
        n = 2 * band_stations + len(VEHICLE_FEATURES)
        self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._last: MissionObservation | None = None

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        # A given seed is the mission's run.seed; otherwise the env's generator draws one (Gymnasium's rule).
        mission_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
        obs = self.mission.reset(seed=mission_seed)
        self._last = obs
        self._observed = np.zeros((0, 2))  # main-pass exposed arc intervals seen so far (truth side)
        self._numerator_m = 0.0
        info = {"mission_seed": mission_seed, "planner_action": self.planner_action(obs), "t_s": obs.t_s}
        return self._features(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._last is None:
            raise RuntimeError("CableSearchEnv.step before reset")
        a = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        command = self.action_to_command(a, self._last)
        numerator_before = self._numerator_m
        frames = 0
        for _ in range(self.action_repeat):
            res = self.mission.step(command)
            frames += 1
            self._last = res.observation
            if not res.returning and len(res.seen_m):
                self._observed = union_intervals(np.vstack([self._observed, res.seen_m]))
            if res.done:
                break
        obs = res.observation
        first = self.mission.log.first_observation_m
        if first is not None:
            numerator = total_length(intersect_intervals(self._observed, [[first, self.mission.route.length_m]]))
        else:
            numerator = 0.0
        terms = {
            "observed_m": float(numerator - numerator_before),
            "time_cost_m": -self.time_cost_m_per_s * self.mission.frame_dt_s * frames,
        }
        self._numerator_m = numerator
        reward = float(sum(terms.values()))
        info = {
            "reward_terms": terms,
            "planner_action": self.planner_action(obs),
            "t_s": obs.t_s,
            "mode": obs.mode,
            "end_status": res.end_status,
            "eq3_numerator_m": numerator,
            "frames": frames,
        }
        return self._features(obs), reward, bool(res.terminated), bool(res.truncated), info

    def close(self) -> None:
        self.mission.close()

    # ------------------------------------------------------------------ mapping
    def _band(self, obs: MissionObservation, along_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean normal [m] and vehicle-relative 3-sigma bound [m] at `along_m`."""
        post = obs.posterior
        return np.interp(along_m, post.along_m, post.normal_mean_m), np.interp(
            along_m, post.along_m, post.bound_3sigma_m
        )

    def _nav_an(self, obs: MissionObservation) -> np.ndarray:
        return self.mission.prior.frame.to_cable(np.asarray(obs.nav.position_enu_m[:2], float))

    def _features(self, obs: MissionObservation) -> np.ndarray:
        m = self.mission
        an = self._nav_an(obs)
        mean, bound = self._band(obs, an[0] + self.offsets_m)
        rel_heading = obs.nav.heading_rad - m.prior.frame.bearing_rad
        span = max(m.along_end_m - m.along_start_m, 1e-9)
        vehicle = (
            (an[0] - m.along_start_m) / span,
            an[1],
            np.cos(rel_heading),
            np.sin(rel_heading),
            obs.nav.altitude_m,
            obs.nav.velocity_body_mps[0],
            np.sqrt(max(float(np.trace(obs.nav.position_cov_m2)), 0.0)),
            float(obs.detection is not None),
            obs.t_s / m.time_limit_s,
        )
        return np.concatenate([mean - an[1], bound, np.asarray(vehicle, float)]).astype(np.float32)

    def action_to_command(self, action: float, obs: MissionObservation) -> PlanCommand:
        """The guidance leg of `action` from the vehicle's estimated position (see the module docstring)."""
        heading = self.mission.prior.frame.bearing_rad + float(action) * np.pi
        start = np.asarray(obs.nav.position_enu_m[:2], float)
        end = start + self.leg_length_m * np.array([np.cos(heading), np.sin(heading)])
        return PlanCommand(start, end, obs.mode)

    def planner_action(self, obs: MissionObservation) -> np.ndarray:
        """The planner's next leg as an action: the heading from the vehicle to its end; 0 when it proposes none."""
        cmd = obs.planner_command
        if cmd is None:
            return np.zeros(1, np.float32)
        d = np.asarray(cmd.end_xy_enu_m, float) - np.asarray(obs.nav.position_enu_m[:2], float)
        rel = np.arctan2(d[1], d[0]) - self.mission.prior.frame.bearing_rad
        return np.array([wrap_angle(rel) / np.pi], np.float32)  # wrapped to (-1, 1]
