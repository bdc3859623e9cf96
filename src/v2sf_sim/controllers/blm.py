"""The ``blm`` action space: the paper's incremental update in the fish's own PCA space.

``a_{t+1} = clip(a_t + a_hat Delta a_max, -a_max, a_max)`` with ``a_hat`` in [-1, 1]^d
(:meth:`v2sf_data.blm.BLM.step`); the curvature ``mean + a components`` is the target
shape, decoded to yaw-hinge targets by the fish's calibration (:mod:`v2sf_sim.calibration`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from v2sf_data.blm import BLM
from v2sf_sim.controllers.contract import StartingShape


class BLMController:
    """The coefficients of a batch of environments; ``step`` gives each one's hinge targets."""

    name = "blm"

    def __init__(self, blm: BLM, n_envs: int, decode: Callable[[np.ndarray], np.ndarray]) -> None:
        """``decode``: target curvature ``(n, 20)`` kappa*BL to hinge targets ``(n, nu)`` rad."""
        self.blm, self.decode = blm, decode
        self.action_size = blm.n_modes
        self.coefficients = np.zeros((n_envs, blm.n_modes))

    def reset(self, index: int, start: StartingShape) -> None:
        """Start environment ``index`` at the coefficients of the starting curvature (within +-a_max)."""
        a = self.blm.encode(np.asarray(start.curvature)[None])[0]
        self.coefficients[index] = np.clip(a, -self.blm.a_max, self.blm.a_max)

    def curvature(self) -> np.ndarray:
        """(n_envs, 20) the target kappa*BL now."""
        return self.blm.decode(self.coefficients)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply ``action (n_envs, d)`` in [-1, 1]; returns (n_envs, nu) hinge targets (rad)."""
        self.coefficients = self.blm.step(self.coefficients, np.clip(action, -1, 1))
        return self.decode(self.curvature())

    def state(self) -> np.ndarray:
        """(n_envs, d) coefficients over their bounds a_max."""
        return self.coefficients / np.maximum(self.blm.a_max, 1e-12)
