"""Curvature of a midline polyline at the contract stations: the one estimator every stage shares.

The video extractor (a contour midline in the tank frame) and the simulator (a bone chain
projected to the top view) both hand an ordered head-to-tail polyline to
:func:`curvature_at_stations`, so a kappa*BL from a video and one from a roll-out are the
same measurement.

Method, chosen by the expected positional noise ``noise_bl`` (body lengths):

- exact points (``noise_bl = 0``, e.g. a simulated midline): x(p), y(p) are interpolated
  by quintic splines over the index of the polyline resampled evenly in arc length (a
  fixed linear map of those points, so a batch
  of midlines costs a matrix product: :func:`curvature_of_chains`); the curvature is
  evaluated where the fitted curve's own arc length reaches each station;
- noisy points (a video midline): at each station x(s) and y(s) are fitted by a local
  quadratic in arc length, weighted by a tricube kernel of half-width
  ``local_window_bl(noise_bl)`` body lengths, which grows as ``noise^(2/7)`` (the rate
  that balances bias and variance of a second derivative). Near the snout and the tail
  the window is one-sided; unlike a global smoothing spline (whose free ends overshoot
  the rising tail curvature by 30-50% at 0.0016 BL noise), a local fit keeps the end
  stations' error about that of its neighbours (docs/extraction.md).

The noisy estimator has two implementations of the same fits: NumPy (``compiled=False``, the
reference) and a numba kernel (the default; :func:`local_curvature_of_midlines` runs a batch of
midlines, e.g. every frame of a video, in one call: 0.4-0.8 ms a midline in NumPy, some 10 us
compiled). They agree to float rounding (the kernel sums and solves its 3 x 3 systems in its own
order; ``tests/v2sf_data/test_midline.py``).

Signed curvature ``(x' y'' - y' x'') / |r'|^3`` does not depend on the parameter; it is
multiplied by the body length. Positive = counter-clockwise (the tank frame is
right-handed, seen from above).

>>> theta = np.linspace(0, 1, 50)                   # an arc of a circle of radius 2 BL
>>> arc = np.column_stack([2 * np.sin(theta), 2 - 2 * np.cos(theta)]) * 0.1
>>> np.round(curvature_at_stations(arc, body_length=0.1)[[0, 10, 19]], 6)
array([0.5, 0.5, 0.5])
"""

from __future__ import annotations

from functools import cache

import numba
import numpy as np
from scipy.interpolate import make_interp_spline

from v2sf_data.contracts import STATIONS
from v2sf_data.planar import arc_length

SPLINE_DEGREE = 5
"""Quintic: curvature (a second derivative) stays smooth between knots."""
_ARC_SAMPLES = 401
"""Samples of a fitted curve when measuring its arc length."""
REFERENCE_NOISE_BL = 0.0016
"""A noise level (BL) ..."""
REFERENCE_WINDOW_BL = 0.2
"""... and the local-fit half-width (BL) that minimised the curvature error at it, measured on
exact synthetic midlines with that much i.i.d. noise (0.15 at 0.0005 BL, 0.3 at 0.008 BL:
the noise^(2/7) rule)."""
MIN_WINDOW_POINTS = 4
"""A one-sided window at an end holds at least this many points."""


def local_window_bl(noise_bl: float) -> float:
    """Half-width (BL) of the local quadratic fit for points with ``noise_bl`` positional noise."""
    return REFERENCE_WINDOW_BL * (noise_bl / REFERENCE_NOISE_BL) ** (2 / 7)


