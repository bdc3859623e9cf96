"""Kinematic metrics of a path: heading stability, phase monotonicity (swim speed: ``v2sf_data.locomotion``)."""

from __future__ import annotations

import numpy as np

from v2sf_data import array_checks as _checks


def heading_stability(psi: np.ndarray, dt: float) -> float:
    """Heading stability 1 / (1 + std(d unwrap(psi) / dt)), in (0, 1].

    1 for a constant heading or a constant turning rate; falls towards 0 as the
    turning rate (rad/s) fluctuates.

    Parameters
    ----------
    psi : (n,) float
        Heading (rad), one every ``dt`` seconds, wrapped or not. A step touching a
        NaN frame is dropped.
    dt : float
        Sampling interval (s).

    >>> heading_stability([3.1, -3.1, -2.9], dt=1.0) < 1.0
    True
    >>> heading_stability(np.full(10, 0.7), dt=1 / 30)
    1.0
    """
    psi = _checks.series("psi", psi)
    dt = _checks.positive("dt", dt)
    turn = np.angle(np.exp(1j * np.diff(psi)))  # = diff(unwrap(psi)), but NaN-safe
    turn = turn[~np.isnan(turn)]
    if turn.size == 0:
        raise ValueError("psi has no two consecutive finite frames; heading stability is undefined")
    return float(1.0 / (1.0 + np.std(turn / dt)))


def phase_monotonicity(phase: np.ndarray) -> float:
    """Fraction of steps in which the path phase does not decrease, in [0, 1].

    Parameters
    ----------
    phase : (n,) float
        Progress along the target path (arc length of the nearest path point, any
        unit). A step touching a NaN frame is dropped.

    >>> phase_monotonicity([0.0, 0.1, 0.1, 0.05, 0.2])
    0.75
    """
    phase = _checks.series("phase", phase)
    step = np.diff(phase)
    step = step[~np.isnan(step)]
    if step.size == 0:
        raise ValueError("phase has no two consecutive finite frames; monotonicity is undefined")
    return float(np.mean(step >= 0))
