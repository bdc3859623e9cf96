"""Interval estimates for benchmark scores: percentile bootstrap and the interquartile mean.

NumPy and SciPy only (``rliable`` does not import under pandas 3). Every function takes
an explicit seed, so the same values give the same interval on every run.

>>> interquartile_mean([1.0, 2.0, 3.0, 4.0, 100.0, -50.0, 2.5, 3.5])
2.75
>>> bootstrap_ci([2.0, 2.0, 2.0], seed=0)
(2.0, 2.0)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

CONFIDENCE = 0.95
"""Coverage of every interval the benchmark reports."""
N_RESAMPLES = 10_000
"""Bootstrap resamples per interval."""
BOOTSTRAP_SEED = 0
"""Seed of the resampling generator unless a result records another one."""
IQM_CUT = 0.25
"""Fraction of the sorted values cut from each end by the interquartile mean."""


def _finite_values(name: str, values: Sequence[float] | np.ndarray) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence of numbers, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite; drop NaN or infinite values first (got {array[~np.isfinite(array)][:3]})")
    return array


def _check_settings(confidence: float, n_resamples: int) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if int(n_resamples) != n_resamples or n_resamples < 1:
        raise ValueError(f"n_resamples must be an integer >= 1, got {n_resamples}")


def _percentile_interval(statistics: np.ndarray, confidence: float) -> tuple[float, float]:
    alpha = 1.0 - confidence
    low, high = np.percentile(statistics, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(low), float(high)


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile bootstrap interval ``(low, high)`` of the mean of ``values``.

    Parameters
    ----------
    values : (n,) float
        Finite observations (one per episode, or one per fish).
    confidence : float
        Coverage, 0.95 for the benchmark's 95% intervals.
    n_resamples : int
        Number of resamples of size ``n`` drawn with replacement.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same interval.

    Returns
    -------
    (float, float)
        The ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` percentiles of the
        resampled means (SciPy's ``bootstrap(..., method="percentile")``).
    """
    array = _finite_values("values", values)
    _check_settings(confidence, n_resamples)
    if np.all(array == array[0]):
        return float(array[0]), float(array[0])
    rng = np.random.default_rng(seed)
    indices = rng.integers(0, array.size, size=(int(n_resamples), array.size))
    return _percentile_interval(array[indices].mean(axis=1), confidence)


def nested_bootstrap_ci(
    groups: Sequence[Sequence[float] | np.ndarray],
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Two-stage percentile bootstrap interval of the mean of group means.

    Each resample draws the groups (fish) with replacement, then each drawn group's
    values (episodes) with replacement, and takes the mean over drawn groups of their
    resampled means: the interval covers both the spread between fish and the spread of
    each fish's episodes. With one group it is :func:`bootstrap_ci` of that group's
    values (different draws); with one value per group it bootstraps the groups.

    Parameters
    ----------
    groups : sequence of (n_g,) float
        One non-empty array of finite values per group.

    Returns
    -------
    (float, float)
        The percentile interval, as in :func:`bootstrap_ci`.
    """
    if len(groups) == 0:
        raise ValueError("groups is empty; need at least one group of values")
    arrays = [_finite_values(f"groups[{index}]", group) for index, group in enumerate(groups)]
    _check_settings(confidence, n_resamples)
    pooled = np.concatenate(arrays)
    if np.all(pooled == pooled[0]):
        return float(pooled[0]), float(pooled[0])
    rng = np.random.default_rng(seed)
    n_groups, n_resamples = len(arrays), int(n_resamples)
    # Stage 1: resample r draws groups chosen[r * n_groups : (r + 1) * n_groups].
    chosen = rng.integers(0, n_groups, size=n_resamples * n_groups)
    order = np.argsort(chosen, kind="stable")  # draw positions grouped by the group drawn
    bounds = np.concatenate([[0], np.cumsum(np.bincount(chosen, minlength=n_groups))])
    total = np.zeros(n_resamples)
    for index, array in enumerate(arrays):
        rows = order[bounds[index] : bounds[index + 1]] // n_groups  # the resamples that drew this group, once per draw
        if rows.size == 0:
            continue
        # Stage 2: each draw of this group resamples its values.
        means = array[rng.integers(0, array.size, size=(rows.size, array.size))].mean(axis=1)
        total += np.bincount(rows, weights=means, minlength=n_resamples)
    return _percentile_interval(total / n_groups, confidence)


def interquartile_mean(values: Sequence[float] | np.ndarray) -> float:
    """Mean of the middle 50% of ``values``: ``int(0.25 n)`` values cut from each end
    of the sorted values (SciPy's ``trim_mean(values, 0.25)``; rliable's IQM).

    Parameters
    ----------
    values : (n,) float
        Finite values, e.g. one score per fish.
    """
    array = np.sort(_finite_values("values", values))
    cut = int(IQM_CUT * array.size)
    return float(array[cut : array.size - cut].mean())
