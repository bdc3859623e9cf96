"""Curvature of a midline polyline at the contract stations: the one estimator every stage shares.

The video extractor (a contour midline in the tank frame) and the simulator (a bone chain
projected to the top view) both hand an ordered head-to-tail polyline to
:func:`curvature_at_stations`, so a kappa*BL from a video and one from a roll-out are the
same measurement.

Method: the points are scaled by the body length and x(p), y(p) are fitted with quintic
smoothing splines whose smoothing is set by the expected positional noise in body
lengths (scale-invariant; 0 = interpolate). The parameter p is first the point index,
then the arc length of that first fit (a chord length of noisy points would be mostly
noise). Signed curvature ``(x' y'' - y' x'') / |r'|^3`` does not depend on the
parameter; it is evaluated where the fitted curve's own arc length reaches each station
and multiplied by the body length. Positive = counter-clockwise (the tank frame is
right-handed, seen from above).

>>> theta = np.linspace(0, 1, 50)                   # an arc of a circle of radius 2 BL
>>> arc = np.column_stack([2 * np.sin(theta), 2 - 2 * np.cos(theta)]) * 0.1
>>> np.round(curvature_at_stations(arc, body_length=0.1)[[0, 10, 19]], 6)
array([0.5, 0.5, 0.5])
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import UnivariateSpline

from v2sf_data.contracts import STATIONS

SPLINE_DEGREE = 5
"""Quintic: curvature (a second derivative) stays smooth between knots."""
_ARC_SAMPLES = 2001
"""Samples of a fitted curve when measuring its arc length."""


def _fit(parameter: np.ndarray, points: np.ndarray, smoothing: float) -> tuple[UnivariateSpline, UnivariateSpline]:
    return tuple(UnivariateSpline(parameter, points[:, axis], k=SPLINE_DEGREE, s=smoothing) for axis in (0, 1))


def _arc_length(curve: tuple[UnivariateSpline, UnivariateSpline], parameter: np.ndarray) -> np.ndarray:
    """Cumulative arc length of the fitted curve at increasing ``parameter`` values (trapezoid on the speed)."""
    speed = np.hypot(curve[0].derivative()(parameter), curve[1].derivative()(parameter))
    return np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(parameter))])


def curvature_at_stations(
    points: np.ndarray,
    body_length: float | None = None,
    noise_bl: float = 0.0,
    stations: np.ndarray = STATIONS,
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
        body lengths; sets the spline smoothing to the upper edge of the expected residual,
        ``n noise_bl^2 (1 + 2 sqrt(2 / n))``. 0 interpolates.
    stations : (k,) float
        Fractions of the midline's arc length, 0 = snout.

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
    n = len(points)
    smoothing = n * noise_bl**2 * (1 + 2 * np.sqrt(2 / n))  # upper edge of the residual's spread: no fitting of noise
    index = np.linspace(0.0, 1.0, len(points))
    first = _fit(index, normalised, smoothing)
    fine = np.linspace(0.0, 1.0, _ARC_SAMPLES)
    along = np.interp(index, fine, _arc_length(first, fine))
    if along[-1] <= 0:
        raise ValueError("midline has zero length")
    x, y = _fit(along / along[-1], normalised, smoothing)
    arc = _arc_length((x, y), fine)
    at = np.interp(np.asarray(stations, dtype=float) * arc[-1], arc, fine)
    xu, yu = x.derivative(1)(at), y.derivative(1)(at)
    xuu, yuu = x.derivative(2)(at), y.derivative(2)(at)
    return (xu * yuu - yu * xuu) / np.power(xu**2 + yu**2, 1.5)
