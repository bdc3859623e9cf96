"""Dominant frequency and tail-beat frequency of a curvature time series."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import CONTROL_DT_S, STATIONS
from v2sf_eval.metrics import dominant_frequency, tail_beat_frequency

FIVE_SECONDS = int(5 / CONTROL_DT_S)


def travelling_wave(freq_hz, phase, wavelength_bl, n_frames=FIVE_SECONDS, noise=0.0, seed=0):
    t = np.arange(n_frames)[:, None] * CONTROL_DT_S
    envelope = 0.2 + 0.8 * STATIONS**2
    wave = envelope * np.sin(2 * np.pi * (freq_hz * t - STATIONS / wavelength_bl) + phase)
    return wave + noise * np.random.default_rng(seed).standard_normal(wave.shape)


@settings(max_examples=300)
@given(st.floats(0.3, 6.0), st.floats(0, 2 * np.pi), st.floats(0.5, 3.0))
def test_pure_travelling_wave_within_0_05_hz(freq_hz, phase, wavelength_bl):
    assert abs(dominant_frequency(travelling_wave(freq_hz, phase, wavelength_bl), CONTROL_DT_S) - freq_hz) < 0.05


@settings(derandomize=True)
@given(st.floats(0.3, 6.0), st.floats(0, 2 * np.pi), st.integers(0, 1000))
def test_noisy_travelling_wave_within_0_05_hz(freq_hz, phase, seed):
    kappa = travelling_wave(freq_hz, phase, 1.0, noise=0.1, seed=seed)
    assert abs(dominant_frequency(kappa, CONTROL_DT_S) - freq_hz) < 0.05


@given(st.floats(0.3, 6.0), st.floats(0, 2 * np.pi))
def test_turning_bias_does_not_shift_the_peak(freq_hz, phase):
    kappa = travelling_wave(freq_hz, phase, 1.0) + np.linspace(-0.5, 0.5, FIVE_SECONDS)[:, None] ** 2
    assert abs(dominant_frequency(kappa, CONTROL_DT_S) - freq_hz) < 0.05


def test_dropped_frames_keep_their_times():
    kappa = travelling_wave(2.3, 0.4, 1.0, n_frames=300)
    holed = kappa.copy()
    holed[np.random.default_rng(0).choice(300, 40, replace=False)] = np.nan
    holed[:5] = np.nan  # leading gap is trimmed
    assert abs(dominant_frequency(holed, CONTROL_DT_S) - 2.3) < 0.05


def test_loudest_stations_decide():
    t = np.arange(FIVE_SECONDS)[:, None] * CONTROL_DT_S
    quiet = 0.1 * np.sin(2 * np.pi * 4.0 * t) * np.ones((1, 8))
    loud = 1.0 * np.sin(2 * np.pi * 1.5 * t) * np.ones((1, 12))
    assert dominant_frequency(np.hstack([quiet, loud]), CONTROL_DT_S) == pytest.approx(1.5, abs=0.05)


def test_one_dimensional_input_is_one_station():
    t = np.arange(FIVE_SECONDS) * CONTROL_DT_S
    assert dominant_frequency(np.cos(2 * np.pi * 3.2 * t), CONTROL_DT_S) == pytest.approx(3.2, abs=0.05)


def test_other_sampling_rates():
    t = np.arange(800) / 120
    assert dominant_frequency(np.sin(2 * np.pi * 11.0 * t), 1 / 120) == pytest.approx(11.0, abs=0.05)


def test_flat_signal_has_no_frequency():
    assert dominant_frequency(np.full((30, 20), 0.7), CONTROL_DT_S) == 0.0


@pytest.mark.parametrize(
    ("kappa", "dt", "message"),
    [
        (np.zeros((150, 20)), np.nan, "dt must be a finite number > 0"),
        (np.zeros((150, 20)), 0.0, "dt must be a finite number > 0"),
        (np.zeros((1, 20)), CONTROL_DT_S, "kappa needs at least 2 rows"),
        (np.full((150, 20), np.nan), CONTROL_DT_S, "kappa has no finite sample at station"),
        (np.vstack([np.zeros((1, 3)), np.full((4, 3), np.nan)]), CONTROL_DT_S, "at least 2 frames with data"),
    ],
)
def test_bad_input(kappa, dt, message):
    with pytest.raises(ValueError, match=message):
        dominant_frequency(kappa, dt)


def turning_bend(rhythm_hz, amplitude, phase, n_frames=FIVE_SECONDS):
    """A slow turning bend as the synthetic fish makes it: strongest at the tail (0.7 to 1.3 of its mean)."""
    t = np.arange(n_frames)[:, None] * CONTROL_DT_S
    return amplitude * np.sin(2 * np.pi * rhythm_hz * t + phase) * (0.7 + 0.6 * STATIONS)


@settings(max_examples=150, derandomize=True)
@given(st.floats(0.8, 6.0), st.floats(0, 2 * np.pi), st.floats(0.5, 3.0),
       st.floats(0.1, 0.3), st.floats(0.0, 3.0), st.floats(0, 2 * np.pi))
def test_tail_beat_is_not_fooled_by_the_turning_rhythm(freq_hz, phase, wavelength_bl, rhythm_hz, bend, bend_phase):
    kappa = travelling_wave(freq_hz, phase, wavelength_bl, noise=0.05) + turning_bend(rhythm_hz, bend, bend_phase)
    assert abs(tail_beat_frequency(kappa, CONTROL_DT_S) - freq_hz) < 0.05


def test_where_the_two_estimators_differ():
    kappa = travelling_wave(1.3, 0.0, 1.0) + turning_bend(0.2, 2.0, 0.5)
    assert dominant_frequency(kappa, CONTROL_DT_S) < 0.5  # the published one takes the turning rhythm
    assert tail_beat_frequency(kappa, CONTROL_DT_S) == pytest.approx(1.3, abs=0.05)
    wave = travelling_wave(1.3, 0.0, 1.0)  # without turning both find the beat
    assert tail_beat_frequency(wave, CONTROL_DT_S) == pytest.approx(dominant_frequency(wave, CONTROL_DT_S), abs=0.02)


@settings(max_examples=60, derandomize=True)
@given(st.floats(0.4, 6.0), st.floats(0, 2 * np.pi), st.floats(0.5, 3.0))
def test_tail_beat_of_a_pure_wave_within_0_05_hz(freq_hz, phase, wavelength_bl):
    assert abs(tail_beat_frequency(travelling_wave(freq_hz, phase, wavelength_bl), CONTROL_DT_S) - freq_hz) < 0.05


def test_tail_beat_drops_missing_frames():
    kappa = travelling_wave(2.3, 0.4, 1.0, n_frames=300) + turning_bend(0.2, 2.0, 0.0, n_frames=300)
    kappa[np.random.default_rng(0).choice(300, 40, replace=False)] = np.nan
    kappa[:5] = np.nan
    kappa[100:110] = np.nan  # a gap inside
    assert tail_beat_frequency(kappa, CONTROL_DT_S) == pytest.approx(2.3, abs=0.05)


def test_a_body_bent_but_not_beating_has_no_tail_beat():
    assert tail_beat_frequency(np.full((30, 20), 0.7), CONTROL_DT_S) == 0.0
    growing_uniform_bend = np.linspace(0, 1, FIVE_SECONDS)[:, None] * np.ones(20)
    assert tail_beat_frequency(growing_uniform_bend, CONTROL_DT_S) == 0.0


@pytest.mark.parametrize(
    ("kappa", "dt", "message"),
    [
        (np.zeros((150, 20)), 0.0, "dt must be a finite number > 0"),
        (np.zeros((150, 8)), CONTROL_DT_S, r"kappa must have one column per contract station, shape \(T, 20\), got \(150, 8\)"),
        (np.zeros(150), CONTROL_DT_S, r"got \(150, 1\)"),
        (np.vstack([np.zeros((1, 20)), np.full((4, 20), np.nan)]), CONTROL_DT_S, "at least 2 frames with data"),
    ],
)
def test_tail_beat_bad_input(kappa, dt, message):
    with pytest.raises(ValueError, match=message):
        tail_beat_frequency(kappa, dt)
