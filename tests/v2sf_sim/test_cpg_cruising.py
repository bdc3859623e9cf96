"""The cruising CPG fit (``CRUISING_CPG``): the turning measure and the envelope it keeps."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import CONTROL_DT_S, STATIONS
from v2sf_sim.controllers import CPG_PRESETS, CRUISING_CPG, PAPER_CPG, CPGParams, CPGPreset, fit_cpg
from v2sf_sim.controllers.cpg import cruising_frames, steady_bend

ENVELOPE = 0.3 + 1.7 * STATIONS**2
"""(20,) kappa*BL: a carangiform wave, largest at the tail."""


def _phase(frequency_hz: float, seconds: float) -> np.ndarray:
    return 2 * np.pi * frequency_hz * np.arange(round(seconds / CONTROL_DT_S)) * CONTROL_DT_S


def _wave(phase: np.ndarray, amplitude: np.ndarray | float = 1.0, lag: float = 0.3) -> np.ndarray:
    """(T, 20) a travelling wave of ``ENVELOPE`` scaled by ``amplitude`` (scalar or (T,))."""
    return np.asarray(amplitude)[..., None] * ENVELOPE * np.sin(phase[:, None] - lag * np.arange(20))


def _cruise_and_turn(frequency_hz: float = 1.5, seconds: float = 24.0, cut: float = 0.5, bend: float = 1.3):
    """Cruising (2.5 s, the full wave, straight) alternating with turns (1.5 s, the wave cut to ``cut``, the body
    held bent to alternate sides by ``bend`` times the tail's amplitude)."""
    phase = _phase(frequency_hz, seconds)
    t = np.arange(len(phase)) * CONTROL_DT_S
    in_turn = np.mod(t, 4.0) >= 2.5
    side = np.where(np.mod(t // 4.0, 2) == 0, 1.0, -1.0)
    kappa = _wave(phase, np.where(in_turn, cut, 1.0)) + (in_turn * side)[:, None] * bend * ENVELOPE[-1]
    return kappa, in_turn


@settings(max_examples=12, deadline=None)
@given(st.floats(0.8, 3.0), st.floats(0.3, 2.0), st.floats(0.1, 0.5), st.floats(-0.3, 0.3), st.integers(0, 2**16))
def test_a_straight_cruise_keeps_every_frame_and_the_paper_fit(frequency, scale, lag, bias, seed):
    kappa = _wave(_phase(frequency, 10.0), scale, lag) + bias * scale
    kappa += np.random.default_rng(seed).normal(0, 0.05 * scale, kappa.shape)
    assert cruising_frames(kappa, frequency, scale * ENVELOPE, 1.0).all()
    clean = np.ones(len(kappa), bool)
    paper, cruising = fit_cpg(kappa, clean), fit_cpg(kappa, clean, CRUISING_CPG)
    assert cruising.n_cruising_windows == cruising.n_windows == paper.n_windows > 0
    for field in ("frequency_hz", "amplitude", "phase_rad", "bias", "amplitude_scale_bounds", "frequency_bounds_hz",
                  "bias_bounds"):
        np.testing.assert_allclose(getattr(cruising, field), getattr(paper, field), atol=1e-9, err_msg=field)
    assert (paper.fit, cruising.fit) == ("paper", "cruising 1")


@settings(max_examples=12, deadline=None)
@given(st.floats(0.8, 3.0), st.floats(0.3, 2.0), st.floats(1.1, 3.0), st.sampled_from([-1.0, 1.0]))
def test_a_steady_bend_beyond_the_tails_wave_is_a_turn(frequency, scale, bend, side):
    wave = _wave(_phase(frequency, 5.0), scale)
    turning = wave + side * bend * scale * ENVELOPE[-1]  # the tail stays bent to one side all beat
    assert not cruising_frames(turning, frequency, scale * ENVELOPE, 1.0).any()
    gentle = wave + side * 0.5 * scale * ENVELOPE[-1]
    assert cruising_frames(gentle, frequency, scale * ENVELOPE, 1.0).all()
    np.testing.assert_allclose(steady_bend(turning, frequency)[:, -1], side * bend * scale * ENVELOPE[-1],
                               atol=0.05 * scale * ENVELOPE[-1])


def test_the_cruising_fit_recovers_the_cruising_envelope_and_keeps_the_turns_reachable():
    kappa, in_turn = _cruise_and_turn()
    clean = np.ones(len(kappa), bool)
    paper, cruising = fit_cpg(kappa, clean), fit_cpg(kappa, clean, CRUISING_CPG)
    assert np.max(paper.amplitude) < 0.85 * ENVELOPE[-1]  # turns in the windows cut the paper's wave
    np.testing.assert_allclose(cruising.amplitude, ENVELOPE, atol=0.05 * ENVELOPE[-1])  # within 5% of its peak
    assert 0 < cruising.n_cruising_windows <= cruising.n_windows
    np.testing.assert_allclose(cruising.bias, 0.0, atol=0.1 * ENVELOPE[-1])
    assert cruising.frequency_hz == paper.frequency_hz and cruising.frequency_bounds_hz == paper.frequency_bounds_hz
    # the bounds come from every window: the policy can still cut the wave and bend the body as the turns do
    low, high = cruising.amplitude_scale_bounds
    assert low < np.linalg.norm(paper.amplitude) / np.linalg.norm(cruising.amplitude) < high
    assert cruising.bias_bounds[0] < -0.1 * ENVELOPE[-1] and cruising.bias_bounds[1] > 0.1 * ENVELOPE[-1]


def test_the_turning_measure_finds_the_turns():
    """Every frame more than half a beat from a change of behaviour is told right (the measure averages a beat)."""
    kappa, in_turn = _cruise_and_turn()
    keep = cruising_frames(kappa, 1.5, ENVELOPE, 1.0)
    half_beat = round(0.5 / (1.5 * CONTROL_DT_S))
    change = np.flatnonzero(np.diff(in_turn)) + 0.5
    interior = np.abs(np.arange(len(kappa))[:, None] - change[None, :]).min(axis=1) > half_beat
    assert np.all(keep[interior] == ~in_turn[interior])
    assert np.mean(keep[~in_turn]) > 0.9 and np.mean(~keep[in_turn]) > 0.6


def test_a_fish_that_never_cruises_keeps_the_paper_envelope():
    phase = _phase(1.5, 20.0)
    kappa = _wave(phase, 0.5) + 1.3 * ENVELOPE[-1]  # always turning
    clean = np.ones(len(kappa), bool)
    cruising = fit_cpg(kappa, clean, CRUISING_CPG)
    assert cruising.n_cruising_windows == 0
    np.testing.assert_allclose(cruising.amplitude, fit_cpg(kappa, clean).amplitude)


def test_the_fit_is_recorded_and_old_files_read_as_the_papers(tmp_path):
    kappa, _ = _cruise_and_turn(seconds=20.0)
    params = fit_cpg(kappa, np.ones(len(kappa), bool), CRUISING_CPG)
    params.save(tmp_path / "cpg.json")
    loaded = CPGParams.from_json((tmp_path / "cpg.json").read_text())
    assert loaded == params and loaded.fit == "cruising 1"
    old = json.loads((tmp_path / "cpg.json").read_text())
    del old["fit"], old["n_cruising_windows"]
    assert CPGParams.from_json(json.dumps(old)).fit == PAPER_CPG.name
    assert set(CPG_PRESETS) == {"paper", "cruising 1"} and CPG_PRESETS["paper"] == PAPER_CPG


def test_bad_cruising_inputs_are_clear_errors():
    kappa, _ = _cruise_and_turn(seconds=10.0)
    with pytest.raises(ValueError, match="cruising_bend must be > 0"):
        fit_cpg(kappa, np.ones(len(kappa), bool), CPGPreset(cruising_bend=0.0))
    with pytest.raises(ValueError, match="frequency must be > 0"):
        steady_bend(kappa, 0.0)
    with pytest.raises(ValueError, match="kappa must be"):
        steady_bend(kappa[:, :5], 1.5)
