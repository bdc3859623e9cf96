"""A batch of copies of one fish, stepped together at the control rate.

:class:`FishSimulator` holds one ``MjData`` per environment of one fish model. A control
step sets every environment's actuator targets and advances ``decimation`` physics steps
under the chosen hydrodynamics. Environments are split over a thread pool: the heavy
work of each physics step (``mj_step1``/``mj_step2``, ``mj_step`` and the numba panel
kernel) releases the GIL, so the threads run in parallel. What the tasks read (root pose,
the midline projected to the top view and its curvature by the extractor's own
estimator) is returned as arrays over the batch.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from v2sf_data.contracts import N_STATIONS
from v2sf_data.midline import curvature_of_chains, midline_heading
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, Hydrodynamics, make_hydrodynamics
from v2sf_sim.physics import PAPER_PHYSICS, ROOT_DOF, FishModel, PhysicsPreset, load_fish_model

_BAD_STATE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                       mujoco.mjtWarning.mjWARN_BADQPOS)
"""MuJoCo resets a diverged state silently (and counts a warning): a blow-up all the same."""


class FishSimulator:
    """``n_envs`` copies of the fish of ``asset_dir`` under one hydrodynamics model."""

    def __init__(self, asset_dir: str | os.PathLike, n_envs: int = 1, hydrodynamics: str = DEFAULT_HYDRODYNAMICS,
                 preset: PhysicsPreset = PAPER_PHYSICS, threads: int | None = None) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        self.fish = self._load(asset_dir, preset)
        self.hydrodynamics = self._make_hydrodynamics(hydrodynamics)
        self.model = self.fish.model
        self.preset = preset
        self.data = [mujoco.MjData(self.model) for _ in range(n_envs)]
        self.guard_steps = np.zeros(n_envs, np.int64)
        """(n_envs,) MuJoCo steps of the last control step at which the hydrodynamics' runaway guard bound."""
        for index in range(n_envs):
            self.reset(index)
        threads = min(n_envs, threads or os.cpu_count() or 1)
        self._slices = [range(start, n_envs, threads) for start in range(threads)]
        self._pool = ThreadPoolExecutor(threads, thread_name_prefix="v2sf-sim") if threads > 1 else None

    def _load(self, asset_dir: str | os.PathLike, preset: PhysicsPreset) -> FishModel:
        """The model this simulator steps (a subclass may put more than the fish in it, the fish first)."""
        return load_fish_model(asset_dir, preset)

    def _make_hydrodynamics(self, name: str) -> Hydrodynamics:
        return make_hydrodynamics(name, self.fish)

    def _blown_up(self, data: mujoco.MjData) -> bool:
        """Whether ``data``'s state (finite already) ran away: a fish joint faster than the preset allows."""
        return bool(np.abs(data.qvel[ROOT_DOF:self.fish.nv]).max(initial=0.0) > self.preset.blowup_joint_speed_rad_s)

    @property
    def n_envs(self) -> int:
        return len(self.data)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def reset(self, index: int, qpos: np.ndarray | None = None, qvel: np.ndarray | None = None) -> None:
        """Put environment ``index`` at ``qpos`` (default: rest pose) with ``qvel`` (default: still)."""
        data = self.data[index]
        mujoco.mj_resetData(self.model, data)
        if qpos is not None:
            data.qpos[:] = qpos
        if qvel is not None:
            data.qvel[:] = qvel
        mujoco.mj_forward(self.model, data)

    def _advance(self, indices: range, ctrl: np.ndarray, active: np.ndarray, blowup: np.ndarray) -> None:
        chosen = [index for index in indices if active[index]]
        if not chosen:
            return
        before = {}
        for index in chosen:
            data = self.data[index]
            before[index] = sum(data.warning[w].number for w in _BAD_STATE_WARNINGS)
            data.ctrl[:self.fish.nu] = ctrl[index]
        guarded = self.hydrodynamics.advance([self.data[index] for index in indices], self.preset.decimation,
                                             active[list(indices)])
        self.guard_steps[list(indices)] = guarded
        for index in chosen:
            data = self.data[index]
            after = sum(data.warning[w].number for w in _BAD_STATE_WARNINGS)
            blowup[index] = (after > before[index] or not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())
                             or self._blown_up(data))

    def step(self, ctrl: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """One control step of every ``active`` environment with the fish's actuator targets ``ctrl (n_envs, nu)``
        (rad; ``nu``: the fish's own, :attr:`FishModel.nu`).
        Returns ``(n_envs,)`` bool: the environments that blew up in this step."""
        ctrl = np.asarray(ctrl, dtype=float).reshape(self.n_envs, self.fish.nu)
        active = np.ones(self.n_envs, bool) if active is None else np.asarray(active, bool)
        blowup = np.zeros(self.n_envs, bool)
        if self._pool is None:
            self._advance(range(self.n_envs), ctrl, active, blowup)
        else:
            for future in [self._pool.submit(self._advance, part, ctrl, active, blowup) for part in self._slices]:
                future.result()
        return blowup

    def body_state(self) -> BodyState:
        """What the tasks read of every environment, in one pass."""
        fish, n = self.fish, self.n_envs
        midlines = np.empty((n, fish.n_bones + 1, 2))
        com, velocity, yaw_rate = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        lateral = np.empty((n, fish.n_bones - 1))
        for index, data in enumerate(self.data):
            midlines[index] = fish.midline(data)
            com[index] = fish.com_xy(data)
            velocity[index] = fish.head_velocity_xy(data)
            yaw_rate[index] = fish.yaw_rate(data)
            lateral[index] = fish.lateral_angles(data)
        finite = np.isfinite(midlines).all(axis=(1, 2))
        curvature = np.full((n, N_STATIONS), np.nan)
        if finite.any():
            curvature[finite] = curvature_of_chains(midlines[finite], fish.body_length_m)
        return BodyState(midlines, com, midline_heading(midlines), velocity, yaw_rate, lateral, curvature)


@dataclass(frozen=True)
class BodyState:
    """The planar state of a batch of fish (tank frame, metres, radians)."""

    midline: np.ndarray
    """(n, n_bones + 1, 2) top-view midline: snout, the yaw-hinge anchors, caudal-fin base."""
    position: np.ndarray
    """(n, 2) centre of mass."""
    heading: np.ndarray
    """(n,) the midline's mean tangent, tail to head, as the extractor measures it."""
    velocity: np.ndarray
    """(n, 2) velocity of the head bone (m/s)."""
    yaw_rate: np.ndarray
    """(n,) turning rate of the head bone (rad/s)."""
    lateral: np.ndarray
    """(n, n_bones - 1) yaw-hinge angles (rad), head to tail."""
    curvature: np.ndarray
    """(n, 20) kappa*BL of the midline by the video's estimator (exact points; NaN where the state is not finite)."""
