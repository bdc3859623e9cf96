"""The benchmark's tasks as gymnasium environments (one fish, one environment).

``V2SF/TrajectoryFollowing-v0`` (Task 1) and ``V2SF/FreeSwim-v0`` (Task 2), registered
on import of ``v2sf_sim``::

    import gymnasium as gym
    import v2sf_sim  # registers the environments

    env = gym.make("V2SF/TrajectoryFollowing-v0", fish_id="catfish_001", action_space="blm",
                   source="data/dataset", hydrodynamics="panel")
    observation, info = env.reset(seed=0)          # info["observation_spec"]: the layout
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())

``reset(seed=..., options={"episode": k})`` starts the fish's fixed episode ``k`` of the
task (default: one drawn from ``seed``). Every step's ``info`` holds what the evaluator
scores: ``curvature`` (20 stations, kappa*BL, by the video's estimator),
``position_bl``, ``heading_rad``, ``phase_bl``, ``t_s``, ``speed_guard_steps``, ``blowup`` and ``completed``.
"""

from __future__ import annotations

import copy
import os
from typing import Any

import gymnasium as gym
import numpy as np

from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_sim.envs.batch import BENCHMARK_TASKS, FishBatch, TaskPreset
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS


class FishEnv(gym.Env[np.ndarray, np.ndarray]):
    """One environment of ``task`` (see the module docstring for the keyword arguments)."""

    metadata = {"render_modes": []}

    def __init__(self, task: str, fish_id: str | None = None, action_space: str = "blm",
                 source: str | os.PathLike | None = None, hydrodynamics: str = DEFAULT_HYDRODYNAMICS,
                 joint_dofs: str = "lateral", preset: TaskPreset = BENCHMARK_TASKS) -> None:
        self.batch = FishBatch(task, fish_id, action_space, source, hydrodynamics, n_envs=1, joint_dofs=joint_dofs,
                               preset=preset)
        self.observation_space = self.batch.observation_space
        self.action_space = self.batch.action_space
        self.fish_id, self.task = self.batch.twin.fish_id, task

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        episode = (options or {}).get("episode")
        episode = int(self.np_random.integers(self.batch.n_episodes)) if episode is None else int(episode)
        self.batch.reset_env(0, episode)
        info = {**self._info(), "observation_spec": copy.deepcopy(self.batch.observation_spec),
                "reference_path_bl": self.batch.reference[0] / self.batch.fish.body_length_m,
                "start_frame": int(self.batch.episode_starts[episode])}
        return self.batch.observe()[0], info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward, terminated, truncated, blowup, completed = self.batch.step(np.asarray(action)[None])
        info = {**self._info(), "blowup": bool(blowup[0]), "completed": bool(completed[0])}
        return self.batch.observe()[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def _info(self) -> dict[str, Any]:
        return {key: value[0].copy() if value.ndim > 1 else value[0].item() for key, value in self.batch.info().items()}

    def close(self) -> None:
        self.batch.close()


class TrajectoryFollowingEnv(FishEnv):
    """Task 1: follow 5 s of the fish's own path, re-rooted at the reset pose."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(TRAJECTORY_FOLLOWING, **kwargs)


class FreeSwimEnv(FishEnv):
    """Task 2: swim freely for 5 s from a real initial state (no reward)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(FREE_SWIMMING, **kwargs)
