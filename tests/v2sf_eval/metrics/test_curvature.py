"""Per-station 1-Wasserstein distance of curvature."""

import numpy as np
import pytest
import scipy.stats
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from v2sf_eval.metrics import wasserstein_curvature

kappa = st.floats(-4, 4, allow_nan=False)


def samples(stations: int):
    return st.integers(1, 40).flatmap(lambda t: arrays(float, (t, stations), elements=kappa))


@given(st.integers(1, 20).flatmap(lambda s: st.tuples(samples(s), samples(s))))
def test_equals_scipy_per_station(pair):
    sim, real = pair
    mean, per_station = wasserstein_curvature(sim, real)
    expected = [scipy.stats.wasserstein_distance(sim[:, i], real[:, i]) for i in range(sim.shape[1])]
    np.testing.assert_allclose(per_station, expected, atol=1e-9, rtol=0)
    assert mean == pytest.approx(np.mean(expected), abs=1e-9)


def test_equals_scipy_on_realistic_sizes():
    rng = np.random.default_rng(0)
    sim, real = rng.normal(0, 1.2, (150, 20)), rng.normal(0.3, 0.8, (4500, 20))
    _, per_station = wasserstein_curvature(sim, real)
    expected = [scipy.stats.wasserstein_distance(sim[:, i], real[:, i]) for i in range(20)]
    np.testing.assert_allclose(per_station, expected, atol=1e-9, rtol=0)


@given(samples(20), st.floats(-2, 2))
def test_shift_moves_by_the_shift(sim, shift):
    _, per_station = wasserstein_curvature(sim, sim + shift)
    np.testing.assert_allclose(per_station, abs(shift), atol=1e-9)


def test_nan_rows_are_ignored():
    rng = np.random.default_rng(1)
    sim, real = rng.normal(size=(30, 20)), rng.normal(size=(25, 20))
    holed = sim.copy()
    holed[[3, 17]] = np.nan
    holed[5, 2] = np.nan  # a partial row is a bad frame too
    expected = wasserstein_curvature(np.delete(sim, [3, 5, 17], axis=0), real)
    mean, per_station = wasserstein_curvature(holed, real)
    assert mean == expected[0]
    np.testing.assert_array_equal(per_station, expected[1])


@pytest.mark.parametrize(
    ("sim", "real", "message"),
    [
        (np.zeros((5, 20)), np.zeros((5, 19)), "same number of stations"),
        (np.column_stack([np.full(5, np.nan), np.zeros(5)]), np.zeros((5, 2)), r"sim_kappa has no finite sample at station\(s\) \[0\]"),
        (np.zeros((0, 20)), np.zeros((5, 20)), "sim_kappa needs at least 1 rows"),
        (np.zeros((5, 20)), np.full((5, 20), np.inf), "real_kappa contains infinite values"),
        (np.zeros((5, 20, 1)), np.zeros((5, 20)), r"sim_kappa must be a \(T, stations\) array"),
    ],
)
def test_bad_input_names_the_argument(sim, real, message):
    with pytest.raises(ValueError, match=message):
        wasserstein_curvature(sim, real)


def test_no_complete_row_is_an_error():
    sim = np.array([[np.nan, 1.0], [1.0, np.nan]])
    with pytest.raises(ValueError, match="sim_kappa has no row without NaN"):
        wasserstein_curvature(sim, np.zeros((3, 2)))
