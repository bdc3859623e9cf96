"""The ``blm`` action space: the paper's incremental update in the fish's own PCA space.

``a_{t+1} = clip(a_t + a_hat Delta a_max, -a_max, a_max)`` with ``a_hat`` in [-1, 1]^d
(:meth:`v2sf_data.blm.BLM.step`); the curvature ``mean + a components`` is the target
shape, decoded to yaw-hinge targets by the fish's calibration (:mod:`v2sf_sim.calibration`).
"""

from __future__ import annotations

import numpy as np

from v2sf_data.blm import BLM


class BLMController:
    """The coefficients of a batch of environments; ``step`` gives each one's target curvature."""

    name = "blm"

    def __init__(self, blm: BLM, n_envs: int) -> None:
        self.blm = blm
        self.action_size = blm.n_modes
        self.coefficients = np.zeros((n_envs, blm.n_modes))

    def reset(self, index: int, kappa: np.ndarray | None = None) -> None:
        """Start environment ``index`` at the coefficients of ``kappa (20,)`` (default: the mean shape)."""
        a = np.zeros(self.blm.n_modes) if kappa is None else self.blm.encode(np.asarray(kappa)[None])[0]
        self.coefficients[index] = np.clip(a, -self.blm.a_max, self.blm.a_max)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply ``action (n_envs, d)`` in [-1, 1]; returns (n_envs, 20) kappa*BL."""
        self.coefficients = self.blm.step(self.coefficients, np.clip(action, -1, 1))
        return self.blm.decode(self.coefficients)

    def state(self) -> np.ndarray:
        """(n_envs, d) coefficients over their bounds a_max."""
        return self.coefficients / np.maximum(self.blm.a_max, 1e-12)