def curvature_at_stations(
    points: np.ndarray,
    body_length: float | None = None,
    noise_bl: float = 0.0,
    stations: np.ndarray = STATIONS,
    compiled: bool = True,
) -> np.ndarray:
    """Signed kappa*BL of an ordered head-to-tail midline at ``stations``.

    Parameters
    ----------
    points : (n, 2) float
        Midline from snout (first) to caudal-fin base (last) in a right-handed plane (m);
        at least ``SPLINE_DEGREE + 1`` distinct points.
    body_length : float, optional
        Body length (m) that normalises the curvature; default: the polyline's length.
        (Stations are always fractions of the fitted midline's own arc length.)
    noise_bl : float
        Expected positional noise (standard deviation per coordinate) of the points in
        body lengths; sets the width of the local fits. 0 interpolates.
    stations : (k,) float
        Fractions of the midline's arc length, 0 = snout.
    compiled : bool
        ``noise_bl > 0``: the numba kernel (default) or the NumPy reference (False).

    Returns
    -------
    (k,) float
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must be an (n, 2) midline, got shape {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points contain NaN or infinite values")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 0])
    points = points[keep]
    if len(points) <= SPLINE_DEGREE:
        raise ValueError(f"points needs at least {SPLINE_DEGREE + 1} distinct points, got {len(points)}")
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    scale = length if body_length is None else float(body_length)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"body_length must be a finite number > 0, got {body_length!r}")
    if noise_bl < 0:
        raise ValueError(f"noise_bl must be >= 0, got {noise_bl}")
    normalised = points / scale
    if noise_bl == 0:
        return _interpolated(normalised, np.asarray(stations, dtype=float))
    if compiled:
        return local_curvature_of_midlines(points[None], scale, noise_bl, stations)[0]
    return _local_quadratic(normalised, np.asarray(stations, dtype=float), local_window_bl(noise_bl))


def _interpolated(points: np.ndarray, stations: np.ndarray) -> np.ndarray:
    return curvature_of_chains(points[None], 1.0, stations)[0]


@numba.njit(cache=True, nogil=True)
def _chain_curvature(points, first_operator, second_operator, stations, scale, out):  # pragma: no cover - compiled
    """The kernel of :func:`curvature_of_chains`: resample each polyline evenly in arc length, apply the
    interpolant's derivative operators, measure the fitted curve's arc length, evaluate at the stations.
    Returns False if a midline has zero length."""
    batch, n = points.shape[0], points.shape[1]
    samples = first_operator.shape[0]
    even = np.empty((n, 2))
    along = np.empty(n)
    arc = np.empty(samples)
    signed = np.empty(samples)
    for b in range(batch):
        along[0] = 0.0
        for i in range(1, n):
            along[i] = along[i - 1] + np.hypot(points[b, i, 0] - points[b, i - 1, 0], points[b, i, 1] - points[b, i - 1, 1])
        if along[n - 1] <= 0.0:
            return False
        segment = 1
        for i in range(n):
            target = along[n - 1] * i / (n - 1)
            while segment < n - 1 and along[segment] < target:
                segment += 1
            width = along[segment] - along[segment - 1]
            weight = (target - along[segment - 1]) / width if width > 0 else 0.0
            for k in range(2):
                even[i, k] = points[b, segment - 1, k] + weight * (points[b, segment, k] - points[b, segment - 1, k])
        previous_speed = 0.0
        for j in range(samples):
            x1 = y1 = x2 = y2 = 0.0
            for i in range(n):
                x1 += first_operator[j, i] * even[i, 0]
                y1 += first_operator[j, i] * even[i, 1]
                x2 += second_operator[j, i] * even[i, 0]
                y2 += second_operator[j, i] * even[i, 1]
            speed = np.hypot(x1, y1)
            arc[j] = 0.0 if j == 0 else arc[j - 1] + (speed + previous_speed) / 2 / (samples - 1)
            previous_speed = speed
            signed[j] = (x1 * y2 - y1 * x2) / speed**3 if speed > 0 else 0.0
        if arc[samples - 1] <= 0.0:
            return False
        j = 1
        for s in range(stations.shape[0]):
            target = stations[s] * arc[samples - 1]
            while j < samples - 1 and arc[j] < target:
                j += 1
            width = arc[j] - arc[j - 1]
            weight = min(max((target - arc[j - 1]) / width, 0.0), 1.0) if width > 0 else 0.0
            out[b, s] = (signed[j - 1] + weight * (signed[j] - signed[j - 1])) * scale[b]
    return True


@cache
def _interpolation_operators(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The (samples, n) matrices giving the first and second derivatives, on an even parameter grid, of the
    quintic interpolant of n points over their index (a linear map of the points)."""
    spline = make_interp_spline(np.linspace(0.0, 1.0, n), np.eye(n), k=SPLINE_DEGREE)
    fine = np.linspace(0.0, 1.0, _ARC_SAMPLES)
    return np.ascontiguousarray(spline(fine, 1)), np.ascontiguousarray(spline(fine, 2))


