"""Locomotion signals summarised: tail-beat frequency of the body wave, mean swim speed.

One definition shared by the extractor's per-fish summary and the benchmark's metrics
(``v2sf_eval.metrics`` re-exports both).
"""

from __future__ import annotations

import numpy as np

from v2sf_data import array_checks as _checks

_MIN_FFT_LENGTH = 8192
"""Zero-padded FFT length floor: 30 Hz / 8192 = 0.004 Hz bin spacing before interpolation."""

_FLAT_RELATIVE_STD = 1e-9
"""A station whose std is below this fraction of its magnitude is flat (round-off only)."""


def dominant_frequency(kappa: np.ndarray, dt: float) -> float:
    """Dominant oscillation frequency (Hz) of a curvature time series.

    Per station: subtract the mean, apply a Hann window, take the power spectrum
    (zero-padded to at least 8192 points), zero the DC bin and locate the peak,
    refined by a parabola through the log power of the three bins around it.
    The per-station peaks are combined by a median weighted by each station's
    variance, so the stations that move most decide. A pure travelling wave at
    f in [0.3, 6] Hz sampled at 30 Hz for 5 s is resolved to within 0.05 Hz.

    Parameters
    ----------
    kappa : (T, S) or (T,) float
        kappa*BL at S stations (or one), sampled every ``dt`` seconds. NaN frames
        are dropped: they contribute nothing to the spectrum, and the remaining
        samples keep their true times. Leading and trailing NaN rows are trimmed.
    dt : float
        Sampling interval (s), finite and > 0.

    Returns
    -------
    float
        Frequency in Hz; 0.0 if no station varies at all.

    >>> t = np.arange(150) / 30
    >>> round(dominant_frequency(np.sin(2 * np.pi * 2.5 * t), dt=1 / 30), 2)
    2.5
    """
    dt = _checks.positive("dt", dt)
    samples = _checks.station_matrix("kappa", kappa, min_rows=2)
    valid_rows = np.flatnonzero(~np.isnan(samples).all(axis=1))
    samples = samples[valid_rows[0] : valid_rows[-1] + 1]
    if len(samples) < 2:
        raise ValueError(f"kappa needs at least 2 frames with data, got {len(samples)}")

    missing = np.isnan(samples)
    mean = np.nanmean(samples, axis=0)
    centred = samples - mean
    centred[missing] = 0.0  # a dropped frame adds nothing to the DFT sum
    variance = (centred**2).sum(axis=0) / (~missing).sum(axis=0)
    variance[variance <= (_FLAT_RELATIVE_STD * np.maximum(1.0, np.abs(mean))) ** 2] = 0.0
    if not (variance > 0).any():
        return 0.0

    n = len(centred)
    n_fft = max(_MIN_FFT_LENGTH, 1 << int(np.ceil(np.log2(4 * n))))
    power = np.abs(np.fft.rfft(centred * np.hanning(n)[:, None], n=n_fft, axis=0)) ** 2
    power[0] = 0.0
    peaks_hz = _interpolated_peaks(power) / (n_fft * dt)
    return _weighted_median(peaks_hz, variance)


def _interpolated_peaks(power: np.ndarray) -> np.ndarray:
    """Fractional bin index of the maximum of each column of ``power`` (n_bins, S)."""
    k = np.argmax(power, axis=0)
    inner = (k > 0) & (k < len(power) - 1)
    k_inner = np.clip(k, 1, len(power) - 2)
    columns = np.arange(power.shape[1])
    tiny = np.finfo(float).tiny
    left, centre, right = (np.log(power[k_inner + s, columns] + tiny) for s in (-1, 0, 1))
    curvature = left - 2 * centre + right
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(inner & (curvature < 0), 0.5 * (left - right) / curvature, 0.0)
    return k + offset


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """Smallest value whose cumulative weight reaches half of the total weight."""
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])])


def swim_speed(xy: np.ndarray, dt: float, body_length: float) -> float:
    """Mean planar speed in body lengths per second.

    Parameters
    ----------
    xy : (n, 2) float
        Positions in the tank frame (m), one every ``dt`` seconds. A step touching a
        NaN frame is dropped; at least one finite step is needed.
    dt : float
        Sampling interval (s).
    body_length : float
        Body length (m).

    Returns
    -------
    float
        Mean of the per-step speeds |x_{t+1} - x_t| / dt, in BL/s.

    >>> swim_speed([[0.0, 0.0], [0.03, 0.04], [0.06, 0.08]], dt=0.5, body_length=0.1)
    1.0
    """
    array = np.asarray(xy, dtype=float)
    _checks.points("xy", array, dims=2)
    dt = _checks.positive("dt", dt)
    body_length = _checks.positive("body_length", body_length)
    step = np.linalg.norm(np.diff(array, axis=0), axis=1)
    step = step[~np.isnan(step)]
    if step.size == 0:
        raise ValueError("xy has no two consecutive finite frames; speed is undefined")
    return float(step.mean() / dt / body_length)
