"""Gymnasium environments over the mission step API (optional extra `auvsim[rl]`): `auvsim/CableSearch-v0`."""

from __future__ import annotations

import gymnasium as gym

from auvsim.envs.cable_search import VEHICLE_FEATURES, CableSearchEnv
from auvsim.envs.vector import BatchedVectorEnv, make_vec

ENV_ID = "auvsim/CableSearch-v0"

if ENV_ID not in gym.registry:
    # No max_episode_steps: the mission's own time limit truncates an episode. `gym.make_vec(ENV_ID, n)` builds
    # the batched vector env (as many worker processes as cores); vectorization_mode="async" gives Gymnasium's.
    gym.register(
        ENV_ID,
        entry_point="auvsim.envs.cable_search:CableSearchEnv",
        vector_entry_point="auvsim.envs.vector:make_vec",
    )

__all__ = ["ENV_ID", "VEHICLE_FEATURES", "BatchedVectorEnv", "CableSearchEnv", "make_vec"]
