"""Input coercion and validation shared by the array functions (locomotion signals, metrics).

Every public array function calls these on entry so that a bad argument fails with a
``ValueError`` naming the argument, the expected form and what was received.
"""

from __future__ import annotations

import math

import numpy as np


def points(name: str, value: object, *, dims: int | None = None, min_points: int = 2) -> np.ndarray:
    """Coerce ``value`` to an ``(n, d)`` float array of finite rows (NaN rows dropped).

    Raises ``ValueError`` if it is not two-dimensional, has the wrong number of
    columns, holds infinities, or keeps fewer than ``min_points`` finite rows.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim != 2:
        expected = f"(n, {dims})" if dims else "(n, d)"
        raise ValueError(f"{name} must be a {expected} array of points, got shape {array.shape}")
    if dims is not None and array.shape[1] != dims:
        raise ValueError(f"{name} must have {dims} columns, got shape {array.shape}")
    if np.isinf(array).any():
        raise ValueError(f"{name} contains infinite values; mark missing frames with NaN instead")
    finite = array[~np.isnan(array).any(axis=1)]
    if len(finite) < min_points:
        raise ValueError(
            f"{name} needs at least {min_points} finite points, got {len(finite)} "
            f"(of {len(array)} rows; NaN rows are dropped)"
        )
    return finite


def series(name: str, value: object, *, min_length: int = 2) -> np.ndarray:
    """Coerce ``value`` to a 1-D float array with at least ``min_length`` finite samples.

    NaN samples are kept (callers decide how a gap is treated); infinities raise.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of samples, got shape {array.shape}")
    if np.isinf(array).any():
        raise ValueError(f"{name} contains infinite values; mark missing frames with NaN instead")
    n_finite = int(np.count_nonzero(~np.isnan(array)))
    if n_finite < min_length:
        raise ValueError(f"{name} needs at least {min_length} finite samples, got {n_finite} of {len(array)}")
    return array


def station_matrix(name: str, value: object, *, min_rows: int = 1) -> np.ndarray:
    """Coerce ``value`` to a ``(T, S)`` float array of per-station samples.

    A 1-D input is taken as a single station. NaN entries are kept; a station that is
    NaN in every row, infinities, or fewer than ``min_rows`` rows raise.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2:
        raise ValueError(f"{name} must be a (T, stations) array, got shape {array.shape}")
    if array.shape[0] < min_rows:
        raise ValueError(f"{name} needs at least {min_rows} rows (frames), got shape {array.shape}")
    if np.isinf(array).any():
        raise ValueError(f"{name} contains infinite values; mark missing frames with NaN instead")
    empty = np.flatnonzero(np.isnan(array).all(axis=0))
    if empty.size:
        raise ValueError(
            f"{name} has no finite sample at station(s) {empty.tolist()} "
            f"(shape {array.shape}); every station needs data"
        )
    return array


def positive(name: str, value: float) -> float:
    """``float(value)`` if it is finite and > 0, else ``ValueError``."""
    number = float(value)
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


def finite(name: str, value: float) -> float:
    """``float(value)`` if it is finite, else ``ValueError``."""
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number
