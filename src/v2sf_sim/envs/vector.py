"""A native vector environment: ``n`` copies of one fish stepped as one batch.

The same task code as the single environment (:class:`~v2sf_sim.envs.batch.FishBatch`),
with the simulator's thread pool stepping the batch. Autoreset follows gymnasium's
default (next step): the step after an episode ends resets that environment and returns
its first observation with reward 0. ``info`` holds arrays over the batch.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from v2sf_sim.envs.arguments import EnvArguments
from v2sf_sim.envs.batch import FishBatch


class FishVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` environments of ``task`` on one fish, the simulator's batch split over ``threads`` (default:
    every core); the other keyword arguments are exactly the single environment's
    (:class:`~v2sf_sim.envs.arguments.EnvArguments`)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, task: str, num_envs: int = 16, threads: int | None = None, **keywords: Any) -> None:
        arguments = EnvArguments.from_keywords(f"the {task} vector environment", keywords)
        self.batch = FishBatch(task, arguments.fish_id, arguments.action_space, arguments.source,
                               arguments.hydrodynamics, num_envs, threads, arguments.joint_dofs, arguments.preset,
                               arguments.episodes)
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