def curvature_of_chains(points: np.ndarray, body_length: float | np.ndarray, stations: np.ndarray = STATIONS) -> np.ndarray:
    """kappa*BL at ``stations`` of a batch of exact midlines ``points (B, n, 2)`` (snout first, m): the
    ``noise_bl = 0`` estimator of :func:`curvature_at_stations`, for a batch at once (the simulator
    measures every environment's midline every control step). ``body_length``: scalar or (B,) metres."""
    points = np.ascontiguousarray(points, dtype=float)
    batch, n = points.shape[:2]
    if n <= SPLINE_DEGREE:
        raise ValueError(f"points needs at least {SPLINE_DEGREE + 1} points per midline, got {n}")
    scale = np.ascontiguousarray(np.broadcast_to(np.asarray(body_length, dtype=float), (batch,)))
    out = np.empty((batch, len(stations)))
    if not _chain_curvature(points, *_interpolation_operators(n), np.asarray(stations, dtype=float), scale, out):
        raise ValueError("midline has zero length")
    return out


def _local_quadratic(points: np.ndarray, stations: np.ndarray, window: float) -> np.ndarray:
    """Curvature at ``stations`` from tricube-weighted quadratic fits of x(s), y(s) (``points`` in BL)."""
    smoothed = points.copy()
    smoothed[1:-1] = (points[:-2] + points[1:-1] + points[2:]) / 3  # arc length of the noise-free line, nearly
    along = arc_length(smoothed)
    if along[-1] <= 0:
        raise ValueError("midline has zero length")
    spacing = along[-1] / (len(points) - 1)
    window = max(window, MIN_WINDOW_POINTS * spacing)
    offset = along[None, :] - stations[:, None] * along[-1]              # (k, n) BL from each station
    weight = np.clip(1 - np.abs(offset / window) ** 3, 0.0, None) ** 3
    basis = np.stack([np.ones_like(offset), offset, offset**2], axis=-1)   # (k, n, 3)
    normal = np.einsum("kn,kni,knj->kij", weight, basis, basis)
    moments = np.einsum("kn,kni,nd->kid", weight, basis, points)          # (k, 3, 2)
    coefficients = np.linalg.solve(normal, moments)                     # rows: value, slope, half the 2nd derivative
    (xu, yu), (xuu, yuu) = coefficients[:, 1].T, 2 * coefficients[:, 2].T
    return (xu * yuu - yu * xuu) / np.power(xu**2 + yu**2, 1.5)


_KERNEL_ERRORS = {1: f"points needs at least {SPLINE_DEGREE + 1} distinct points", 2: "midline has zero length",
                  3: "a local fit's normal equations are singular"}


def local_curvature_of_midlines(points: np.ndarray, body_length: float, noise_bl: float,
                                stations: np.ndarray = STATIONS) -> np.ndarray:
    """kappa*BL at ``stations`` of a batch of noisy midlines ``points (B, n, 2)`` (snout first, m), all
    normalised by one ``body_length`` (m): :func:`curvature_at_stations`'s ``noise_bl > 0`` estimator
    for each midline, compiled (the same fits; equal to float rounding). Returns ``(B, k)``."""
    points = np.ascontiguousarray(points, dtype=float)
    if points.ndim != 3 or points.shape[2] != 2:
        raise ValueError(f"points must be a (B, n, 2) batch of midlines, got shape {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points contain NaN or infinite values")
    scale = float(body_length)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"body_length must be a finite number > 0, got {body_length!r}")
    if not noise_bl > 0:
        raise ValueError(f"noise_bl must be > 0 for the local fits, got {noise_bl}")
    stations = np.ascontiguousarray(stations, dtype=float)
    out = np.empty((points.shape[0], len(stations)))
    status = _local_quadratic_kernel(points, scale, stations, local_window_bl(noise_bl), MIN_WINDOW_POINTS, out)
    if status:
        raise ValueError(_KERNEL_ERRORS[status])
    return out


