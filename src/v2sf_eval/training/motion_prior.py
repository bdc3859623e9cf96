"""The adversarial motion prior's feature (the paper's 46 values), for the twin and for its real fish.

One function, :func:`motion_features`, computes the feature from three consecutive
30 Hz frames of a body, the same way for the simulated fish (its last three control
steps) and for the real one (its own clean frames), so the discriminator compares like
with like:

| values | meaning | unit |
|---|---|---|
| 20 | curvature at the 20 stations | kappa*BL |
| 20 | its rate of change | kappa*BL/s |
| 2 | velocity in the heading frame (forward, left) | BL/s |
| 2 | its rate of change | BL/s^2 |
| 1 | yaw rate | rad/s |
| 1 | its rate of change | rad/s^2 |

Velocities are differences of positions one frame apart (as the real path gives them).
"""

from __future__ import annotations

import numpy as np
import torch

from v2sf_data.contracts import CONTROL_DT_S, N_STATIONS
from v2sf_data.planar import rotation_2d
from v2sf_sim.simulator import BodyState

FEATURE_SIZE = 2 * N_STATIONS + 6
"""The paper's 46 values."""
HISTORY = 3
"""Frames a feature is computed from."""


def body_motion(xy_m: np.ndarray, heading_rad: np.ndarray, body_length_m: float,
                dt_s: float = CONTROL_DT_S) -> tuple[np.ndarray, np.ndarray]:
    """The motion over each step of frames ``dt_s`` apart, along the last time axis of ``xy_m (..., T, 2)`` m and
    ``heading_rad (..., T)``: velocity in the heading frame of the step's end (forward, left) ``(..., T - 1, 2)``
    BL/s, and yaw rate ``(..., T - 1)`` rad/s (the heading's change wrapped to (-pi, pi])."""
    xy_m, heading_rad = np.asarray(xy_m, float), np.asarray(heading_rad, float)
    steps = np.diff(xy_m, axis=-2) / (body_length_m * dt_s)
    velocity = np.einsum("...ij,...j->...i", rotation_2d(-heading_rad[..., 1:]), steps)
    yaw_rate = np.angle(np.exp(1j * np.diff(heading_rad, axis=-1))) / dt_s
    return velocity, yaw_rate


def motion_features(curvature: np.ndarray, xy_m: np.ndarray, heading_rad: np.ndarray, body_length_m: float,
                    dt_s: float = CONTROL_DT_S) -> np.ndarray:
    """(n, 46) features of ``n`` bodies from their last three frames: ``curvature (n, 3, 20)`` kappa*BL,
    ``xy_m (n, 3, 2)`` m and ``heading_rad (n, 3)``, oldest first, ``dt_s`` apart (see the module table)."""
    curvature = np.asarray(curvature, float)
    velocity, yaw_rate = body_motion(xy_m, heading_rad, body_length_m, dt_s)      # (n, 2, 2), (n, 2)
    return np.concatenate([curvature[:, -1], (curvature[:, -1] - curvature[:, -2]) / dt_s,
                           velocity[:, -1], (velocity[:, -1] - velocity[:, -2]) / dt_s,
                           yaw_rate[:, -1:], np.diff(yaw_rate, axis=1) / dt_s], axis=1)


def reference_features(curvature: np.ndarray, xy_m: np.ndarray, heading_rad: np.ndarray, clean: np.ndarray,
                       frames: np.ndarray, body_length_m: float) -> np.ndarray:
    """(m, 46) features of the real fish at each of ``frames`` whose three frames (it and the two before) are all
    clean; the fish's 30 Hz ``curvature (T, 20)``, ``xy_m (T, 2)``, ``heading_rad (T,)``, ``clean (T,)``."""
    frames = np.asarray(frames, int)
    frames = frames[frames >= HISTORY - 1]
    window = frames[:, None] + np.arange(1 - HISTORY, 1)                          # (m, 3)
    usable = np.asarray(clean, bool)[window].all(axis=1) & np.isfinite(xy_m[window]).all(axis=(1, 2))
    window = window[usable]
    if not len(window):
        raise ValueError("no three consecutive clean frames to take the motion prior's reference from")
    return motion_features(curvature[window], xy_m[window], heading_rad[window], body_length_m)


class MotionHistory:
    """The last three control steps of each environment of a batch, for :func:`motion_features`."""

    def __init__(self, n_envs: int, body_length_m: float) -> None:
        self.body_length_m = body_length_m
        self.curvature = np.zeros((n_envs, HISTORY, N_STATIONS))
        self.xy = np.zeros((n_envs, HISTORY, 2))
        self.heading = np.zeros((n_envs, HISTORY))

    def restart(self, indices: np.ndarray, state: BodyState, dt_s: float = CONTROL_DT_S) -> None:
        """Start the history of environments ``indices`` (of the whole batch's ``state``) at their state now, the
        frames before it extrapolated back at its velocity and yaw rate (no false acceleration at a start)."""
        back = (np.arange(HISTORY) - (HISTORY - 1)) * dt_s                       # (3,) s, oldest first, 0 last
        self.curvature[indices] = state.curvature[indices, None]
        self.xy[indices] = state.position[indices, None] + back[:, None] * state.velocity[indices, None]
        self.heading[indices] = state.heading[indices, None] + back * state.yaw_rate[indices, None]

    def push(self, curvature: np.ndarray, xy_m: np.ndarray, heading_rad: np.ndarray) -> torch.Tensor:
        """Add every environment's new state, ``(n, 20)``, ``(n, 2)``, ``(n,)``; returns the (n, 46) features."""
        self.curvature = np.concatenate([self.curvature[:, 1:], curvature[:, None]], axis=1)
        self.xy = np.concatenate([self.xy[:, 1:], xy_m[:, None]], axis=1)
        self.heading = np.concatenate([self.heading[:, 1:], heading_rad[:, None]], axis=1)
        features = motion_features(self.curvature, self.xy, self.heading, self.body_length_m)
        return torch.as_tensor(np.nan_to_num(features), dtype=torch.float32)
