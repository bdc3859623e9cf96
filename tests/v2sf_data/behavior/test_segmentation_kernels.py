"""The compiled segmentation against the OpenCV/NumPy steps it replaces, bit for bit."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from v2sf_data.behavior import segmentation_kernels as kernels
from v2sf_data.behavior.segmentation import Background, _choose, find_fish

masks = st.tuples(st.integers(1, 48), st.integers(1, 48)).flatmap(lambda shape: arrays(np.bool_, shape))
"""Random binary images: many small regions, equal areas, holes, regions inside holes, the border touched."""


def _opencv_regions(candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's stats (left, top, width, height, area) and centroids of the regions, labels 1..n, as the
    reference path labels them (16-bit labels where they fit)."""
    label_type = cv2.CV_16U if -(-candidates.shape[0] // 2) * -(-candidates.shape[1] // 2) < 2**16 else cv2.CV_32S
    _, _, stats, centroids = cv2.connectedComponentsWithStats(candidates.astype(np.uint8), connectivity=8,
                                                              ltype=label_type)
    return stats[1:], centroids[1:]


def _as_opencv_stats(stats: np.ndarray) -> np.ndarray:
    left, top, right, bottom = stats[:, 1], stats[:, 2], stats[:, 3], stats[:, 4]
    return np.column_stack([left, top, right - left + 1, bottom - top + 1, stats[:, 0]])


@settings(max_examples=150, deadline=None)
@given(masks, st.integers(0, 40))
def test_the_regions_are_opencvs_in_its_label_order(mask, level):
    grid = np.where(mask, level + 1 + np.arange(mask.size).reshape(mask.shape) % 7, level).astype(np.uint8)
    frame = np.zeros_like(grid)
    coarse, runs, stats = kernels.coarse_regions(frame, grid, 0, 0, *mask.shape, 1, level + 0.5)
    np.testing.assert_array_equal(coarse, cv2.subtract(grid, frame))
    reference, centroids = _opencv_regions(mask)
    np.testing.assert_array_equal(_as_opencv_stats(stats), reference)
    np.testing.assert_array_equal(stats[:, 5:] / stats[:, :1], centroids)  # OpenCV's centroid: the sum over the area
    labels = np.zeros(mask.shape, np.int64)
    for row, first, last, region in runs:
        labels[row, first : last + 1] = region + 1
    np.testing.assert_array_equal(labels > 0, mask)


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(8, 60), st.integers(8, 60))),
       arrays(np.uint8, st.tuples(st.integers(8, 60), st.integers(8, 60))), st.integers(1, 7), st.integers(0, 30),
       st.integers(0, 30), st.floats(-3, 300))
def test_the_strided_search_reads_what_the_reference_reads(image, frame, step, v0, u0, threshold):
    height, width = min(image.shape[0], frame.shape[0]), min(image.shape[1], frame.shape[1])
    image, frame = image[:height, :width].copy(), frame[:height, :width].copy()
    v0, u0 = min(v0, height - 1), min(u0, width - 1)
    background = Background(image, np.ones(image.shape, bool), threshold)
    rows, columns = -(-(height - v0) // step), -(-(width - u0) // step)
    coarse, _, stats = kernels.coarse_regions(frame, image, v0, u0, rows, columns, step, threshold)
    reference = cv2.subtract(background.strided(v0, height, u0, width, step), frame[v0::step, u0::step].copy())
    np.testing.assert_array_equal(coarse, reference)
    np.testing.assert_array_equal(_as_opencv_stats(stats), _opencv_regions(reference > threshold)[0])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 40), st.integers(0, 200), st.integers(0, 200)), min_size=1, max_size=40),
       st.integers(1, 9), st.booleans(), st.floats(0, 300), st.integers(1, 30))
def test_the_region_choice_is_the_reference_one(regions, step, tracked, gate_px, min_area_px):
    stats = np.zeros((len(regions), 7), np.int64)
    stats[:, 0] = [area for area, _, _ in regions]
    stats[:, 5] = [u * area for area, u, _ in regions]  # integer centroids times the area: exact sums
    stats[:, 6] = [v * area for area, _, v in regions]
    previous = np.array([70.25, 48.5])
    opencv_stats = np.zeros((len(regions) + 1, 5), np.int32)
    opencv_stats[1:, cv2.CC_STAT_AREA] = stats[:, 0]
    centroids = np.vstack([[0.0, 0.0], stats[:, 5:] / stats[:, :1]])
    reference = _choose(opencv_stats, centroids, step, (61, 40), previous if tracked else None, gate_px, min_area_px)
    chosen = kernels.choose_region(stats, step, 61, 40, tracked, *previous, gate_px, min_area_px)
    assert chosen == (-1 if reference is None else reference - 1)


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.integers(1, 300)))
def test_the_histogram_p90_is_numpys_partition(values):
    coarse = values[None, :]
    runs = np.array([[0, 0, len(values) - 1, 0]])
    k = int(0.9 * (len(values) - 1))
    assert kernels.region_p90(coarse, runs, 0) == np.partition(values, k)[k]


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 40), st.integers(1, 40))),
       arrays(np.uint8, st.tuples(st.integers(1, 40), st.integers(1, 40))), st.floats(-5, 300))
