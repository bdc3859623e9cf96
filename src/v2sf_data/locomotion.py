"""Locomotion signals summarised: frequency of the body wave, mean swim speed.

One definition shared by the extractor's per-fish summary, the CPG fit of the simulator
and the benchmark's metrics (``v2sf_eval.metrics`` re-exports them):
``dominant_frequency`` (the published estimator), ``tail_beat_frequency`` (the same
spectral peak on the tail's beat alone, which the slow turning bend cannot capture) and
``swim_speed``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from v2sf_data import array_checks as _checks
from v2sf_data.contracts import N_STATIONS, STATIONS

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
    return _spectral_peak(_trimmed(_checks.station_matrix("kappa", kappa, min_rows=2)), dt)


@dataclass(frozen=True)
class TailBeatPreset:
    """How ``tail_beat_frequency`` separates the tail's beat from the body's slow turning bend."""

    posterior_xi: float = 0.5
    """Only stations at xi >= this (the posterior half of the body, where the beat is largest) count."""
    beat_weight_power: float = 1.0
    """The fish's own beat is the peak of f^p times the power spectrum (p, -): p = 1 lets a beat at
    f outweigh a bend at f_turn of the same amplitude f / f_turn-fold (~10x for 2 Hz against
    0.2 Hz) without letting a short 6 Hz burst outweigh a 2 Hz cruise (p = 2 did)."""
    cutoff_fraction: float = 0.35
    """High-pass cut-off as a fraction of the fish's own beat (-): 0.98 Hz for a 2.8 Hz beat, 0.28 Hz
    for a 0.8 Hz one, above the ~0.2 Hz turning rhythm in both."""
    filter_order: int = 2
    """Order of the Butterworth high-pass, run forward and backward (zero phase, 4th-order roll-off)."""


TAIL_BEAT = TailBeatPreset()


def tail_beat_frequency(kappa: np.ndarray, dt: float, preset: TailBeatPreset = TAIL_BEAT) -> float:
    """Tail-beat frequency (Hz) of a curvature time series: the body wave's, never the turning rhythm's.

    1. Remove the slow bend: subtract the body's mean curvature from every station, frame
       by frame (a turning fish bends as a whole; its tail beat is a wave along the body),
       and keep the posterior stations (``xi >= preset.posterior_xi``).
    2. The fish's own beat ``f1``: the published estimator with each power spectrum
       weighted by f^p (``preset.beat_weight_power``), so a beat of a few Hz outweighs a
       bend of a few tenths of a Hz even where the bend is the larger (a bend that is not
       uniform along the body survives step 1). No absolute frequency enters.
    3. High-pass the posterior curvature at ``preset.cutoff_fraction * f1`` (zero-phase
       Butterworth) and take ``dominant_frequency`` of it, with the same zero-padding,
       DC removal, parabolic peak refinement and variance-weighted median over stations.

    Parameters
    ----------
    kappa : (T, 20) float
        kappa*BL at the contract stations, one row every ``dt`` seconds. NaN frames are
        dropped as in ``dominant_frequency`` (bridged linearly for the filter only, then
        dropped again); leading and trailing NaN rows are trimmed.
    dt : float
        Sampling interval (s), finite and > 0.
    preset : TailBeatPreset
        Posterior stations, spectral weighting of step 2, cut-off fraction and filter order.

    Returns
    -------
    float
        Frequency in Hz; 0.0 if the posterior body does not move relative to its mean bend.

    >>> t = np.arange(150)[:, None] / 30
    >>> beat = np.sin(2 * np.pi * (2.5 * t - STATIONS))
    >>> turning = 3 * np.sin(2 * np.pi * 0.2 * t)
    >>> round(dominant_frequency(beat + turning, 1 / 30), 1), round(tail_beat_frequency(beat + turning, 1 / 30), 1)
    (0.2, 2.5)
    """
    dt = _checks.positive("dt", dt)
    samples = _trimmed(_checks.station_matrix("kappa", kappa, min_rows=2))
    if samples.shape[1] != N_STATIONS:
        raise ValueError(f"kappa must have one column per contract station, shape (T, {N_STATIONS}), "
                         f"got {samples.shape}; the posterior stations are found by position")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN frame keeps a NaN mean bend
        mean_bend = np.nanmean(samples, axis=1, keepdims=True)
    posterior = (samples - mean_bend)[:, STATIONS >= preset.posterior_xi]
    missing = np.isnan(posterior)
    bridged = _bridged(posterior, missing)
    own_beat_hz = _spectral_peak(bridged, dt, weight_power=preset.beat_weight_power)
    if own_beat_hz <= 0.0:
        return 0.0
    filtered = _high_pass(bridged, preset.cutoff_fraction * own_beat_hz, dt, preset.filter_order)
    filtered[missing] = np.nan
    return _spectral_peak(filtered, dt)


def _bridged(samples: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """``samples (T, S)`` with its ``missing`` entries filled by linear interpolation in time, per column."""
    filled = samples.copy()
    rows = np.arange(len(samples))
    for column in np.flatnonzero(missing.any(axis=0)):
        valid = ~missing[:, column]
        filled[~valid, column] = np.interp(rows[~valid], rows[valid], samples[valid, column])
    return filled


def _high_pass(samples: np.ndarray, cutoff_hz: float, dt: float, order: int) -> np.ndarray:
    """Zero-phase Butterworth high-pass (cut-off in Hz) of each column of finite ``samples (T, S)``."""
    sos = butter(order, cutoff_hz, btype="highpass", fs=1.0 / dt, output="sos")
    return sosfiltfilt(sos, samples, axis=0, padlen=min(3 * (2 * len(sos) + 1), len(samples) - 1))


def _trimmed(samples: np.ndarray) -> np.ndarray:
    """``samples (T, S)`` without its leading and trailing all-NaN rows; at least 2 rows must remain."""
    valid_rows = np.flatnonzero(~np.isnan(samples).all(axis=1))
    samples = samples[valid_rows[0] : valid_rows[-1] + 1]
    if len(samples) < 2:
        raise ValueError(f"kappa needs at least 2 frames with data, got {len(samples)}")
    return samples


def _spectral_peak(samples: np.ndarray, dt: float, weight_power: float = 0.0) -> float:
    """The published estimator on checked, trimmed ``samples (T, S)`` sampled every ``dt`` s (Hz); with
    ``weight_power`` p > 0 each station's peak is that of f^p times its power spectrum."""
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
    if weight_power:
        power *= np.arange(len(power))[:, None] ** weight_power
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
