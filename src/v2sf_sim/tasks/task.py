"""What every task is made of: its observation fields, its reference, its rules.

A task (:class:`Task`) holds its per-environment state for a batch of environments of
one fish and answers the batch (:class:`~v2sf_sim.envs.batch.FishBatch`, which keeps the
plumbing: simulator, controller, steps) at four points, as dm_control's suite tasks do:
``initialize_episode`` (the body's start and the reference), ``after_step`` (what follows
from the new body state), ``reward_terms`` (named, summed by the batch and reported in
``info["reward_terms"]``) and ``completed``. Its observation is a tuple of
:class:`Observable` fields, each declared with the function that computes it, so the
declaration is the assembly.

Every length a task observes or rewards is in body lengths; the tank frame of an episode
is rooted at the reset pose (origin at the body's centre of mass, +x along its heading).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from v2sf_data.contracts import CONTROL_DT_S, EPISODE_FRAMES
from v2sf_data.planar import arc_length, rotation_2d
from v2sf_sim.simulator import BodyState

if TYPE_CHECKING:
    from v2sf_sim.envs.batch import FishBatch

OBSERVATION_SPEC_VERSION = 1
"""Version of ``info["observation_spec"]``'s layout."""


@dataclass(frozen=True)
class Dimensions:
    """The sizes a fish and its action space give an observation."""

    n_lateral: int
    """Yaw hinges: n_bones - 1."""
    controller_state: int
    """Size of the controller's state (blm: n_modes, cpg: 5, joint: 0)."""
    n_modes: int
    """Modes of the fish's BLM."""


@dataclass(frozen=True)
class Observable:
    """One observation field: its name, size, unit and meaning, and the function that computes it."""

    name: str
    size: int | Callable[[Dimensions], int]
    unit: str
    description: str
    compute: Callable[[FishBatch], np.ndarray]
    """``batch -> (n_envs, size)``."""

    def size_for(self, dimensions: Dimensions) -> int:
        return self.size if isinstance(self.size, int) else self.size(dimensions)


@dataclass(frozen=True)
class ObservationField:
    """An observable as laid out for one fish (what ``observation_spec`` describes)."""

    name: str
    size: int
    unit: str
    description: str


YAW_RATE = Observable("yaw_rate", 1, "rad/s", "turning rate of the head bone", lambda batch: batch.state.yaw_rate[:, None])
LATERAL_ANGLES = Observable(
    "lateral_angles", lambda d: d.n_lateral, "fraction of the joint range",
    "yaw-hinge angles, head to tail, over +-45 deg",
    lambda batch: batch.state.lateral / batch.fish.joint_range_rad)
CONTROLLER_STATE = Observable(
    "controller_state", lambda d: d.controller_state, "",
    "blm: coefficients over a_max; cpg: amplitude scale, frequency and bias within their bounds in [-1, 1], "
    "then sin and cos of the wave phase; joint: none",
    lambda batch: batch.controller.state())
"""Fields the tasks share; every task ends with the body's hinges and the controller's own state."""


def spec_of(task: str, fields: list[ObservationField], action_space: str, action_size: int) -> dict[str, object]:
    """A JSON-ready description of an observation layout and the action it pairs with."""
    start, described = 0, []
    for field in fields:
        described.append({**asdict(field), "start": start})
        start += field.size
    return {"version": OBSERVATION_SPEC_VERSION, "task": task, "size": start, "fields": described,
            "action_space": action_space, "action_size": action_size}