def test_the_body_mask_is_the_subtraction_and_threshold(image, frame, threshold):
    height, width = min(image.shape[0], frame.shape[0]), min(image.shape[1], frame.shape[1])
    mask, first, last = kernels.body_mask(frame, image, 0, 0, width, height, threshold)
    reference = cv2.threshold(cv2.subtract(image[:height, :width], frame[:height, :width]), threshold, 1,
                              cv2.THRESH_BINARY)[1]
    assert mask.shape[1] % 8 == 0 and not mask[0].any() and not mask[-1].any() and not mask[:, 0].any()
    np.testing.assert_array_equal(mask[1:-1, 1 : width + 1], reference)
    assert not mask[:, width + 1 :].any()
    for row, line in enumerate(reference):
        hits = np.flatnonzero(line)
        assert (first[row + 1], last[row + 1]) == ((hits[0] + 1, hits[-1] + 1) if len(hits) else (mask.shape[1], -1))


def _opencv_largest(mask: np.ndarray) -> np.ndarray:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(contours, key=cv2.contourArea)[:, 0, :] if contours else np.empty((0, 2), np.int64)


def _compiled_largest(binary: np.ndarray, kernel=kernels.largest_outer_contour) -> np.ndarray:
    image = binary.astype(np.uint8)
    mask, first, last = kernels.body_mask(np.zeros_like(image), image, 0, 0, image.shape[1], image.shape[0], 0.5)
    return kernel(mask, first, last)


@settings(max_examples=200, deadline=None)
@given(masks)
def test_the_largest_outer_contour_is_opencvs(mask):
    points = _compiled_largest(mask)
    np.testing.assert_array_equal(points, _opencv_largest(mask))
    if len(points):
        m00, m10, m01 = kernels.contour_moments(points)
        moments = cv2.moments(points[:, None, :].astype(np.int32))
        assert (m00, m10, m01) == (moments["m00"], moments["m10"], moments["m01"])


def test_equal_contours_resolve_as_opencv_lists_them():
    mask = np.zeros((30, 40), bool)
    for v, u in ((3, 30), (12, 4), (12, 20), (24, 12)):  # four equal squares: OpenCV lists the last found first
        mask[v : v + 4, u : u + 4] = True
    mask[5:8, 5:8] = True
    np.testing.assert_array_equal(_compiled_largest(mask), _opencv_largest(mask))
    assert _compiled_largest(mask)[0].tolist() == [12, 24]


def test_a_contour_longer_than_the_kept_points_is_followed_again():
    mask = np.zeros((40, 41), bool)
    mask[0] = True
    mask[:, ::2] = True  # a comb: each tooth is followed down and up, 1,600 points in a 40 x 41 box
    points = _compiled_largest(mask)
    assert len(points) > 4 * (mask.shape[0] + 2 + mask.shape[1] + 2)
    np.testing.assert_array_equal(points, _opencv_largest(mask))


def _scene(seed: int, shape=(240, 320)) -> tuple[np.ndarray, Background]:
    """A noisy tank with a dark fish-like ellipse, a few dark specks and a faint second blob."""
    rng = np.random.default_rng(seed)
    image = np.clip(rng.normal(150, 2, shape), 0, 255).astype(np.uint8)
    frame = np.clip(image.astype(int) + rng.normal(0, 2, shape), 0, 255).astype(np.uint8)
    v, u = np.mgrid[: shape[0], : shape[1]]
    for _ in range(int(rng.integers(1, 4))):
        cu, cv = rng.uniform(0, shape[1]), rng.uniform(0, shape[0])
        a, b, angle = rng.uniform(8, 70), rng.uniform(3, 15), rng.uniform(0, np.pi)
        x = (u - cu) * np.cos(angle) + (v - cv) * np.sin(angle)
        y = -(u - cu) * np.sin(angle) + (v - cv) * np.cos(angle)
        inside = (x / a) ** 2 + (y / b) ** 2 <= 1
        frame[inside] = np.clip(frame[inside].astype(int) - rng.integers(10, 90), 0, 255)
    for _ in range(int(rng.integers(0, 20))):
        frame[rng.integers(0, shape[0]), rng.integers(0, shape[1])] = 0
    return frame, Background(image, np.ones(shape, bool), float(rng.uniform(3, 25)))


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([None, 40.0, 150.0, 420.0]), st.booleans())
def test_find_fish_compiled_is_the_reference(seed, body_length_px, tracked):
    frame, background = _scene(seed)
    previous = np.array([160.5, 100.25]) if tracked else None
    compiled = find_fish(frame, background, previous, body_length_px)
    reference = find_fish(frame, background, previous, body_length_px, compiled=False)
    assert (compiled is None) == (reference is None)
    if reference is not None:
        np.testing.assert_array_equal(compiled.contour, reference.contour)
        np.testing.assert_array_equal(compiled.centroid, reference.centroid)
        assert compiled.area == reference.area and compiled.bbox == reference.bbox
        assert compiled.cut_by_edge == reference.cut_by_edge


