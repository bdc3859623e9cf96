"""The plumbing behind every environment: a batch of environments of one fish on one task.

:class:`FishBatch` is the one implementation behind the single environment
(:mod:`v2sf_sim.envs.env`) and the native vector environment
(:mod:`v2sf_sim.envs.vector`): a simulator batch, a controller (:mod:`v2sf_sim.controllers`)
and a task (:mod:`v2sf_sim.tasks`), which owns the episode's start, reference, observation
fields, reward terms and ending. The batch steps them together and assembles what the
task declares.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import gymnasium as gym
import numpy as np

from loaders import list_fish
from v2sf_data.contracts import CONTROL_DT_S
from v2sf_data.episodes import BENCHMARK_POOL, check_episode_pool
from v2sf_data.midline import midline_heading
from v2sf_sim.assets.export import MJCF_FILE
from v2sf_sim.calibration import CALIBRATION_FILE, Calibration, calibrate, joint_decoder
from v2sf_sim.controllers import ControllerInputs, CurvatureDecoder, StartingShape, check_action_space, make_controller
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS
from v2sf_sim.physics import PAPER_PHYSICS, FishModel, load_fish_model
from v2sf_sim.simulator import BodyState, FishSimulator
from v2sf_sim.tasks import task_type
from v2sf_sim.tasks.task import Dimensions, ObservationField, Observable, Task, spec_of
from v2sf_sim.tasks.trajectory_following import BENCHMARK_TASKS, TaskPreset
from v2sf_sim.twin import FishTwin, load_twin

__all__ = ["BENCHMARK_TASKS", "FishBatch", "TaskPreset", "fish_calibration"]


@lru_cache(maxsize=32)
def _calibration(asset_dir: Path, mtime: float) -> Calibration:
    return calibrate(load_fish_model(asset_dir))


def fish_calibration(asset_dir: str | os.PathLike) -> Calibration:
    """The fish's Phi: the asset's ``calibration.json`` (written by the build), else identified now
    (cached per process, renewed when the MJCF changes)."""
    path = Path(asset_dir)
    if (path / CALIBRATION_FILE).is_file():
        return Calibration.load(path / CALIBRATION_FILE)
    return _calibration(path, (path / MJCF_FILE).stat().st_mtime)


class FishBatch:
    """``n_envs`` environments of task ``task`` on fish ``fish_id``; ``preset``: the task's own (None: its default);
    ``episodes``: the pool the episodes start from (``benchmark`` or ``training``,
    :meth:`~v2sf_sim.twin.FishTwin.episode_pool`); ``simulator``: what steps the fish, called as
    ``FishSimulator(asset_dir, n_envs, hydrodynamics, preset, threads)`` (the ROV case study passes one whose
    model holds the vehicle too)."""

    def __init__(self, task: str, fish_id: str | None = None, action_space: str = "blm",
                 source: str | os.PathLike | None = None, hydrodynamics: str = DEFAULT_HYDRODYNAMICS,
                 n_envs: int = 1, threads: int | None = None, joint_dofs: str = "lateral",
                 preset: object | None = None, episodes: str = BENCHMARK_POOL,
                 simulator: Callable[..., FishSimulator] = FishSimulator) -> None:
        rules = task_type(task)
        check_action_space(action_space)
        check_episode_pool(episodes)
        if fish_id is None:
            candidates = list_fish(source=source, task=rules.episodes_of) or list_fish(source=source)
            fish_id = candidates[0].fish_id
        self.task_name, self.action_space_name = task, action_space
        self.twin: FishTwin = load_twin(fish_id, source)
        self.episodes = episodes
        self.episode_starts: np.ndarray = self.twin.episode_pool(rules.episodes_of, episodes)
        """(n_episodes,) the start frame of each episode of the chosen pool, by episode index."""
        asset_dir = self.twin.require_asset()
        self.sim = simulator(asset_dir, n_envs, hydrodynamics, PAPER_PHYSICS, threads)
        self.fish: FishModel = self.sim.fish
        self.calibration = fish_calibration(asset_dir)
        self.decode = CurvatureDecoder(self.fish, joint_decoder(self.calibration.phi))
        self.blm = self.twin.record.blm
        self.controller = make_controller(action_space, ControllerInputs(
            self.fish, n_envs, self.decode, self.blm, lambda: self.twin.cpg, joint_dofs, self.twin.full_blm))
        self.task: Task = rules(n_envs, self.fish.body_length_m, preset)
        dimensions = Dimensions(self.fish.n_bones - 1, self.controller.state().shape[1], self.blm.n_modes)
        self.observables: tuple[Observable, ...] = self.task.observables()
        self.fields = [ObservationField(o.name, o.size_for(dimensions), o.unit, o.description) for o in self.observables]
        size = sum(field.size for field in self.fields)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.controller.action_size,), np.float32)
        self.observation_spec = spec_of(task, self.fields, action_space, self.controller.action_size)
        self.timeout_steps = self.task.time_limit_steps
        self.steps = np.zeros(n_envs, int)
        self.episode = np.zeros(n_envs, int)
        self.state: BodyState = self.sim.body_state()
        self.reward_terms: dict[str, np.ndarray] = {}
        """The last step's reward terms, each (n_envs,)."""

    @property
    def n_envs(self) -> int:
        return self.sim.n_envs

    @property
    def n_episodes(self) -> int:
        return len(self.episode_starts)

    @property
    def reference(self) -> np.ndarray:
        """(n_envs, 150, 2) the task's reference path (m, episode frame)."""
        return self.task.reference

    @property
    def reference_arc(self) -> np.ndarray:
        return self.task.reference_arc

    @property
    def phase(self) -> np.ndarray:
        """(n_envs,) progress along the reference (m; 0 for a task that does not follow it)."""
        return self.task.phase

    def close(self) -> None:
        self.sim.close()

    # -- reset ---------------------------------------------------------------------------
    def _start_curvature(self, frame: int) -> np.ndarray:
        kappa = self.twin.curvature[frame]
        if not np.isfinite(kappa).all():  # a window of Task 1 needs the path, not every frame clean
            clean = np.flatnonzero(self.twin.clean)
            kappa = self.twin.curvature[clean[np.argmin(np.abs(clean - frame))]] if len(clean) else self.blm.mean
        return kappa

    def start_body(self, index: int, frame: int, velocity_xy: np.ndarray) -> None:
        """Put environment ``index``'s body in the shape of the fish's frame ``frame`` (decoded by its
        calibration), its centre of mass at the origin and its midline heading along +x, gliding at
        ``velocity_xy (2,)`` (m/s); the controller starts from the same shape."""
        kappa = self._start_curvature(frame)
        ctrl = self.decode(kappa[None])[0]
        qpos = self.fish.bent_pose(ctrl[self.fish.lateral_actuators])
        self.sim.reset(index, qpos)
        data = self.sim.data[index]
        self.fish.turned(qpos, -float(midline_heading(self.fish.midline(data))))
        self.sim.reset(index, qpos)
        self.fish.shifted(qpos, -self.fish.com_xy(data))
        self.sim.reset(index, qpos, self.fish.gliding(velocity_xy))
        self.controller.reset(index, StartingShape(kappa, ctrl))

    def reset_env(self, index: int, episode: int) -> None:
        """Start environment ``index`` on the fish's episode ``episode`` of this task."""
        if not 0 <= episode < self.n_episodes:
            raise ValueError(f"episode must be in [0, {self.n_episodes}) for {self.twin.fish_id} {self.task_name} "
                             f"({self.episodes} episodes), got {episode}")
        self.task.initialize_episode(self, index, int(self.episode_starts[episode]))
        self.steps[index] = 0
        self.episode[index] = episode
        self._read_state()

    # -- step ----------------------------------------------------------------------------
    def step(self, action: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance the ``active`` environments by one control step with ``action (n_envs, k)``.

        Returns reward, terminated, truncated, blowup and completed, each (n_envs,); the reward's terms
        are in :attr:`reward_terms`."""
        active = np.ones(self.n_envs, bool) if active is None else active
        action = np.asarray(action, dtype=float).reshape(self.n_envs, self.controller.action_size)
        if not np.isfinite(action).all():
            raise ValueError("action contains NaN or infinite values")
        previous_phase = self.task.phase.copy()
        blowup = self.sim.step(self.controller.step(action), active) & active
        self._read_state(keep=blowup)
        self.steps += active
        self.reward_terms = {name: term * active for name, term in self.task.reward_terms(self.state, previous_phase).items()}
        reward = sum(self.reward_terms.values(), np.zeros(self.n_envs))
        completed = self.task.completed(self.state, blowup) & active
        terminated = (blowup | completed) & active
        truncated = (self.steps >= self.timeout_steps) & active & ~terminated
        return reward, terminated, truncated, blowup, completed

    def _read_state(self, keep: np.ndarray | None = None) -> None:
        """Read the bodies (environments in ``keep``, blown up, keep their last finite state), then let the task
        follow."""
        state = self.sim.body_state()
        if keep is not None and keep.any():
            state = BodyState(**{name: np.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), getattr(self.state, name), new)
                                 for name, new in vars(state).items()})
        self.state = state
        self.task.after_step(state)

    # -- observation ---------------------------------------------------------------------
    def observe(self) -> np.ndarray:
        """(n_envs, obs) float32: the task's observables in their declared order and sizes."""
        parts = []
        for observable, field in zip(self.observables, self.fields):
            part = observable.compute(self)
            if part.shape != (self.n_envs, field.size):
                raise RuntimeError(f"observation field {field.name!r} of {self.task_name} computed shape {part.shape}, "
                                   f"declared ({self.n_envs}, {field.size})")
            parts.append(part)
        observation = np.concatenate(parts, axis=1)
        return np.nan_to_num(observation, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)

    def info(self) -> dict[str, object]:
        """What the evaluator scores from, as arrays over the batch (lengths in BL, episode frame);
        ``speed_guard_steps``: MuJoCo steps of the last control step at which the fluid model's runaway
        guard bound (0 in normal swimming); ``reward_terms``: the last step's reward by term."""
        state, length = self.state, self.fish.body_length_m
        return {"speed_guard_steps": self.sim.guard_steps.copy(), "curvature": state.curvature.copy(),
                "position_bl": state.position / length,
                "heading_rad": state.heading.copy(), "phase_bl": self.task.phase / length,
                "t_s": self.steps * CONTROL_DT_S, "episode_index": self.episode.copy(),
                "reward_terms": {name: term.copy() for name, term in self.reward_terms.items()}}
