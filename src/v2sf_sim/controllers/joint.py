"""The ``joint`` action space: position targets for the hinges, scaled to +-45 deg.

``dofs="lateral"`` (default) drives the n_bones - 1 yaw hinges (lateral bending) and holds
pitch and roll straight; ``dofs="all"`` drives all 3 (n_bones - 1) hinges in the MJCF's
actuator order (per joint: yaw, pitch, roll).
"""

from __future__ import annotations

import numpy as np

from v2sf_sim.controllers.contract import StartingShape
from v2sf_sim.physics import FishModel

JOINT_DOFS = ("lateral", "all")


class JointController:
    """Actions in [-1, 1]^k are the hinge targets over the joint range."""

    name = "joint"

    def __init__(self, fish: FishModel, n_envs: int, dofs: str = "lateral") -> None:
        if dofs not in JOINT_DOFS:
            raise ValueError(f"dofs must be one of {JOINT_DOFS}, got {dofs!r}")
        self.fish, self.dofs = fish, dofs
        self.actuators = fish.lateral_actuators if dofs == "lateral" else np.arange(fish.nu)
        self.action_size = len(self.actuators)
        self.targets = np.zeros((n_envs, fish.nu))

    def reset(self, index: int, start: StartingShape) -> None:
        """Start environment ``index`` holding the starting shape's hinge targets."""
        self.targets[index] = start.hinge_targets

    def step(self, action: np.ndarray) -> np.ndarray:
        """(n_envs, nu) hinge targets (rad) from ``action (n_envs, k)``."""
        self.targets[:, self.actuators] = np.clip(action, -1, 1) * self.fish.joint_range_rad
        return self.targets.copy()

    def state(self) -> np.ndarray:
        """(n_envs, 0): the hinge angles are observed already."""
        return np.zeros((len(self.targets), 0))
