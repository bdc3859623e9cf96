"""The one contract every action space keeps, and the curvature-to-hinge decoding they share.

A controller holds the per-environment state of its action space for a batch of
environments. ``reset(index, start)`` starts one environment from the body's starting
shape; ``step(action (n_envs, k))`` turns every environment's action into hinge targets
``(n_envs, nu)`` (rad), the actuator targets the simulator takes; ``state()`` is the part
of the observation a policy needs to act in the space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from v2sf_sim.physics import FishModel


@dataclass(frozen=True)
class StartingShape:
    """The body an episode starts from."""

    curvature: np.ndarray
    """(20,) kappa*BL: the real frame's shape."""
    hinge_targets: np.ndarray
    """(nu,) rad: the same shape decoded to actuator targets (yaw hinges bent, pitch and roll straight)."""


class Controller(Protocol):
    """An action space for a batch of environments."""

    name: str
    action_size: int

    def reset(self, index: int, start: StartingShape) -> None:
        """Start environment ``index`` from the body's starting shape."""

    def step(self, action: np.ndarray) -> np.ndarray:
        """(n_envs, nu) hinge targets (rad) from ``action (n_envs, action_size)`` in [-1, 1]."""

    def state(self) -> np.ndarray:
        """(n_envs, m) what a policy observes of the controller (``m`` may be 0)."""


class CurvatureDecoder:
    """Target curvature to hinge targets through the fish's calibration: ``kappa (n, 20) -> (n, nu)`` rad.

    The yaw hinges get ``kappa @ decoder.T`` clipped to the joint range; pitch and roll stay straight."""

    def __init__(self, fish: FishModel, decoder: np.ndarray) -> None:
        self.fish, self.decoder = fish, np.asarray(decoder, float)
        if self.decoder.shape[0] != len(fish.lateral_actuators):
            raise ValueError(f"decoder must have one row per yaw hinge ({len(fish.lateral_actuators)}), "
                             f"got shape {self.decoder.shape}")

    def __call__(self, kappa: np.ndarray) -> np.ndarray:
        ctrl = np.zeros((len(kappa), self.fish.nu))
        limit = self.fish.joint_range_rad
        ctrl[:, self.fish.lateral_actuators] = np.clip(kappa @ self.decoder.T, -limit, limit)
        return ctrl
