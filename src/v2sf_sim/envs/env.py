"""The benchmark's tasks as gymnasium environments (one fish, one environment).

Every registered task (:mod:`v2sf_sim.tasks`: ``V2SF/TrajectoryFollowing-v0`` for Task 1,
``V2SF/FreeSwim-v0`` for Task 2) is registered with gymnasium on import of ``v2sf_sim``::

    import gymnasium as gym
    import v2sf_sim  # registers the environments

    env = gym.make("V2SF/TrajectoryFollowing-v0", fish_id="catfish_001", action_space="blm",
                   source="data/dataset", hydrodynamics="panel")
    observation, info = env.reset(seed=0)          # info["observation_spec"]: the layout
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())

Each task's docstring is its spec (description, action space, observation space, rewards,
starting state, episode end, arguments, version history). ``reset(seed=...,
options={"episode": k})`` starts episode ``k`` of the task's pool (default: one drawn from
``seed``): the fish's fixed benchmark episodes, or with ``episodes="training"`` its
training starts, which never share a frame with a benchmark episode. Every step's ``info`` holds what the evaluator scores:
``curvature`` (20 stations, kappa*BL, by the video's estimator), ``position_bl``,
``heading_rad``, ``phase_bl``, ``t_s``, ``speed_guard_steps``, ``blowup``, ``completed``
and the reward's terms, ``reward_terms``.

## Arguments

| argument | values | default |
|---|---|---|
| `fish_id` | a fish of the dataset with an asset | the task's first benchmark fish |
| `action_space` | `blm`, `joint`, `cpg` | `blm` |
| `source` | dataset folder, hub repo id, `"hub"`, or None for the embedded default set | None |
| `hydrodynamics` | `panel`, `reactive` (experimental), `inertia_box` (`docs/simulation.md`) | `panel` |
| `joint_dofs` | `lateral` (yaw hinges) or `all` (yaw, pitch, roll of every joint), `joint` only | `lateral` |
| `preset` | the task's own preset (Task 1: `TaskPreset`; its reward variants: `REWARD_VARIANTS`) | the task's default |
| `episodes` | `benchmark` (the fish's fixed benchmark episodes) or `training` (every valid start in its training segment, held apart from them: `v2sf_data.episodes`) | `benchmark` |
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np

from v2sf_sim.envs.arguments import EnvArguments
from v2sf_sim.envs.batch import FishBatch


class FishEnv(gym.Env[np.ndarray, np.ndarray]):
    """One environment of the registered task ``task`` (its spec: the task's docstring, :mod:`v2sf_sim.tasks`;
    keyword arguments: :class:`~v2sf_sim.envs.arguments.EnvArguments`)."""

    metadata = {"render_modes": []}

    def __init__(self, task: str, **keywords: Any) -> None:
        arguments = EnvArguments.from_keywords(f"the {task} environment", keywords)
        self.batch = FishBatch(task, arguments.fish_id, arguments.action_space, arguments.source,
                               arguments.hydrodynamics, n_envs=1, joint_dofs=arguments.joint_dofs,
                               preset=arguments.preset, episodes=arguments.episodes)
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
        info = self.batch.info()
        terms = info.pop("reward_terms")
        return {**{key: value[0].copy() if value.ndim > 1 else value[0].item() for key, value in info.items()},
                "reward_terms": {name: float(term[0]) for name, term in terms.items()}}

    def close(self) -> None:
        self.batch.close()

