"""Path metrics: the start-frame transform and the discrete Frechet distance."""

from __future__ import annotations

import math

import numba
import numpy as np

from v2sf_data import array_checks as _checks


def to_start_frame(xy: np.ndarray, heading0: float, body_length: float) -> np.ndarray:
    """Express a planar path in its own start frame, in body lengths.

    Translates the first point to the origin, rotates by ``-heading0`` (so the fish
    initially swims along +x) and divides by the body length. Every Frechet score uses
    both paths expressed this way, each re-rooted at its own start.

    Parameters
    ----------
    xy : (n, 2) float
        Positions in the tank frame (m). NaN rows (missing frames) stay NaN.
    heading0 : float
        Heading at the first point (rad, counter-clockwise from +x).
    body_length : float
        Body length (m), > 0.

    Returns
    -------
    (n, 2) float
        Positions in the start frame (BL); the first row is exactly (0, 0).

    >>> to_start_frame([[1.0, 1.0], [1.0, 1.2]], heading0=np.pi / 2, body_length=0.1).round(12)
    array([[0., 0.],
           [2., 0.]])
    """
    array = np.asarray(xy, dtype=float)
    _checks.points("xy", array, dims=2, min_points=1)
    if not np.isfinite(array[0]).all():
        raise ValueError(f"xy[0] must be finite to root the path at its start, got {array[0]}")
    heading0 = _checks.finite("heading0", heading0)
    body_length = _checks.positive("body_length", body_length)
    cos, sin = math.cos(heading0), math.sin(heading0)
    rotation_by_minus_heading = np.array([[cos, -sin], [sin, cos]])  # row vectors: v @ R == R(-h) v
    return (array - array[0]) @ rotation_by_minus_heading / body_length


def frechet_distance(P: np.ndarray, Q: np.ndarray) -> float:
    """Discrete Frechet distance (Eiter & Mannila 1994) between two polylines.

    The smallest leash length that lets two walkers traverse ``P`` and ``Q`` from
    start to end, each only moving forward from vertex to vertex. Euclidean distance,
    in the units of the inputs. O(n*m) time, O(min(n, m)) memory, no recursion.

    Parameters
    ----------
    P : (n, d) float
    Q : (m, d) float
        Polylines with the same dimension ``d``, at least 2 finite points each. NaN
        rows (missing frames) are dropped.

    Returns
    -------
    float

    >>> frechet_distance([[0, 0], [1, 0], [2, 0]], [[0, 1], [2, 1]])
    1.4142135623730951
    """
    P = _checks.points("P", P)
    Q = _checks.points("Q", Q)
    if P.shape[1] != Q.shape[1]:
        raise ValueError(f"P and Q must have the same dimension, got P {P.shape} and Q {Q.shape}")
    if len(P) < len(Q):  # the distance is symmetric; keep the shorter curve in the DP row
        P, Q = Q, P
    return float(math.sqrt(_frechet_squared(np.ascontiguousarray(P), np.ascontiguousarray(Q))))


@numba.njit(cache=True, nogil=True)
def _squared_distance(P: np.ndarray, i: int, Q: np.ndarray, j: int) -> float:
    total = 0.0
    for k in range(P.shape[1]):
        delta = P[i, k] - Q[j, k]
        total += delta * delta
    return total


@numba.njit(cache=True, nogil=True)
def _frechet_squared(P: np.ndarray, Q: np.ndarray) -> float:
    # One DP row over Q of squared coupling distances; sqrt is monotone, so the
    # max/min recursion on squares gives the square of the Frechet distance.
    m = Q.shape[0]
    row = np.empty(m)
    row[0] = _squared_distance(P, 0, Q, 0)
    for j in range(1, m):
        row[j] = max(row[j - 1], _squared_distance(P, 0, Q, j))
    for i in range(1, P.shape[0]):
        diagonal = row[0]  # coupling value at (i - 1, j - 1) for the next j
        row[0] = max(row[0], _squared_distance(P, i, Q, 0))
        for j in range(1, m):
            up = row[j]
            row[j] = max(min(up, diagonal, row[j - 1]), _squared_distance(P, i, Q, j))
            diagonal = up
    return row[m - 1]
