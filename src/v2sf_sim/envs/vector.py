"""A native vector environment: ``n`` copies of one fish stepped as one batch.

The same task code as the single environment (:class:`~v2sf_sim.envs.batch.FishBatch`),
with the simulator's thread pool stepping the batch. Autoreset follows gymnasium's
default (next step): the step after an episode ends resets that environment and returns
its first observation with reward 0. ``info`` holds arrays over the batch.
"""

from __future__ import annotations

import copy
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS


class FishVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` environments of ``task`` on one fish (keyword arguments as :class:`~v2sf_sim.envs.env.FishEnv`)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, task: str, num_envs: int = 16, fish_id: str | None = None, action_space: str = "blm",
                 source: str | os.PathLike | None = None, hydrodynamics: str = DEFAULT_HYDRODYNAMICS,
                 threads: int | None = None, joint_dofs: str = "lateral", **_: Any) -> None:
        self.batch = FishBatch(task, fish_id, action_space, source, hydrodynamics, num_envs, threads, joint_dofs)
        self.num_envs = num_envs
        self.single_observation_space = self.batch.observation_space
        self.single_action_space = self.batch.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._needs_reset = np.zeros(num_envs, bool)
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        episodes = (options or {}).get("episodes")
        episodes = self._rng.integers(self.batch.n_episodes, size=self.num_envs) if episodes is None else episodes
        for index, episode in enumerate(episodes):
            self.batch.reset_env(index, int(episode))
        self._needs_reset[:] = False
        return self.batch.observe(), {**self.batch.info(), "observation_spec": copy.deepcopy(self.batch.observation_spec)}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        resetting = self._needs_reset.copy()
        for index in np.flatnonzero(resetting):
            self.batch.reset_env(index, int(self._rng.integers(self.batch.n_episodes)))
        reward, terminated, truncated, blowup, completed = self.batch.step(actions, active=~resetting)
        self._needs_reset = terminated | truncated
        info = {**self.batch.info(), "blowup": blowup, "completed": completed}
        return self.batch.observe(), reward.astype(np.float64), terminated, truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()


def trajectory_following_vector(num_envs: int = 16, **kwargs: Any) -> FishVectorEnv:
    """The vector entry point of ``V2SF/TrajectoryFollowing-v0`` (``gym.make_vec(..., vectorization_mode="vector_entry_point")``)."""
    return FishVectorEnv(TRAJECTORY_FOLLOWING, num_envs, **kwargs)


def free_swim_vector(num_envs: int = 16, **kwargs: Any) -> FishVectorEnv:
    """The vector entry point of ``V2SF/FreeSwim-v0``."""
    return FishVectorEnv(FREE_SWIMMING, num_envs, **kwargs)
