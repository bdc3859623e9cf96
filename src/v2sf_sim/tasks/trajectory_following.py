"""Task 1, trajectory following: swim along 5 s of the fish's own path.

## Description
The fish starts from a real frame of one of its fixed Task 1 episodes and follows the
path the real fish swam from that frame on, re-rooted at the reset pose. Its target is a
point a little ahead of its progress along the path (its *phase*, the arc length of the
path point nearest the fish).

## Action Space
One of the action spaces of :mod:`v2sf_sim.controllers` (``blm``, ``joint``, ``cpg``;
the table there), all in [-1, 1].

## Observation Space
A ``Box(-inf, inf, (size,), float32)``, in this order:

| field | size | Type (Unit) | meaning |
|---|---|---|---|
| `target_body` | 2 | float (BL) | look-ahead point (0.3 BL past the phase) in the heading frame |
| `heading_error` | 2 | float | cos and sin of (path direction at the look-ahead point - heading) |
| `velocity_body` | 2 | float (BL/s) | head velocity in the heading frame (forward, left) |
| `yaw_rate` | 1 | float (rad/s) | turning rate of the head bone |
| `progress` | 1 | float | phase over the path's length, 0 to 1 |
| `lateral_angles` | n_lateral | float (fraction of the joint range) | yaw-hinge angles head to tail over +-45 deg |
| `controller_state` | controller | float | blm: n_modes coefficients over a_max; cpg: 5 (amplitude scale, frequency, bias within their bounds in [-1, 1], sin and cos of the wave phase); joint: 0 |

## Rewards
The sum of named terms, each reported in ``info["reward_terms"]``; the variant is the
preset's ``reward`` (:data:`REWARD_VARIANTS`):

- ``v2sf`` (default): ``distance = -1.0 x`` the distance d to the look-ahead point (BL),
  ``heading = 0.5 x`` cos(heading - path direction there), ``progress = 10 x`` the phase
  gained this step (BL) (weights in :class:`TaskPreset`).
- ``published``: the reference implementation's reward (:class:`PublishedReward`):
  ``distance = 1.0 x exp(-2 d)``, ``heading = 0.3 x`` cos(heading - path direction
  there), ``speed = 0.1 x -|v - v_ref|`` (v: the head's speed, v_ref: the real fish's
  speed along its path at the phase, both BL/s), ``posture = 0.01 x -0.01 |q|^2`` (q:
  the yaw-hinge angles, rad).

## Starting State
The body bent to the start frame's curvature (decoded by the fish's calibration), its
centre of mass at the origin, the midline's heading along +x, moving at the real
fish's velocity there.

## Episode End
Terminated on completion (the nearest path point is the last one and the fish is within
0.5 BL of it, without a blow-up) or on a blow-up; truncated after 60 s (1,800 steps).

## Arguments
Those of :class:`~v2sf_sim.envs.env.FishEnv`; ``preset`` is a :class:`TaskPreset`.

## Version History
- v0: the benchmark's Task 1 (control at 30 Hz on the fish's own 30 Hz path); the
  ``published`` reward variant is chosen by preset, the default reward is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from v2sf_data.argparsing import did_you_mean
from v2sf_data.contracts import CONTROL_DT_S, EPISODE_FRAMES, TRAJECTORY_FOLLOWING
from v2sf_sim.simulator import BodyState
from v2sf_sim.tasks.task import CONTROLLER_STATE, LATERAL_ANGLES, YAW_RATE, Observable, Task, to_body_frame

if TYPE_CHECKING:
    from v2sf_sim.envs.batch import FishBatch


V2SF_REWARD = "v2sf"
"""This toolkit's reward: -distance + heading + progress (the default)."""
PUBLISHED_REWARD_NAME = "published"
"""The published reference implementation's reward."""
REWARD_NAMES = (V2SF_REWARD, PUBLISHED_REWARD_NAME)


@dataclass(frozen=True)
class PublishedReward:
    """The reference implementation's Task 1 reward: ``distance x exp(-distance_decay_per_bl x d) + heading x
    cos(dtheta) + speed x -|v - v_ref| + posture x -posture_scale_per_rad2 x |q|^2``."""

    distance: float = 1.0
    distance_decay_per_bl: float = 2.0
    """d: distance to the look-ahead point (BL)."""
    heading: float = 0.3
    """dtheta: heading minus the path direction at the look-ahead point (rad)."""
    speed: float = 0.1
    """v, v_ref: the head's speed and the real fish's speed along its path at the phase (BL/s)."""
    posture: float = 0.01
    posture_scale_per_rad2: float = 0.01
    """q: the yaw-hinge angles (rad)."""


PUBLISHED_REWARD = PublishedReward()


