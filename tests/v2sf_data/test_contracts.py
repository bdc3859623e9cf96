"""The data contracts every package imports."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from v2sf_data import contracts


def test_time_base_and_stations():
    assert contracts.CONTROL_RATE_HZ == 30.0
    assert contracts.N_STATIONS == 20
    np.testing.assert_array_equal(contracts.STATIONS, np.linspace(0, 1, 20))
    with pytest.raises(ValueError):
        contracts.STATIONS[0] = 1.0  # read-only: nobody can shift the stations in place


@given(st.integers(0, 10**6), st.sampled_from([30.0, 32.0, 120.0, 29.97]))
def test_frame_time_round_trip(frame, fps):
    assert contracts.time_to_frame(contracts.frame_to_time(frame, fps), fps) == frame


def test_frame_time_arrays_and_bad_rate():
    np.testing.assert_array_equal(contracts.frame_to_time(np.array([0, 16, 32]), 32.0), [0.0, 0.5, 1.0])
    assert contracts.time_to_frame(0.52, 32.0) == 17
    with pytest.raises(ValueError, match="fps must be a finite positive number"):
        contracts.frame_to_time(3, 0.0)


@given(st.sampled_from(contracts.SPECIES), st.integers(1, 999))
def test_fish_id_round_trip(species, number):
    assert contracts.parse_fish_id(contracts.make_fish_id(species, number)) == (species, number)


@pytest.mark.parametrize("bad", ["catfish_2", "Catfish_002", "catfish-002", "_002", "catfish_0021", "brook trout_001"])
def test_malformed_fish_ids_are_rejected(bad):
    with pytest.raises(ValueError, match="is not of the form <species>_<NNN>"):
        contracts.parse_fish_id(bad)


def test_fish_number_range():
    with pytest.raises(ValueError, match="fish number must be in 1..999"):
        contracts.make_fish_id("catfish", 0)


@given(st.floats(-5, 5), st.floats(-3, 3), st.sampled_from([32.0, 25.0, 60.0]), st.integers(3, 200))
def test_resample_is_exact_on_linear_signals(offset, slope, fps, n_frames):
    t = np.arange(n_frames) / fps
    values = np.column_stack([offset + slope * t, 2 * t])
    t_new, resampled = contracts.resample(t, values)
    assert np.all(np.diff(t_new) == pytest.approx(contracts.CONTROL_DT_S))
    assert t_new[0] == 0.0 and t_new[-1] <= t[-1] + 1e-12
    np.testing.assert_allclose(resampled[:, 0], offset + slope * t_new, atol=1e-9)
    np.testing.assert_allclose(resampled[:, 1], 2 * t_new, atol=1e-9)


def test_resample_keeps_trailing_shape_and_checks_input():
    t = np.arange(64) / 32
    _, resampled = contracts.resample(t, np.zeros((64, 20, 3)))
    assert resampled.shape[1:] == (20, 3) and len(resampled) == 60
    with pytest.raises(ValueError, match="t_s must be increasing"):
        contracts.resample(np.array([0.0, 0.0, 1.0]), np.zeros(3))
    with pytest.raises(ValueError, match="one entry per row"):
        contracts.resample(t, np.zeros(10))
