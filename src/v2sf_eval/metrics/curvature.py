"""Curvature fidelity: the 1-Wasserstein distance between kappa*BL distributions."""

from __future__ import annotations

import numpy as np

from v2sf_data import array_checks as _checks


def wasserstein_curvature(sim_kappa: np.ndarray, real_kappa: np.ndarray) -> tuple[float, np.ndarray]:
    """Exact 1-Wasserstein distance per station between simulated and real curvature.

    Each station's samples over time are taken as an empirical distribution; W1 is the
    area between the two quantile functions, computed exactly (no binning).

    Parameters
    ----------
    sim_kappa : (T, S) float
    real_kappa : (T', S) float
        kappa*BL samples (dimensionless) at the same S stations (20 by contract);
        T and T' may differ. Rows with a NaN (missing frames) are ignored.

    Returns
    -------
    mean : float
        Mean of the per-station distances (kappa*BL).
    per_station : (S,) float
        W1 distance at each station, head first.

    >>> mean, per_station = wasserstein_curvature([[0.0, 1.0], [1.0, 1.0]], [[0.5, 3.0]])
    >>> mean, per_station.tolist()
    (1.25, [0.5, 2.0])
    """
    sim = _checks.station_matrix("sim_kappa", sim_kappa)
    real = _checks.station_matrix("real_kappa", real_kappa)
    if sim.shape[1] != real.shape[1]:
        raise ValueError(
            f"sim_kappa and real_kappa must have the same number of stations, "
            f"got {sim.shape[1]} and {real.shape[1]} (shapes {sim.shape}, {real.shape})"
        )
    sim = _complete_rows("sim_kappa", sim)
    real = _complete_rows("real_kappa", real)
    per_station = _wasserstein_columns(np.sort(sim, axis=0), np.sort(real, axis=0))
    return float(per_station.mean()), per_station


def _complete_rows(name: str, kappa: np.ndarray) -> np.ndarray:
    complete = kappa[~np.isnan(kappa).any(axis=1)]
    if len(complete) == 0:
        raise ValueError(f"{name} has no row without NaN (shape {kappa.shape}); nothing to compare")
    return complete


def _wasserstein_columns(u_sorted: np.ndarray, v_sorted: np.ndarray) -> np.ndarray:
    """W1 per column of two column-sorted sample matrices, (n, S) and (m, S) -> (S,).

    The quantile function of n samples is the k-th order statistic on ((k-1)/n, k/n].
    Merging the breakpoints of both makes each interval map to one order statistic of
    each sample, so W1 = sum over intervals of width * |u_(i) - v_(j)|.
    """
    n, m = len(u_sorted), len(v_sorted)
    levels = np.union1d(np.arange(1, n + 1) / n, np.arange(1, m + 1) / m)
    widths = np.diff(levels, prepend=0.0)
    midpoints = levels - widths / 2
    i = np.minimum(np.searchsorted(np.arange(1, n + 1) / n, midpoints), n - 1)
    j = np.minimum(np.searchsorted(np.arange(1, m + 1) / m, midpoints), m - 1)
    return widths @ np.abs(u_sorted[i] - v_sorted[j])