@dataclass(frozen=True)
class TaskPreset:
    """The benchmark's Task 1 rules, in body lengths and seconds."""

    lookahead_bl: float = 0.3
    """Target: this far ahead of the phase along the path."""
    completion_radius_bl: float = 0.5
    """Completes when the phase reaches the path's end within this distance of it."""
    timeout_s: float = 60.0
    """Ends (truncated) after this long."""
    reward_distance: float = 1.0
    """Weight of -distance to the look-ahead point (BL) ..."""
    reward_heading: float = 0.5
    """... of the cosine between the heading and the path direction there ..."""
    reward_progress: float = 10.0
    """... and of the phase gained this step (BL) (the three weights of the ``v2sf`` reward)."""
    reward: str = V2SF_REWARD
    """The reward variant, one of :data:`REWARD_NAMES`: ``v2sf`` (the weights above) or ``published``."""
    published: PublishedReward = PUBLISHED_REWARD
    """The ``published`` reward's weights."""

    def __post_init__(self) -> None:
        if self.reward not in REWARD_NAMES:
            raise ValueError(_unknown_reward(self.reward))


def _unknown_reward(name: object) -> str:
    return f"unknown Task 1 reward {name!r}; {did_you_mean(name, REWARD_NAMES)}(rewards: {', '.join(REWARD_NAMES)})"


BENCHMARK_TASKS = TaskPreset()
REWARD_VARIANTS: dict[str, TaskPreset] = {V2SF_REWARD: BENCHMARK_TASKS,
                                          PUBLISHED_REWARD_NAME: replace(BENCHMARK_TASKS, reward=PUBLISHED_REWARD_NAME)}
"""The Task 1 preset of each reward variant, by name (for command lines: ``reward_preset(name)``)."""
REWARD_TERMS = ("distance", "heading", "progress")
"""The names of the ``v2sf`` reward's terms in ``info["reward_terms"]``."""
PUBLISHED_REWARD_TERMS = ("distance", "heading", "speed", "posture")
"""The names of the ``published`` reward's terms."""
REWARD_TERMS_OF = {V2SF_REWARD: REWARD_TERMS, PUBLISHED_REWARD_NAME: PUBLISHED_REWARD_TERMS}


def reward_preset(name: str) -> TaskPreset:
    """The Task 1 preset of reward variant ``name`` (:data:`REWARD_VARIANTS`); an unknown name is a ``ValueError``
    listing the valid ones.

    >>> reward_preset("published").reward
    'published'
    >>> reward_preset("paper")
    Traceback (most recent call last):
    ...
    ValueError: unknown Task 1 reward 'paper'; (rewards: v2sf, published)
    """
    if name not in REWARD_VARIANTS:
        raise ValueError(_unknown_reward(name))
    return REWARD_VARIANTS[name]


