"""A test-only third task, hold station against a current: proof that a task is one module plus one line.

## Description
The fish starts as in Task 2 and must stay at its reset point while a current of
``current_bl_s`` flows against it. The current is modelled in the frame that moves
with the water: the station drifts downstream (towards -x) at the current's speed, so
holding it means swimming upstream at that speed.

## Action Space
One of the action spaces of :mod:`v2sf_sim.controllers`, all in [-1, 1].

## Observation Space
A ``Box(-inf, inf, (size,), float32)``, in this order:

| field | size | Type (Unit) | meaning |
|---|---|---|---|
| `station_body` | 2 | float (BL) | the station in the heading frame |
| `velocity_body` | 2 | float (BL/s) | head velocity in the heading frame (forward, left) |
| `yaw_rate` | 1 | float (rad/s) | turning rate of the head bone |
| `lateral_angles` | n_lateral | float (fraction of the joint range) | yaw-hinge angles head to tail over +-45 deg |
| `controller_state` | controller | float | as Task 1 |

## Rewards
One term, ``station = -`` the distance to the station (BL).

## Starting State
As Task 2 (its fixed episodes are Task 2's).

## Episode End
Terminated on a blow-up; truncated after 5 s.

## Arguments
Those of :class:`~v2sf_sim.envs.env.FishEnv`; it takes no ``preset``.

## Version History
- v0: test only.
"""

from __future__ import annotations

import numpy as np

from v2sf_data.contracts import CONTROL_DT_S, FREE_SWIMMING
from v2sf_sim.tasks import register_task
from v2sf_sim.tasks.task import CONTROLLER_STATE, LATERAL_ANGLES, YAW_RATE, Observable, Task, to_body_frame

CURRENT_BL_S = 0.5
"""Speed of the current (BL/s)."""


class HoldStation(Task):
    __doc__ = __doc__

    name = "hold_station"
    env_id = "V2SF/HoldStation-v0"
    episodes_of = FREE_SWIMMING

    def __init__(self, n_envs: int, body_length_m: float, preset: object | None = None) -> None:
        super().__init__(n_envs, body_length_m, preset)
        self.station = np.zeros((n_envs, 2))
        """(n_envs, 2) the station (m, episode frame), drifting downstream."""

    def observables(self) -> tuple[Observable, ...]:
        return (
            Observable("station_body", 2, "BL", "the station in the heading frame",
                       lambda b: to_body_frame(b.task.station - b.state.position, b.state.heading) / b.task.body_length_m),
            Observable("velocity_body", 2, "BL/s", "head velocity in the heading frame (forward, left)",
                       lambda b: to_body_frame(b.state.velocity, b.state.heading) / b.task.body_length_m),
            YAW_RATE, LATERAL_ANGLES, CONTROLLER_STATE)

    def initialize_episode(self, batch, index: int, frame: int) -> None:
        super().initialize_episode(batch, index, frame)
        self.station[index] = 0.0

    def reward_terms(self, state, previous_phase) -> dict[str, np.ndarray]:
        self.station[:, 0] -= CURRENT_BL_S * self.body_length_m * CONTROL_DT_S
        return {"station": -np.linalg.norm(self.station - state.position, axis=1) / self.body_length_m}


register_task(HoldStation)
