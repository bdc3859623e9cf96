"""The native vector environment as a Stable-Baselines3 ``VecEnv`` (``docs/environments.md``).

SB3 trains on its own ``VecEnv`` interface, not gymnasium's vector API, and resets an
environment in the step that ends it (its final observation in
``infos[i]["terminal_observation"]``). :class:`SB3VecEnv` steps the batch of a
:class:`~v2sf_sim.envs.vector.FishVectorEnv` (every copy in one compiled call) that way::

    from stable_baselines3 import PPO
    from v2sf_sim.envs.vector import FishVectorEnv
    from v2sf_sim.sb3_vec_env import SB3VecEnv

    env = SB3VecEnv(FishVectorEnv("trajectory_following", num_envs=16, fish_id="catfish_001"))
    PPO("MlpPolicy", env).learn(100_000)

Needs Stable-Baselines3 (``pip install "video2swimfish[importers]"``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from v2sf_sim.envs.vector import FishVectorEnv

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError('v2sf_sim.sb3_vec_env needs Stable-Baselines3: pip install "video2swimfish[importers]"') from exc


class SB3VecEnv(VecEnv):
    """``vector_env``'s copies as an SB3 ``VecEnv``: same-step resets, per-env info dicts."""

    def __init__(self, vector_env: FishVectorEnv) -> None:
        self.vector_env, self.batch = vector_env, vector_env.batch
        super().__init__(vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space)
        self._actions: np.ndarray | None = None
        self._rng = np.random.default_rng()

    def reset(self) -> np.ndarray:
        """(num_envs, obs) first observations of freshly drawn episodes (seeded by ``seed()`` if called)."""
        seed = self._seeds[0]
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        observation, info = self.vector_env.reset(seed=seed)
        spec = info["observation_spec"]
        self.reset_infos = [{"observation_spec": spec} for _ in range(self.num_envs)]
        self._reset_seeds()
        return observation

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs, -1)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Observations (after same-step resets), rewards, dones, per-env infos."""
        reward, terminated, truncated, blowup, completed = self.batch.step(self._actions)
        observation = self.batch.observe()
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{"blowup": bool(blowup[i]), "completed": bool(completed[i]),
                                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
                                       for i in range(self.num_envs)]
        for index in np.flatnonzero(done):
            infos[index]["terminal_observation"] = observation[index].copy()
            self.batch.reset_env(int(index), int(self._rng.integers(self.batch.n_episodes)))
        if done.any():
            observation = self.batch.observe()
        return observation, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.vector_env.close()

    def _indices(self, indices: Any) -> Sequence[int]:
        return range(self.num_envs) if indices is None else [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.vector_env, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.vector_env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        return [getattr(self.vector_env, method_name)(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