def point_along(reference: np.ndarray, reference_arc: np.ndarray, arc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point at arc length ``arc (n,)`` of paths ``reference (n, P, 2)`` with arc lengths ``reference_arc
    (n, P)`` (clipped to the path), and the direction (rad) of the segment it lies on: (n, 2), (n,)."""
    arc = np.clip(arc, 0.0, reference_arc[:, -1])
    upper = np.clip((reference_arc < arc[:, None]).sum(axis=1), 1, reference.shape[1] - 1)
    rows = np.arange(len(reference))
    start, end = reference_arc[rows, upper - 1], reference_arc[rows, upper]
    weight = np.divide(arc - start, end - start, out=np.zeros_like(arc), where=end > start)
    segment = reference[rows, upper] - reference[rows, upper - 1]
    return reference[rows, upper - 1] + weight[:, None] * segment, np.arctan2(segment[:, 1], segment[:, 0])


def follow_reward_terms(position: np.ndarray, heading: np.ndarray, target: np.ndarray, target_direction: np.ndarray,
                        phase: np.ndarray, previous_phase: np.ndarray, body_length_m: float,
                        preset: TaskPreset = BENCHMARK_TASKS) -> dict[str, np.ndarray]:
    """The reward's terms, each (n,): positions ``(n, 2)`` and phases ``(n,)`` in metres, angles in rad."""
    to_target = np.linalg.norm(target - position, axis=1) / body_length_m
    alignment = np.cos(heading - target_direction)
    progress = (phase - previous_phase) / body_length_m
    return {"distance": -preset.reward_distance * to_target, "heading": preset.reward_heading * alignment,
            "progress": preset.reward_progress * progress}


def published_reward_terms(position: np.ndarray, heading: np.ndarray, speed: np.ndarray, lateral: np.ndarray,
                           target: np.ndarray, target_direction: np.ndarray, reference_speed: np.ndarray,
                           body_length_m: float, weights: PublishedReward = PUBLISHED_REWARD) -> dict[str, np.ndarray]:
    """The ``published`` reward's terms, each (n,): positions ``(n, 2)`` in metres, ``heading`` and
    ``target_direction`` ``(n,)`` in rad, ``speed`` and ``reference_speed`` ``(n,)`` in m/s, the yaw-hinge angles
    ``lateral (n, k)`` in rad."""
    to_target = np.linalg.norm(target - position, axis=1) / body_length_m
    speed_error = np.abs(speed - reference_speed) / body_length_m
    return {"distance": weights.distance * np.exp(-weights.distance_decay_per_bl * to_target),
            "heading": weights.heading * np.cos(heading - target_direction),
            "speed": weights.speed * -speed_error,
            "posture": weights.posture * -weights.posture_scale_per_rad2 * np.sum(np.square(lateral), axis=1)}


def path_speed(reference: np.ndarray) -> np.ndarray:
    """(n, P) the speed (m/s) along paths ``reference (n, P, 2)`` sampled at the control rate (central differences,
    one-sided at the ends)."""
    return np.linalg.norm(np.gradient(reference, CONTROL_DT_S, axis=1), axis=2)


def path_completed(nearest: np.ndarray, position: np.ndarray, path_end: np.ndarray, blowup: np.ndarray,
                   body_length_m: float, preset: TaskPreset = BENCHMARK_TASKS) -> np.ndarray:
    """(n,) bool: the nearest path point (index, ``(n,)``) is the last of the ``EPISODE_FRAMES`` and the body
    (``position (n, 2)`` m) is within the completion radius of the end ``path_end (n, 2)``, without a blow-up."""
    return (nearest == EPISODE_FRAMES - 1) & (
        np.linalg.norm(path_end - position, axis=1) <= preset.completion_radius_bl * body_length_m) & ~blowup


def _target_body(batch: FishBatch) -> np.ndarray:
    task, state = batch.task, batch.state
    return to_body_frame(task.target - state.position, state.heading) / task.body_length_m


def _heading_error(batch: FishBatch) -> np.ndarray:
    error = batch.task.target_direction - batch.state.heading
    return np.column_stack([np.cos(error), np.sin(error)])


class TrajectoryFollowing(Task):
    __doc__ = __doc__

    name = TRAJECTORY_FOLLOWING
    env_id = "V2SF/TrajectoryFollowing-v0"
    episodes_of = TRAJECTORY_FOLLOWING
    scores_completion = True
    reward_variants = REWARD_VARIANTS

    def __init__(self, n_envs: int, body_length_m: float, preset: TaskPreset | None = None) -> None:
        super().__init__(n_envs, body_length_m)
        self.preset = preset or BENCHMARK_TASKS
        self.time_limit_s = self.preset.timeout_s
        self.nearest = np.zeros(n_envs, int)
        """(n_envs,) index of the path point nearest the fish."""
        self.target = np.zeros((n_envs, 2))
        """(n_envs, 2) the look-ahead point (m, episode frame)."""
        self.target_direction = np.zeros(n_envs)
        """(n_envs,) the path's direction there (rad)."""
        self.reference_speed = np.zeros((n_envs, EPISODE_FRAMES))
        """(n_envs, 150) the real fish's speed along the reference (m/s, :func:`path_speed`)."""

    def observables(self) -> tuple[Observable, ...]:
        return (
            Observable("target_body", 2, "BL", "look-ahead point (0.3 BL past the phase) in the heading frame",
                       _target_body),
            Observable("heading_error", 2, "", "cos and sin of (path direction at the look-ahead point - heading)",
                       _heading_error),
            Observable("velocity_body", 2, "BL/s", "head velocity in the heading frame (forward, left)",
                       lambda b: to_body_frame(b.state.velocity, b.state.heading) / b.task.body_length_m),
            YAW_RATE,
            Observable("progress", 1, "", "phase over the path's length, 0 to 1",
                       lambda b: (b.task.phase / np.maximum(b.task.reference_arc[:, -1], 1e-12))[:, None]),
            LATERAL_ANGLES, CONTROLLER_STATE)

    def initialize_episode(self, batch: FishBatch, index: int, frame: int) -> None:
        super().initialize_episode(batch, index, frame)
        self.reference_speed[index] = path_speed(self.reference[index][None])[0]

    def after_step(self, state: BodyState) -> None:
        """The phase (nearest path point) and the look-ahead point past it."""
        distance = np.linalg.norm(self.reference - state.position[:, None, :], axis=2)
        self.nearest = np.argmin(distance, axis=1)
        self.phase = self.reference_arc[np.arange(len(self.nearest)), self.nearest]
        self.target, self.target_direction = point_along(
            self.reference, self.reference_arc, self.phase + self.preset.lookahead_bl * self.body_length_m)

    def reward_terms(self, state: BodyState, previous_phase: np.ndarray) -> dict[str, np.ndarray]:
        """The preset's reward variant's terms (:data:`REWARD_TERMS_OF`)."""
        if self.preset.reward == PUBLISHED_REWARD_NAME:
            reference_speed = self.reference_speed[np.arange(len(self.nearest)), self.nearest]
            return published_reward_terms(state.position, state.heading, np.linalg.norm(state.velocity, axis=1),
                                          state.lateral, self.target, self.target_direction, reference_speed,
                                          self.body_length_m, self.preset.published)
        return follow_reward_terms(state.position, state.heading, self.target, self.target_direction, self.phase,
                                   previous_phase, self.body_length_m, self.preset)

    def completed(self, state: BodyState, blowup: np.ndarray) -> np.ndarray:
        return path_completed(self.nearest, state.position, self.reference[:, -1], blowup, self.body_length_m,
                              self.preset)