@numba.njit(cache=True, nogil=True)
def _local_quadratic_kernel(points, scale, stations, window_bl, min_window_points, out):  # pragma: no cover - compiled
    """:func:`_local_quadratic` of each midline of ``points (B, n, 2)`` (m, repeated points dropped, divided
    by ``scale``) into ``out (B, k)``. Returns 0, or the :data:`_KERNEL_ERRORS` code of the first failure."""
    batch, n = points.shape[0], points.shape[1]
    kept, smoothed, along = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    system, rhs = np.empty((3, 3)), np.empty((3, 2))
    for b in range(batch):
        m = 0
        for i in range(n):
            dx = points[b, i, 0] - points[b, i - 1, 0] if i > 0 else 1.0
            dy = points[b, i, 1] - points[b, i - 1, 1] if i > 0 else 1.0
            if np.sqrt(dx * dx + dy * dy) > 0:
                kept[m, 0], kept[m, 1] = points[b, i, 0] / scale, points[b, i, 1] / scale
                m += 1
        if m <= 5:
            return 1
        smoothed[0], smoothed[m - 1] = kept[0], kept[m - 1]
        for i in range(1, m - 1):
            for d in range(2):
                smoothed[i, d] = (kept[i - 1, d] + kept[i, d] + kept[i + 1, d]) / 3
        along[0] = 0.0
        for i in range(1, m):
            dx, dy = smoothed[i, 0] - smoothed[i - 1, 0], smoothed[i, 1] - smoothed[i - 1, 1]
            along[i] = along[i - 1] + np.sqrt(dx * dx + dy * dy)
        total = along[m - 1]
        if total <= 0:
            return 2
        window = max(window_bl, min_window_points * (total / (m - 1)))
        for k in range(stations.shape[0]):
            centre = stations[k] * total
            s0 = s1 = s2 = s3 = s4 = 0.0
            x0 = x1 = x2 = y0 = y1 = y2 = 0.0
            for i in range(m):
                offset = along[i] - centre
                reach = abs(offset / window)
                if reach >= 1.0:
                    continue
                weight = (1.0 - reach**3.0) ** 3.0
                square = offset * offset
                s0 += weight
                s1 += weight * offset
                s2 += weight * square
                s3 += weight * offset * square
                s4 += weight * square * square
                x0 += weight * kept[i, 0]
                y0 += weight * kept[i, 1]
                x1 += weight * offset * kept[i, 0]
                y1 += weight * offset * kept[i, 1]
                x2 += weight * square * kept[i, 0]
                y2 += weight * square * kept[i, 1]
            system[0, 0], system[0, 1], system[0, 2] = s0, s1, s2
            system[1, 0], system[1, 1], system[1, 2] = s1, s2, s3
            system[2, 0], system[2, 1], system[2, 2] = s2, s3, s4
            rhs[0, 0], rhs[0, 1], rhs[1, 0], rhs[1, 1], rhs[2, 0], rhs[2, 1] = x0, y0, x1, y1, x2, y2
            for column in range(3):  # Gaussian elimination with partial pivoting
                pivot = column
                for row in range(column + 1, 3):
                    if abs(system[row, column]) > abs(system[pivot, column]):
                        pivot = row
                if system[pivot, column] == 0.0:
                    return 3
                if pivot != column:
                    for j in range(3):
                        system[column, j], system[pivot, j] = system[pivot, j], system[column, j]
                    for j in range(2):
                        rhs[column, j], rhs[pivot, j] = rhs[pivot, j], rhs[column, j]
                for row in range(column + 1, 3):
                    factor = system[row, column] / system[column, column]
                    for j in range(column, 3):
                        system[row, j] -= factor * system[column, j]
                    for j in range(2):
                        rhs[row, j] -= factor * rhs[column, j]
            for row in range(2, -1, -1):
                for j in range(2):
                    value = rhs[row, j]
                    for col in range(row + 1, 3):
                        value -= system[row, col] * rhs[col, j]
                    rhs[row, j] = value / system[row, row]
            xu, yu, xuu, yuu = rhs[1, 0], rhs[1, 1], 2 * rhs[2, 0], 2 * rhs[2, 1]
            out[b, k] = (xu * yuu - yu * xuu) / (xu * xu + yu * yu) ** 1.5
    return 0


def midline_heading(midlines: np.ndarray) -> np.ndarray:
    """Heading (rad) of head-first midlines ``(..., n, 2)``: the angle of the sum of their unit tangents,
    pointing tail to head (NaN where a midline has NaN points)."""
    steps = midlines[..., :-1, :] - midlines[..., 1:, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = steps / np.linalg.norm(steps, axis=-1, keepdims=True)
    mean = unit.sum(axis=-2)
    return np.arctan2(mean[..., 1], mean[..., 0])
