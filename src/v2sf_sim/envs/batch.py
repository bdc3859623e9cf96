"""The two benchmark tasks on a batch of environments of one fish.

:class:`FishBatch` is the one implementation behind the single environment
(:mod:`v2sf_sim.envs.env`) and the native vector environment
(:mod:`v2sf_sim.envs.vector`): a simulator batch, a controller, and the task's
per-environment state as arrays. Everything it observes is relative to the fish: body
lengths, its own reset pose, its own BLM bounds.

Episodes start from a real frame of the fish (the first frame of one of its fixed
``windows``): the body is bent to that frame's curvature (decoded by the fish's
calibration), placed at the origin heading along +x, and given the real centroid
velocity. Both tasks' references are the fish's own 30 Hz path from that frame on,
re-rooted so that its start and heading coincide with the reset pose.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from loaders import list_fish
from v2sf_data.contracts import CONTROL_DT_S, EPISODE_FRAMES, TASKS, TRAJECTORY_FOLLOWING
from v2sf_data.midline import midline_heading
from v2sf_sim.assets.export import MJCF_FILE
from v2sf_sim.calibration import CALIBRATION_FILE, Calibration, calibrate, joint_decoder
from v2sf_sim.controllers import ACTION_SPACES, BLMController, CPGController, JointController
from v2sf_sim.envs.observation import ObservationField, observation_fields, spec_of
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS
from v2sf_sim.physics import PAPER_PHYSICS, FishModel, load_fish_model
from v2sf_sim.simulator import BodyState, FishSimulator
from v2sf_sim.twin import FishTwin, load_twin


@dataclass(frozen=True)
class TaskPreset:
    """The benchmark's task rules, in body lengths and seconds."""

    lookahead_bl: float = 0.3
    """Task 1 target: this far ahead of the phase along the path."""
    completion_radius_bl: float = 0.5
    """Task 1 completes when the phase reaches the path's end within this distance of it."""
    timeout_s: float = 60.0
    """Task 1 ends (truncated) after this long."""
    reward_distance: float = 1.0
    """Weight of -distance to the look-ahead point (BL) ..."""
    reward_heading: float = 0.5
    """... of the cosine between the heading and the path direction there ..."""
    reward_progress: float = 10.0
    """... and of the phase gained this step (BL)."""


BENCHMARK_TASKS = TaskPreset()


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


