"""Bootstrap intervals and the interquartile mean, against SciPy and by their properties."""

import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_eval.statistics import bootstrap_ci, interquartile_mean, nested_bootstrap_ci

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
samples = st.lists(finite, min_size=1, max_size=40)


def tolerance(values) -> float:
    return 1e-9 * (1 + np.max(np.abs(values)))


@settings(max_examples=60, deadline=None)
@given(samples, st.integers(0, 2**32 - 1))
def test_interval_contains_the_mean_and_is_deterministic(values, seed):
    low, high = bootstrap_ci(values, n_resamples=400, seed=seed)
    assert low - tolerance(values) <= np.mean(values) <= high + tolerance(values)
    assert (low, high) == bootstrap_ci(values, n_resamples=400, seed=seed)


@settings(max_examples=60, deadline=None)
@given(samples)
def test_iqm_lies_between_min_and_max_and_equals_scipy_trim_mean(values):
    iqm = interquartile_mean(values)
    assert min(values) - tolerance(values) <= iqm <= max(values) + tolerance(values)
    assert iqm == pytest.approx(scipy.stats.trim_mean(values, 0.25), rel=1e-12, abs=tolerance(values))


@given(finite, st.integers(1, 30))
def test_constant_data(value, size):
    assert interquartile_mean([value] * size) == pytest.approx(value)
    assert bootstrap_ci([value] * size) == (value, value)
    assert nested_bootstrap_ci([[value] * size, [value]]) == (value, value)


@pytest.mark.parametrize("seed", [0, 1, 7])
@pytest.mark.parametrize("confidence", [0.9, 0.95])
def test_bootstrap_equals_scipy_percentile_method(seed, confidence):
    values = np.random.default_rng(seed).lognormal(size=25)
    ours = bootstrap_ci(values, confidence=confidence, n_resamples=3000, seed=seed)
    theirs = scipy.stats.bootstrap((values,), np.mean, confidence_level=confidence, n_resamples=3000,
                                   method="percentile", rng=np.random.default_rng(seed)).confidence_interval
    assert ours == pytest.approx((theirs.low, theirs.high), rel=1e-12)


def test_nested_bootstrap_is_wider_than_the_spread_of_episodes_alone():
    rng = np.random.default_rng(3)
    groups = [rng.normal(loc, 0.1, size=10) for loc in (0.0, 1.0, 2.0, 3.0)]
    low, high = nested_bootstrap_ci(groups, n_resamples=2000, seed=1)
    assert low < np.mean([g.mean() for g in groups]) < high
    assert nested_bootstrap_ci(groups, n_resamples=2000, seed=1) == (low, high)
    within = bootstrap_ci(groups[0], n_resamples=2000, seed=1)
    assert high - low > 5 * (within[1] - within[0])


def test_one_group_bootstraps_its_values():
    values = np.random.default_rng(4).normal(size=30)
    low, high = nested_bootstrap_ci([values], n_resamples=4000, seed=2)
    ref = bootstrap_ci(values, n_resamples=4000, seed=2)
    assert low == pytest.approx(ref[0], abs=0.05) and high == pytest.approx(ref[1], abs=0.05)


@pytest.mark.parametrize("bad, message", [([], "non-empty"), ([1.0, np.nan], "finite"), ([[1.0]], "1-D")])
def test_bad_values_are_refused(bad, message):
    with pytest.raises(ValueError, match=message):
        bootstrap_ci(bad)
    with pytest.raises(ValueError, match=message):
        interquartile_mean(bad)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_ci([1.0, 2.0], confidence=1.5)
    with pytest.raises(ValueError, match="n_resamples"):
        bootstrap_ci([1.0, 2.0], n_resamples=0)
    with pytest.raises(ValueError, match="groups is empty"):
        nested_bootstrap_ci([])
