"""Task 2, free swimming from video: swim on from a real initial state, as the video did.

## Description
The fish starts from a real frame of one of its fixed Task 2 episodes (every frame of
the 5 s window clean) and swims freely for 5 s. There is no target: the roll-out is
scored on its fidelity to the real fish's next 5 s (path, curvature, frequency, speed).

## Action Space
One of the action spaces of :mod:`v2sf_sim.controllers` (``blm``, ``joint``, ``cpg``;
the table there), all in [-1, 1].

## Observation Space
A ``Box(-inf, inf, (size,), float32)``, in this order:

| field | size | Type (Unit) | meaning |
|---|---|---|---|
| `position` | 2 | float (BL) | centre of mass relative to the reset pose, reset frame |
| `velocity` | 2 | float (BL/s) | head velocity, reset frame |
| `heading` | 2 | float | cos and sin of the heading relative to the reset heading |
| `yaw_rate` | 1 | float (rad/s) | turning rate of the head bone |
| `blm_coefficients` | n_modes | float (over a_max) | the body's current shape in the fish's own BLM |
| `lateral_angles` | n_lateral | float (fraction of the joint range) | yaw-hinge angles head to tail over +-45 deg |
| `controller_state` | controller | float | as Task 1 |

## Rewards
None: 0 every step (``info["reward_terms"]`` is empty).

## Starting State
As Task 1: the body bent to the start frame's curvature, its centre of mass at the
origin, the midline's heading along +x, moving at the real fish's velocity there. The
reference (for scoring and viewing only) is the real fish's next 5 s, re-rooted the same
way.

## Episode End
Terminated on a blow-up; truncated after 5 s (150 steps).

## Arguments
Those of :class:`~v2sf_sim.envs.env.FishEnv`; it takes no ``preset``.

## Version History
- v0: the benchmark's Task 2 (control at 30 Hz from the fish's own 30 Hz frame).
"""

from __future__ import annotations

import numpy as np

from v2sf_data.contracts import FREE_SWIMMING
from v2sf_sim.tasks.task import CONTROLLER_STATE, LATERAL_ANGLES, YAW_RATE, Observable, Task


def _blm_coefficients(batch) -> np.ndarray:
    blm = batch.blm
    return blm.encode(np.nan_to_num(batch.state.curvature)) / np.maximum(blm.a_max, 1e-12)


class FreeSwimming(Task):
    __doc__ = __doc__

    name = FREE_SWIMMING
    env_id = "V2SF/FreeSwim-v0"
    episodes_of = FREE_SWIMMING

    def observables(self) -> tuple[Observable, ...]:
        return (
            Observable("position", 2, "BL", "centre of mass relative to the reset pose, reset frame",
                       lambda b: b.state.position / b.task.body_length_m),
            Observable("velocity", 2, "BL/s", "head velocity, reset frame",
                       lambda b: b.state.velocity / b.task.body_length_m),
            Observable("heading", 2, "", "cos and sin of the heading relative to the reset heading",
                       lambda b: np.column_stack([np.cos(b.state.heading), np.sin(b.state.heading)])),
            YAW_RATE,
            Observable("blm_coefficients", lambda d: d.n_modes, "over a_max", "the body's shape in the fish's own BLM",
                       _blm_coefficients),
            LATERAL_ANGLES, CONTROLLER_STATE)
