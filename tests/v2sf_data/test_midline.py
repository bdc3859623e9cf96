"""The shared midline-curvature estimator, against the exact synthetic midline."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import SPECIES, STATIONS
from v2sf_data.midline import (MIN_WINDOW_POINTS, _local_quadratic_kernel, curvature_at_stations, local_curvature_of_midlines,
                               local_window_bl)
from v2sf_data.synth import BODY_PLANS, kinematics
from v2sf_data.synth.kinematics import Individual, Swim

INTERIOR = (STATIONS >= 0.1) & (STATIONS <= 0.9)


def exact_fish(species, body_length, phase, amplitude, bias, heading):
    plan = BODY_PLANS[species]
    fish = Individual(body_length, amplitude, 2.0, 0.6, plan.gait.wavelength_bl)
    swim = Swim(np.zeros(1), np.array([[0.3, 0.15, 0.2]]), np.array([heading]), np.array([phase]), np.array([2.0]),
                np.array([amplitude]), np.array([bias]), np.zeros(1, np.int8), np.zeros(1))
    midline = kinematics.midline(plan, fish, swim)[0, :, :2]
    return midline, kinematics.curvature(plan, fish, swim, STATIONS)[0]


fish_shapes = st.tuples(st.sampled_from(SPECIES), st.floats(0.015, 0.31), st.floats(0, 2 * np.pi),
                        st.floats(0, 2.5), st.floats(-1, 1), st.floats(-np.pi, np.pi))


def test_end_stations_do_not_overshoot():
    # 0.0016 BL: an 18 cm fish's contour midline at one third resolution. A global smoothing
    # spline overshot here (end RMSE up to 1.1, frames pushed over the |kappa*BL| > 4 limit).
    rng = np.random.default_rng(0)
    end_errors, false_rejections = [], 0
    for index in range(120):
        shape = (SPECIES[index % 6], rng.uniform(0.015, 0.31), rng.uniform(0, 2 * np.pi), rng.uniform(0, 2.5),
                 rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi))
        midline, truth = exact_fish(*shape)
        estimate = curvature_at_stations(midline + rng.normal(0, 0.0016 * shape[1], midline.shape), shape[1], 0.0016)
        end_errors.append((estimate - truth)[[0, 1, -2, -1]])
        false_rejections += np.abs(truth).max() < 3.5 and np.abs(estimate).max() > 4
    assert np.sqrt(np.mean(np.square(end_errors), axis=0)).max() <= 0.75
    assert false_rejections == 0


@settings(max_examples=60, deadline=None)
@given(fish_shapes)
def test_exact_midline_gives_the_true_curvature(shape):
    midline, truth = exact_fish(*shape)
    estimate = curvature_at_stations(midline, body_length=shape[1])
    assert np.sqrt(np.mean((estimate - truth) ** 2)) < 0.02


@settings(max_examples=60, deadline=None, derandomize=True)
@given(fish_shapes, st.integers(0, 10_000))
def test_slightly_noisy_midline_stays_accurate(shape, seed):
    midline, truth = exact_fish(*shape)
    noise_bl = 0.001
    noisy = midline + np.random.default_rng(seed).normal(0, noise_bl * shape[1], midline.shape)
    estimate = curvature_at_stations(noisy, body_length=shape[1], noise_bl=noise_bl)
    assert np.sqrt(np.mean((estimate[INTERIOR] - truth[INTERIOR]) ** 2)) <= 0.25


def test_noisier_midlines_on_a_fixed_batch():
    # 0.003 BL is about half a pixel for a 10 cm fish at one third resolution.
    rng = np.random.default_rng(0)
    errors = []
    for index in range(120):
        shape = (SPECIES[index % 6], rng.uniform(0.015, 0.31), rng.uniform(0, 2 * np.pi), rng.uniform(0, 2.5),
                 rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi))
        midline, truth = exact_fish(*shape)
        noisy = midline + rng.normal(0, 0.003 * shape[1], midline.shape)
        estimate = curvature_at_stations(noisy, body_length=shape[1], noise_bl=0.003)
        errors.append(np.sqrt(np.mean((estimate[INTERIOR] - truth[INTERIOR]) ** 2)))
    assert np.median(errors) <= 0.15 and np.percentile(errors, 95) <= 0.35


@given(fish_shapes, st.floats(-np.pi, np.pi), st.floats(0.1, 10.0))
def test_invariant_to_pose_and_units_and_signed_by_handedness(shape, angle, units):
    midline, _ = exact_fish(*shape)
    reference = curvature_at_stations(midline, body_length=shape[1])
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = (midline @ rotation.T + [1.0, -2.0]) * units
    np.testing.assert_allclose(curvature_at_stations(moved, body_length=shape[1] * units), reference, atol=1e-6)
    mirrored = midline * [1.0, -1.0]
    np.testing.assert_allclose(curvature_at_stations(mirrored, body_length=shape[1]), -reference, atol=1e-6)


def test_straight_line_and_circle():
    line = np.column_stack([np.linspace(0, 0.1, 30), np.zeros(30)])
    np.testing.assert_allclose(curvature_at_stations(line), 0.0, atol=1e-9)
    angle = np.linspace(0, -1.0, 40)  # clockwise arc of radius 0.1 m, length 0.1 m
    arc = 0.1 * np.column_stack([np.sin(-angle), np.cos(angle) - 1])
    np.testing.assert_allclose(curvature_at_stations(arc, body_length=0.1), -1.0, atol=1e-5)


@pytest.mark.parametrize(
    ("points", "kwargs", "message"),
    [
        (np.zeros((10, 3)), {}, r"must be an \(n, 2\) midline"),
        (np.zeros((10, 2)), {}, "at least 6 distinct points"),
        (np.column_stack([np.arange(10.0), np.zeros(10)]), {"body_length": 0.0}, "body_length must be"),
        (np.column_stack([np.arange(10.0), np.full(10, np.nan)]), {}, "NaN"),
        (np.column_stack([np.arange(10.0), np.zeros(10)]), {"noise_bl": -1.0}, "noise_bl must be >= 0"),
    ],
)
def test_bad_input(points, kwargs, message):
    with pytest.raises(ValueError, match=message):
        curvature_at_stations(points, **kwargs)


CURVATURE_TOLERANCE = 1e-9
"""kappa*BL: the compiled local fits sum and solve in another order than NumPy's einsum and LAPACK;
they agree to about 1e-10 on these midlines."""


@settings(max_examples=40, deadline=None, derandomize=True)
@given(fish_shapes, st.integers(0, 10_000), st.sampled_from([0.0005, 0.0016, 0.008]))
def test_the_compiled_local_fits_are_the_numpy_ones(shape, seed, noise_bl):
    midline, _ = exact_fish(*shape)
    rng = np.random.default_rng(seed)
    noisy = midline + rng.normal(0, noise_bl * shape[1], midline.shape)
    noisy[7] = noisy[6]  # a repeated point is dropped by both
    body_length = shape[1] * rng.uniform(0.9, 1.1)
    reference = curvature_at_stations(noisy, body_length, noise_bl, compiled=False)
    np.testing.assert_allclose(curvature_at_stations(noisy, body_length, noise_bl), reference,
                               rtol=0, atol=CURVATURE_TOLERANCE)
    batch = local_curvature_of_midlines(np.stack([noisy, noisy[::-1], noisy]), body_length, noise_bl)
    np.testing.assert_array_equal(batch[0], batch[2])  # each midline on its own, whatever the batch
    np.testing.assert_allclose(batch[0], reference, rtol=0, atol=CURVATURE_TOLERANCE)
    np.testing.assert_allclose(batch[1], curvature_at_stations(noisy[::-1], body_length, noise_bl, compiled=False),
                               rtol=0, atol=CURVATURE_TOLERANCE)


def test_the_local_fit_kernel_run_as_python_gives_the_compiled_result():
    midline, _ = exact_fish("bluegill", 0.1, 1.0, 1.5, 0.2, 0.3)
    noisy = np.stack([midline + np.random.default_rng(seed).normal(0, 1e-4, midline.shape) for seed in range(3)])
    outputs = []
    for kernel in (_local_quadratic_kernel, _local_quadratic_kernel.py_func):
        out = np.empty((3, len(STATIONS)))
        assert kernel(noisy, 0.1, STATIONS, local_window_bl(0.001), MIN_WINDOW_POINTS, out) == 0
        outputs.append(out)
    np.testing.assert_array_equal(*outputs)


@pytest.mark.parametrize(
    ("points", "args", "message"),
    [
        (np.zeros((2, 10, 3)), (1.0, 0.001), r"\(B, n, 2\) batch"),
        (np.zeros((2, 10, 2)), (1.0, 0.001), "at least 6 distinct points"),
        (np.full((1, 10, 2), np.nan), (1.0, 0.001), "NaN"),
        (np.random.default_rng(0).normal(size=(1, 10, 2)), (0.0, 0.001), "body_length must be"),
        (np.random.default_rng(0).normal(size=(1, 10, 2)), (1.0, 0.0), "noise_bl must be > 0"),
    ],
)
def test_bad_batches(points, args, message):
    with pytest.raises(ValueError, match=message):
        local_curvature_of_midlines(points, *args)
