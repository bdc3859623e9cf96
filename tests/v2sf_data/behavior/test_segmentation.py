"""The background's per-pixel median: the pruned, banded sorting network against a plain sort."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from v2sf_data.behavior.segmentation import MEDIAN_BAND_ROWS, Background


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 11).flatmap(lambda n: st.tuples(
    st.integers(1, 3 * MEDIAN_BAND_ROWS + 5), st.integers(1, 9)).flatmap(lambda shape: st.tuples(
        arrays(np.uint8, (n, *shape)), arrays(np.bool_, shape)))))
def test_background_is_the_upper_median_of_its_frames(frames_and_mask):
    frames, mask = frames_and_mask
    mask[0, 0] = True  # some water on the noise grid (every 7th pixel), as every view has
    background = Background.from_frames(list(frames), mask)
    upper_median = np.sort(frames, axis=0)[len(frames) // 2]
    np.testing.assert_array_equal(background.image, np.where(mask, upper_median, 0))
    assert background.threshold > 0


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 40), st.integers(1, 40))), st.floats(0, 300))
def test_the_one_pass_threshold_is_the_comparison(image, threshold):
    from v2sf_data.behavior.segmentation import _above

    np.testing.assert_array_equal(_above(image, threshold), (image > threshold).astype(np.uint8))


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 60), st.integers(1, 60))),
       st.lists(st.tuples(st.integers(0, 70), st.integers(0, 70), st.integers(0, 70), st.integers(0, 70),
                          st.integers(1, 9)), min_size=1, max_size=6))
def test_the_kept_strided_grids_are_the_strided_slices(image, windows):
    background = Background(image, np.ones(image.shape, bool), 3.0)
    for v0, v1, u0, u1, step in windows:  # windows may repeat a grid, run past the image or be empty
        np.testing.assert_array_equal(background.strided(v0, v1, u0, u1, step), image[v0:v1:step, u0:u1:step])


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40), st.floats(0, 200), st.floats(0, 200)), min_size=1, max_size=40),
       st.integers(1, 9), st.booleans(), st.floats(0, 300))
def test_the_region_choice_in_python_is_the_numpy_one(regions, step, tracked, gate_px):
    import cv2

    from v2sf_data.behavior import segmentation

    stats = np.zeros((len(regions) + 1, 5), np.int32)
    stats[1:, cv2.CC_STAT_AREA] = [area for area, _, _ in regions]
    centroids = np.vstack([[0.0, 0.0], [(u, v) for _, u, v in regions]])
    previous = np.array([700.25, 480.5]) if tracked else None
    args = (stats, centroids, step, (613, 402), previous, gate_px, 12)
    in_python = segmentation._choose(*args)
    limit, segmentation.CHOICE_IN_PYTHON = segmentation.CHOICE_IN_PYTHON, -1
    try:
        assert segmentation._choose(*args) == in_python
    finally:
        segmentation.CHOICE_IN_PYTHON = limit