def test_find_fish_compiled_on_a_strided_frame_view():
    frame, background = _scene(7)
    padded = np.zeros((frame.shape[0], frame.shape[1] + 32), np.uint8)  # a decoded plane: rows longer than the image
    padded[:, : frame.shape[1]] = frame
    view = padded[:, : frame.shape[1]]
    view.flags.writeable = False
    compiled, reference = find_fish(view, background, compiled=True), find_fish(frame, background, compiled=False)
    assert compiled is not None and reference is not None
    np.testing.assert_array_equal(compiled.contour, reference.contour)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_kernels_run_as_python_give_the_compiled_results(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((24, 30)) < 0.45
    grid = np.where(mask, 40, 0).astype(np.uint8)
    frame = np.zeros_like(grid)
    compiled = kernels.coarse_regions(frame, grid, 0, 0, *mask.shape, 1, 20.0)
    in_python = kernels.coarse_regions.py_func(frame, grid, 0, 0, *mask.shape, 1, 20.0)
    for a, b in zip(compiled, in_python):
        np.testing.assert_array_equal(a, b)
    coarse, runs, stats = compiled
    args = (stats, 1, 0, 0, True, 12.0, 9.0, 8.0, 2)
    assert kernels.choose_region(*args) == kernels.choose_region.py_func(*args)
    assert kernels.region_p90(coarse, runs, 0) == kernels.region_p90.py_func(coarse, runs, 0)
    body = [kernel(frame, grid, 0, 0, mask.shape[1], mask.shape[0], 20.0)
            for kernel in (kernels.body_mask, kernels.body_mask.py_func)]
    for a, b in zip(*body):
        np.testing.assert_array_equal(a, b)
    points = _compiled_largest(mask)
    np.testing.assert_array_equal(_compiled_largest(mask, kernels.largest_outer_contour.py_func), points)
    assert kernels.contour_moments(points) == kernels.contour_moments.py_func(points)
    scene, background = _scene(seed)
    window = (background.image, 0, 0, scene.shape[1], scene.shape[0], 2,
              background.threshold, False, 0.0, 0.0, 0.0, 12, 0.45)
    for a, b in zip(kernels.segment_window(scene, *window), kernels.segment_window.py_func(scene, *window)):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 9).flatmap(lambda n: st.tuples(st.integers(1, 40), st.integers(1, 40)).flatmap(
    lambda shape: st.tuples(arrays(np.uint8, (n, *shape)), arrays(np.bool_, shape)))))
def test_the_background_noise_is_the_numpy_median(frames_and_mask):
    from v2sf_data.behavior.segmentation import NOISE_SAMPLE_STEP, _median

    frames, mask = frames_and_mask
    mask[0, 0] = True
    background = Background.from_frames(list(frames), mask)
    median = _median(list(frames), mask.any(axis=1))
    grid = (slice(None, None, NOISE_SAMPLE_STEP),) * 2
    residual = np.stack([frame[grid][mask[grid]] for frame in frames]).astype(np.int16) - median[grid][mask[grid]]
    assert background.threshold == 6.0 * (1.4826 * float(np.median(np.abs(residual))) + 0.5)
    np.testing.assert_array_equal(background.image, cv2.bitwise_and(median, median, mask=mask.astype(np.uint8)))


@settings(max_examples=60, deadline=None)
@given(arrays(np.int64, 256, elements=st.integers(0, 3)))
def test_the_histogram_median_is_numpys(counts):
    values = np.repeat(np.arange(256), counts)
    expected = np.median(values) if len(values) else np.nan
    np.testing.assert_equal(kernels.histogram_median(counts), expected)
    np.testing.assert_equal(kernels.histogram_median.py_func(counts), expected)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_frame_of_another_size_or_type_is_refused_by_name(compiled):
    frame, background = _scene(3)
    for bad in (frame[:-1], frame.astype(np.float64)):
        with pytest.raises(ValueError, match="does not match the background's"):
            find_fish(bad, background, compiled=compiled)
