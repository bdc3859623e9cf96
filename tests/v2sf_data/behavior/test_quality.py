"""Quality codes: one definition of a clean frame."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from v2sf_data.behavior.quality import DEFAULT_QUALITY, Quality, classify, is_clean


def test_each_code_is_given_for_its_reason():
    found = np.array([True, False, True, True, True, True, True, True])
    degenerate = np.array([False, False, True, False, False, False, False, False])
    length = np.array([1.0, np.nan, np.nan, 1.0, 1.5, 1.0, 1.12, 1.11])
    kappa = np.array([1.0, np.nan, np.nan, 4.5, 1.0, 1.0, 1.0, 3.9])
    codes = classify(found, degenerate, length, kappa)
    assert [Quality(code) for code in codes] == [
        Quality.OK, Quality.NO_BLOB, Quality.DEGENERATE, Quality.CURVATURE_LIMIT,
        Quality.LENGTH_OUTLIER,  # 1.5 > 1.15 x the median 1.0
        Quality.LENGTH_JUMP,  # 1.5 -> 1.0
        Quality.LENGTH_JUMP,  # 1.0 -> 1.12
        Quality.OK,  # 1.12 -> 1.11, |kappa| 3.9 <= 4
    ]
    assert codes.dtype == np.int8
    assert is_clean(codes).tolist() == [code == Quality.OK for code in codes]


def test_jumps_compare_with_the_last_measured_frame():
    found = np.array([True, False, True])
    codes = classify(found, np.zeros(3, bool), np.array([1.0, np.nan, 1.05]), np.array([0.0, np.nan, 0.0]))
    assert codes.tolist() == [Quality.OK, Quality.NO_BLOB, Quality.OK]
    codes = classify(found, np.zeros(3, bool), np.array([1.0, np.nan, 1.2]), np.array([0.0, np.nan, 0.0]))
    assert codes[2] in (Quality.LENGTH_OUTLIER, Quality.LENGTH_JUMP)


@given(hnp.arrays(float, st.integers(2, 60), elements=st.floats(0.5, 1.5)),
       hnp.arrays(float, 60, elements=st.floats(0, 6)))
def test_clean_means_every_check_passed(length, kappa):
    kappa = kappa[: len(length)]
    codes = classify(np.ones(len(length), bool), np.zeros(len(length), bool), length, kappa)
    median = np.median(length)
    low, high = DEFAULT_QUALITY.length_range
    passes = (length >= low * median) & (length <= high * median) & (kappa <= DEFAULT_QUALITY.max_abs_kappa_bl)
    passes[1:] &= np.abs(length[1:] / length[:-1] - 1) <= DEFAULT_QUALITY.max_length_jump
    np.testing.assert_array_equal(is_clean(codes), passes)
    assert set(codes.tolist()) <= {int(code) for code in Quality}