def rerooted_path(xy_m: np.ndarray, heading_rad: np.ndarray, frame: int, n_points: int = EPISODE_FRAMES) -> np.ndarray:
    """(n_points, 2) the fish's own path from ``frame`` on (m), moved and turned so that it starts at the
    origin heading along +x; a recording that ends earlier holds its last point.

    ``xy_m (T, 2)`` and ``heading_rad (T,)`` are the fish's 30 Hz path and heading in the tank frame. A
    missing point (NaN) inside the window is an error, never a point at the origin."""
    xy_m, heading_rad = np.asanyarray(xy_m, dtype=float), np.asanyarray(heading_rad, dtype=float)
    if not 0 <= frame < len(xy_m):
        raise ValueError(f"start frame {frame} is outside the fish's {len(xy_m)} frames")
    end = min(frame + n_points, len(xy_m))
    missing = np.flatnonzero(~np.isfinite(xy_m[frame:end]).all(axis=1))
    if len(missing) or not np.isfinite(heading_rad[frame]):
        where = (f"frames {', '.join(str(frame + k) for k in missing[:5])} have no measured position"
                 if len(missing) else f"frame {frame} has no measured heading")
        raise ValueError(f"the reference path from frame {frame} is incomplete: {where}; an episode may start "
                         f"only where the windows config allows (rebuild the dataset with `v2sf-data build`)")
    path = xy_m[frame:end] - xy_m[frame]
    path = np.vstack([path, np.repeat(path[-1:], n_points - len(path), axis=0)])
    return path @ rotation_2d(-heading_rad[frame]).T


def to_body_frame(vectors: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """(n, 2) ``vectors (n, 2)`` in the frames of headings ``heading_rad (n,)`` (forward, left)."""
    return np.einsum("nij,nj->ni", rotation_2d(-heading_rad), vectors)


class Task:
    """The rules of one task for a batch of ``n_envs`` environments of one fish (subclass per task).

    Subclasses set the class attributes, :meth:`observables` and the rules; the reference (the
    fish's own path from the episode's start frame, re-rooted) and its arc length are common."""

    name: ClassVar[str]
    """The task's name (registry key; for the benchmark's tasks, the dataset's name of it)."""
    env_id: ClassVar[str]
    """The gymnasium id, ``V2SF/Name-vN``."""
    episodes_of: ClassVar[str]
    """The dataset task whose fixed episodes (``windows`` config) and benchmark fish this task uses."""
    scores_completion: ClassVar[bool] = False
    """Whether completion and phase monotonicity score it (a task with a path to reach)."""
    time_limit_s: float = EPISODE_FRAMES * CONTROL_DT_S
    """Episodes are truncated after this long (s)."""
    reward_variants: ClassVar[Mapping[str, object]] = {}
    """The task's named rewards, each as the preset that selects it (empty: one reward, no preset needed)."""

    def __init__(self, n_envs: int, body_length_m: float, preset: object | None = None) -> None:
        if preset is not None:
            raise ValueError(f"{self.name} takes no preset, got {preset!r}")
        self.body_length_m = body_length_m
        self.reference = np.zeros((n_envs, EPISODE_FRAMES, 2))
        """(n_envs, 150, 2) the real path from the reset frame on, re-rooted at the reset pose (m)."""
        self.reference_arc = np.zeros((n_envs, EPISODE_FRAMES))
        """(n_envs, 150) arc length along it (m)."""
        self.phase = np.zeros(n_envs)
        """(n_envs,) progress along the reference (m): the arc length of the nearest point where the task
        follows the path, else 0."""

    @property
    def time_limit_steps(self) -> int:
        return round(self.time_limit_s / CONTROL_DT_S)

    def observables(self) -> tuple[Observable, ...]:
        raise NotImplementedError

    def initialize_episode(self, batch: FishBatch, index: int, frame: int) -> None:
        """Start environment ``index`` from the fish's 30 Hz frame ``frame``: the body bent like the frame, at
        the origin heading along +x with the real velocity there; the reference its own path from there on."""
        path = rerooted_path(batch.twin.xy_m, batch.twin.heading_rad, frame)
        batch.start_body(index, frame, velocity_xy=(path[1] - path[0]) / CONTROL_DT_S)
        self.reference[index] = path
        self.reference_arc[index] = arc_length(path)
        self.phase[index] = 0.0

    def after_step(self, state: BodyState) -> None:
        """Update what follows from the body state (after each reset and step)."""

    def reward_terms(self, state: BodyState, previous_phase: np.ndarray) -> dict[str, np.ndarray]:
        """The reward's named terms, each (n_envs,); the reward is their sum."""
        return {}

    def completed(self, state: BodyState, blowup: np.ndarray) -> np.ndarray:
        """(n_envs,) bool: the environments that did what the task asks (never with a blow-up)."""
        return np.zeros(len(blowup), bool)
