"""Planar geometry on arrays in the tank frame: arc length, rotations, heading unwrap.

Each lives here once; paths, midlines, references and headings everywhere use these.

>>> arc_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]))
array([0., 5., 6.])
>>> np.round(rotation_2d(np.pi / 2) @ np.array([1.0, 0.0]), 12)
array([0., 1.])
>>> unwrap_finite(np.array([3.0, np.nan, -3.0]))
array([3.        ,        nan, 3.28318531])
"""

from __future__ import annotations

import numpy as np


def arc_length(points: np.ndarray) -> np.ndarray:
    """(..., N) cumulative length along ``points (..., N, d)``, 0 at the first point (units of the points)."""
    points = np.asanyarray(points, dtype=float)
    if points.ndim < 2:
        raise ValueError(f"points must be (..., N, d), got shape {points.shape}")
    steps = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    return np.concatenate([np.zeros(steps.shape[:-1] + (1,)), np.cumsum(steps, axis=-1)], axis=-1)


def rotation_2d(angle: np.ndarray | float) -> np.ndarray:
    """(..., 2, 2) counter-clockwise rotations by ``angle (...)`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def unwrap_finite(angle: np.ndarray) -> np.ndarray:
    """(N,) ``np.unwrap`` of ``angle (N,)`` (rad) over its finite entries; NaN stays NaN in place and
    does not spread to the entries after it."""
    angle = np.asanyarray(angle, dtype=float)
    out = np.full(angle.shape, np.nan)
    finite = np.isfinite(angle)
    out[finite] = np.unwrap(angle[finite])
    return out
