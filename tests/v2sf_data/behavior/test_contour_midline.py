"""The compiled contour midline against its NumPy reference (the same steps, equal to float rounding)."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.behavior import contour_midline
from v2sf_data.behavior.contour_midline import N_MIDLINE_POINTS, midline_from_contour

TOLERANCE_PX = 1e-9
"""The two implementations sum in different orders (NumPy hands its products to BLAS): they agree to
about 1e-12 px on 2,000 px coordinates; this bound is a thousand times that."""


def fish_outline(length_px, bend, phase, width, offset_u, offset_v, thickness_px):
    """A fish-like silhouette ``length_px`` long, bent and offset, outlined as the tracker does: the
    contour ``(k, 2)`` and the region's centroid in image pixels."""
    s = np.linspace(0, 1, 400)
    u = 20 + length_px * s
    v = length_px * (0.5 + bend * np.sin(2 * np.pi * s + phase) * s)
    half = width * length_px * np.sqrt(s) * (1 - s) + thickness_px
    polygon = np.concatenate([np.column_stack([u, v - half]), np.column_stack([u, v + half])[::-1]])
    image = np.zeros((int(length_px * (1 + 2 * bend)) + 60, int(length_px) + 60), np.uint8)
    cv2.fillPoly(image, [polygon.round().astype(np.int32)], 1)
    contours, _ = cv2.findContours(image, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = max(contours, key=cv2.contourArea)
    moments = cv2.moments(outline)
    shift = np.array([offset_u, offset_v], float)
    return outline[:, 0, :].astype(float) + shift, np.array([moments["m10"], moments["m01"]]) / moments["m00"] + shift


outlines = st.tuples(st.floats(30, 900), st.floats(0, 0.2), st.floats(0, 2 * np.pi), st.floats(0.03, 0.14),
                     st.integers(0, 2000), st.integers(0, 1500), st.floats(0.5, 4))


@settings(max_examples=20, deadline=None, derandomize=True)
@given(outlines)
def test_the_compiled_midline_is_the_numpy_one(shape):
    contour, centroid = fish_outline(*shape)
    compiled = midline_from_contour(contour, centroid)
    reference = midline_from_contour(contour, centroid, compiled=False)
    np.testing.assert_allclose(compiled.points, reference.points, rtol=0, atol=TOLERANCE_PX)
    np.testing.assert_allclose(compiled.half_width, reference.half_width, rtol=0, atol=TOLERANCE_PX)
    assert compiled.points.shape == (N_MIDLINE_POINTS, 2)


def test_the_kernel_run_as_python_gives_the_compiled_result():
    contour, centroid = fish_outline(400, 0.1, 1.0, 0.1, 500, 300, 2)
    sigma = max(1.0, contour_midline.CONTOUR_SMOOTHING * len(contour))
    results = []
    for kernel in (contour_midline._midline_kernel, contour_midline._midline_kernel.py_func):
        points, half_width = np.empty((N_MIDLINE_POINTS, 2)), np.empty(N_MIDLINE_POINTS)
        assert kernel(contour, contour_midline._gaussian_weights(sigma), *centroid, contour_midline.MAX_OUTLINE_POINTS,
                      contour_midline.TIP_ANCHOR, contour_midline.TIP_FACE, points, half_width)
        results.append((points, half_width))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_the_kernel_smooths_as_scipy_does():
    from scipy.ndimage import gaussian_filter1d

    contour, _ = fish_outline(300, 0.05, 0.0, 0.1, 0, 0, 1)
    sigma = contour_midline.CONTOUR_SMOOTHING * len(contour) + 0.37
    weights = contour_midline._gaussian_weights(sigma)
    assert len(weights) == 2 * int(4 * sigma + 0.5) + 1 and weights.sum() == pytest.approx(1.0)
    smooth = gaussian_filter1d(contour, sigma, axis=0, mode="wrap")
    reference = midline_from_contour(smooth, smooth.mean(axis=0), compiled=False)  # both smooth again: same input
    compiled = midline_from_contour(smooth, smooth.mean(axis=0))
    np.testing.assert_allclose(compiled.points, reference.points, rtol=0, atol=TOLERANCE_PX)


@pytest.mark.parametrize("compiled", [True, False])
def test_degenerate_contours_are_refused_by_both(compiled):
    with pytest.raises(ValueError, match="at least 8"):
        midline_from_contour(np.zeros((4, 2)), np.zeros(2), compiled=compiled)
    with pytest.raises(ValueError, match="NaN or infinite"):
        midline_from_contour(np.full((10, 2), np.nan), np.zeros(2), compiled=compiled)
    with pytest.raises(ValueError, match=r"\(k, 2\) points"):
        midline_from_contour(np.zeros((10, 3)), np.zeros(2), compiled=compiled)
    line = np.column_stack([np.arange(10.0), np.zeros(10)])
    with pytest.raises(ValueError, match="degenerate contour"):
        midline_from_contour(np.vstack([line, line[::-1]]) * 0, np.zeros(2), compiled=compiled)