def _rotation(angle: np.ndarray) -> np.ndarray:
    """(..., 2, 2) rotations by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _quaternion_z(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


class FishBatch:
    """``n_envs`` environments of task ``task`` on fish ``fish_id``."""

    def __init__(self, task: str, fish_id: str | None = None, action_space: str = "blm",
                 source: str | os.PathLike | None = None, hydrodynamics: str = DEFAULT_HYDRODYNAMICS,
                 n_envs: int = 1, threads: int | None = None, joint_dofs: str = "lateral",
                 preset: TaskPreset = BENCHMARK_TASKS) -> None:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        if action_space not in ACTION_SPACES:
            raise ValueError(f"unknown action_space {action_space!r}; choose one of {', '.join(ACTION_SPACES)}")
        if fish_id is None:
            candidates = list_fish(source=source, task=task) or list_fish(source=source)
            fish_id = candidates[0].fish_id
        self.task, self.action_space_name, self.preset = task, action_space, preset
        self.twin: FishTwin = load_twin(fish_id, source)
        self.episode_starts = self.twin.episode_starts[task]
        if not len(self.episode_starts):
            raise ValueError(f"{fish_id} has no {task} episodes in the dataset's windows config")
        asset_dir = self.twin.require_asset()
        self.sim = FishSimulator(asset_dir, n_envs, hydrodynamics, PAPER_PHYSICS, threads)
        self.fish: FishModel = self.sim.fish
        self.calibration = fish_calibration(asset_dir)
        self.decoder = joint_decoder(self.calibration.phi)
        blm = self.twin.record.blm
        self.blm = blm
        if action_space == "blm":
            self.controller = BLMController(blm, n_envs)
        elif action_space == "cpg":
            self.controller = CPGController(self.twin.cpg, n_envs)
        else:
            self.controller = JointController(self.fish, n_envs, joint_dofs)
        self.fields: list[ObservationField] = observation_fields(task, self.fish.n_bones - 1,
                                                                 self.controller.state().shape[1], blm.n_modes)
        size = sum(field.size for field in self.fields)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.controller.action_size,), np.float32)
        self.observation_spec = spec_of(task, self.fields, self.action_space_name, self.controller.action_size)
        self._length = self.fish.body_length_m
        self.timeout_steps = round(preset.timeout_s / CONTROL_DT_S) if task == TRAJECTORY_FOLLOWING else EPISODE_FRAMES
        self.reference = np.zeros((n_envs, EPISODE_FRAMES, 2))
        """(n_envs, 150, 2) the real path from the reset frame on, re-rooted at the reset pose (m)."""
        self.reference_arc = np.zeros((n_envs, EPISODE_FRAMES))
        self.phase = np.zeros(n_envs)
        """(n_envs,) arc length (m) of the reference point nearest the fish."""
        self.steps = np.zeros(n_envs, int)
        self.episode = np.zeros(n_envs, int)
        self.state: BodyState = self.sim.body_state()
        self.target = np.zeros((n_envs, 2))
        """(n_envs, 2) Task 1's look-ahead point (m, episode frame)."""
        self.target_direction = np.zeros(n_envs)
        """(n_envs,) the path's direction there (rad)."""
        self._nearest = np.zeros(n_envs, int)

    @property
    def n_envs(self) -> int:
        return self.sim.n_envs

    @property
    def n_episodes(self) -> int:
        return len(self.episode_starts)

    def close(self) -> None:
        self.sim.close()

    # -- reset ---------------------------------------------------------------------------
    def _start_curvature(self, frame: int) -> np.ndarray:
        kappa = self.twin.curvature[frame]
        if not np.isfinite(kappa).all():  # a window of Task 1 needs the path, not every frame clean
            clean = np.flatnonzero(self.twin.clean)
            kappa = self.twin.curvature[clean[np.argmin(np.abs(clean - frame))]] if len(clean) else self.blm.mean
        return kappa

    def _lateral_ctrl(self, kappa: np.ndarray) -> np.ndarray:
        """(n, nu) hinge targets bending the body to ``kappa (n, 20)``."""
        ctrl = np.zeros((len(kappa), self.fish.model.nu))
        limit = self.fish.joint_range_rad
        ctrl[:, self.fish.lateral_actuators] = np.clip(kappa @ self.decoder.T, -limit, limit)
        return ctrl

    def reset_env(self, index: int, episode: int) -> None:
        """Start environment ``index`` on the fish's episode ``episode`` of this task."""
        if not 0 <= episode < self.n_episodes:
            raise ValueError(f"episode must be in [0, {self.n_episodes}) for {self.twin.fish_id} {self.task}, got {episode}")
        frame = int(self.episode_starts[episode])
        kappa = self._start_curvature(frame)
        ctrl = self._lateral_ctrl(kappa[None])[0]
        model, data = self.fish.model, self.sim.data[index]
        qpos = model.qpos0.copy()
        dof_to_qpos = model.jnt_qposadr[self.fish.yaw_joint_ids]
        qpos[dof_to_qpos] = ctrl[self.fish.lateral_actuators]
        self.sim.reset(index, qpos)
        heading = float(midline_heading(self.fish.midline(data)))
        quaternion = np.empty(4)
        mujoco.mju_mulQuat(quaternion, _quaternion_z(-heading), qpos[3:7])
        qpos[3:7] = quaternion
        self.sim.reset(index, qpos)
        qpos[:2] -= data.subtree_com[self.fish.bone_body_ids[0], :2]
        xy, psi = self.twin.xy_m, self.twin.heading_rad
        end = min(frame + EPISODE_FRAMES, len(xy))
        path = xy[frame:end] - xy[frame]
        path = np.vstack([path, np.repeat(path[-1:], EPISODE_FRAMES - len(path), axis=0)])
        rotation = _rotation(-psi[frame])
        path = np.nan_to_num(path @ rotation.T)
        qvel = np.zeros(model.nv)
        qvel[:2] = (path[1] - path[0]) / CONTROL_DT_S
        self.sim.reset(index, qpos, qvel)
        self.reference[index] = path
        self.reference_arc[index] = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        self.phase[index] = 0.0
        self.steps[index] = 0
        self.episode[index] = episode
        if isinstance(self.controller, JointController):
            self.controller.reset(index, ctrl)
        else:
            self.controller.reset(index, kappa)
        self._read_state()

    # -- step ----------------------------------------------------------------------------
    def step(self, action: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance the ``active`` environments by one control step with ``action (n_envs, k)``.

        Returns reward, terminated, truncated, blowup and completed, each (n_envs,)."""
        active = np.ones(self.n_envs, bool) if active is None else active
        action = np.asarray(action, dtype=float).reshape(self.n_envs, self.controller.action_size)
        if not np.isfinite(action).all():
            raise ValueError("action contains NaN or infinite values")
        previous_phase = self.phase.copy()
        if isinstance(self.controller, JointController):
            ctrl = self.controller.step(action)
        else:
            ctrl = self._lateral_ctrl(self.controller.step(action))
        blowup = self.sim.step(ctrl, active) & active
        self._read_state(keep=blowup)
        self.steps += active
        reward = np.zeros(self.n_envs)
        completed = np.zeros(self.n_envs, bool)
        if self.task == TRAJECTORY_FOLLOWING:
            reward, completed = self._follow(previous_phase)
        completed &= active & ~blowup
        terminated = (blowup | completed) & active
        truncated = (self.steps >= self.timeout_steps) & active & ~terminated
        return reward * active, terminated, truncated, blowup, completed

    def _read_state(self, keep: np.ndarray | None = None) -> None:
        """Read the bodies (environments in ``keep``, blown up, keep their last finite state), then the
        phase and the look-ahead point."""
        state = self.sim.body_state()
        if keep is not None and keep.any():
            state = BodyState(**{name: np.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), getattr(self.state, name), new)
                                 for name, new in vars(state).items()})
        self.state = state
        distance = np.linalg.norm(self.reference - state.position[:, None, :], axis=2)
        self._nearest = np.argmin(distance, axis=1)
        self.phase = self.reference_arc[np.arange(self.n_envs), self._nearest]
        self.target, self.target_direction = self.reference_point(self.phase + self.preset.lookahead_bl * self._length)

    def _follow(self, previous_phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        preset, length, state = self.preset, self._length, self.state
        to_target = np.linalg.norm(self.target - state.position, axis=1) / length
        alignment = np.cos(state.heading - self.target_direction)
        progress = (self.phase - previous_phase) / length
        reward = -preset.reward_distance * to_target + preset.reward_heading * alignment + preset.reward_progress * progress
        completed = (self._nearest == EPISODE_FRAMES - 1) & (
            np.linalg.norm(self.reference[:, -1] - state.position, axis=1) <= preset.completion_radius_bl * length)
        return reward, completed

    def reference_point(self, arc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reference point at arc length ``arc (n_envs,)`` (m, clipped to the path) and the direction (rad)
        of the path segment it lies on: (n_envs, 2), (n_envs,)."""
        along = self.reference_arc
        arc = np.clip(arc, 0.0, along[:, -1])
        upper = np.clip((along < arc[:, None]).sum(axis=1), 1, EPISODE_FRAMES - 1)
        rows = np.arange(self.n_envs)
        start, end = along[rows, upper - 1], along[rows, upper]
        weight = np.divide(arc - start, end - start, out=np.zeros_like(arc), where=end > start)
        segment = self.reference[rows, upper] - self.reference[rows, upper - 1]
        return self.reference[rows, upper - 1] + weight[:, None] * segment, np.arctan2(segment[:, 1], segment[:, 0])

    # -- observation ---------------------------------------------------------------------
    def observe(self) -> np.ndarray:
        """(n_envs, obs) float32, field by field as :attr:`fields` lists them."""
        length, state = self._length, self.state
        lateral = state.lateral / self.fish.joint_range_rad
        if self.task == TRAJECTORY_FOLLOWING:
            to_body = _rotation(-state.heading)
            error = self.target_direction - state.heading
            parts = [np.einsum("nij,nj->ni", to_body, self.target - state.position) / length,
                     np.column_stack([np.cos(error), np.sin(error)]),
                     np.einsum("nij,nj->ni", to_body, state.velocity) / length, state.yaw_rate[:, None],
                     (self.phase / np.maximum(self.reference_arc[:, -1], 1e-12))[:, None]]
        else:
            coefficients = self.blm.encode(np.nan_to_num(state.curvature)) / np.maximum(self.blm.a_max, 1e-12)
            parts = [state.position / length, state.velocity / length,
                     np.column_stack([np.cos(state.heading), np.sin(state.heading)]), state.yaw_rate[:, None],
                     coefficients]
        observation = np.concatenate(parts + [lateral, self.controller.state()], axis=1)
        return np.nan_to_num(observation, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)

    def info(self) -> dict[str, np.ndarray]:
        """What the evaluator scores from, as arrays over the batch (lengths in BL, episode frame);
        ``speed_guard_steps``: MuJoCo steps of the last control step at which the fluid model's runaway
        guard bound (0 in normal swimming)."""
        state = self.state
        return {"speed_guard_steps": self.sim.guard_steps.copy(), "curvature": state.curvature.copy(),
                "position_bl": state.position / self._length,
                "heading_rad": state.heading.copy(), "phase_bl": self.phase / self._length,
                "t_s": self.steps * CONTROL_DT_S, "episode_index": self.episode.copy()}
