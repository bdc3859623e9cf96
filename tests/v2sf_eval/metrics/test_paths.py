"""Frechet distance and the start-frame transform."""

import math

import numpy as np
import pytest
import similaritymeasures
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from v2sf_eval.metrics import frechet_distance, to_start_frame


def brute_force_frechet(P: np.ndarray, Q: np.ndarray) -> float:
    """The full Eiter-Mannila coupling table, filled row by row."""
    dist = np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2)
    table = np.empty_like(dist)
    for i in range(len(P)):
        for j in range(len(Q)):
            if i == 0 and j == 0:
                previous = -np.inf
            elif i == 0:
                previous = table[0, j - 1]
            elif j == 0:
                previous = table[i - 1, 0]
            else:
                previous = min(table[i - 1, j], table[i - 1, j - 1], table[i, j - 1])
            table[i, j] = max(previous, dist[i, j])
    return float(table[-1, -1])


coordinates = st.floats(-100, 100, allow_nan=False, width=64)


def curves(dims: int = 2, min_points: int = 2, max_points: int = 25):
    return st.integers(min_points, max_points).flatmap(lambda n: arrays(float, (n, dims), elements=coordinates))


@given(curves(), curves())
def test_equals_brute_force_dynamic_programme(P, Q):
    assert frechet_distance(P, Q) == pytest.approx(brute_force_frechet(P, Q), abs=1e-12, rel=1e-12)


@given(st.integers(1, 4).flatmap(lambda d: st.tuples(curves(d), curves(d))))
def test_any_dimension(PQ):
    P, Q = PQ
    assert frechet_distance(P, Q) == pytest.approx(brute_force_frechet(P, Q), abs=1e-12, rel=1e-12)


@given(curves(), curves())
def test_symmetric(P, Q):
    assert frechet_distance(P, Q) == frechet_distance(Q, P)


@given(curves())
def test_identity_is_zero(P):
    assert frechet_distance(P, P) == 0.0


@given(curves(), curves(), arrays(float, 2, elements=coordinates))
def test_invariant_to_a_common_translation(P, Q, shift):
    assert frechet_distance(P + shift, Q + shift) == pytest.approx(frechet_distance(P, Q), abs=1e-9)


@given(curves(), curves(), curves())
def test_triangle_inequality(P, Q, R):
    assert frechet_distance(P, R) <= frechet_distance(P, Q) + frechet_distance(Q, R) + 1e-9


@given(st.integers(2, 30), st.integers(0, 2**32 - 1))
def test_grows_with_added_noise(n_points, seed):
    # Noise small against the point spacing: the identity coupling is optimal, so the
    # distance is exactly the largest displacement, and grows with the noise scale.
    rng = np.random.default_rng(seed)
    P = np.column_stack([np.arange(n_points) * 1.0, rng.uniform(-0.1, 0.1, n_points)])
    noise = rng.uniform(-1, 1, (n_points, 2))
    noise /= np.linalg.norm(noise, axis=1).max()
    scales = np.linspace(0.0, 0.4, 9)
    distances = [frechet_distance(P, P + scale * noise) for scale in scales]
    assert distances == pytest.approx(scales.tolist(), abs=1e-12)
    assert np.all(np.diff(distances) > 0)


@settings(max_examples=50)
@given(curves(min_points=2, max_points=40), curves(min_points=2, max_points=40))
def test_matches_similaritymeasures(P, Q):
    assert frechet_distance(P, Q) == pytest.approx(similaritymeasures.frechet_dist(P, Q), abs=1e-12, rel=1e-12)


def test_long_curves_match_similaritymeasures():
    rng = np.random.default_rng(7)
    P, Q = rng.normal(size=(300, 2)).cumsum(0), rng.normal(size=(200, 2)).cumsum(0)
    assert frechet_distance(P, Q) == pytest.approx(similaritymeasures.frechet_dist(P, Q), rel=1e-12)


def test_nan_rows_are_dropped():
    P = np.array([[0.0, 0.0], [np.nan, np.nan], [1.0, 0.0], [2.0, 0.0]])
    Q = np.array([[0.0, 1.0], [2.0, 1.0]])
    assert frechet_distance(P, Q) == frechet_distance(P[[0, 2, 3]], Q)


@pytest.mark.parametrize(
    ("P", "Q", "message"),
    [
        (np.zeros((3, 2)), np.zeros((3, 3)), "same dimension"),
        (np.zeros((1, 2)), np.zeros((3, 2)), "P needs at least 2 finite points"),
        (np.zeros((3, 2)), np.full((3, 2), np.nan), "Q needs at least 2 finite points"),
        (np.zeros(3), np.zeros((3, 1)), r"P must be a \(n, d\) array"),
        (np.zeros((3, 2)), [[0, 0], [np.inf, 0]], "Q contains infinite values"),
    ],
)
def test_bad_input_names_the_argument(P, Q, message):
    with pytest.raises(ValueError, match=message):
        frechet_distance(P, Q)


@given(
    arrays(float, (6, 2), elements=coordinates),
    st.floats(-10, 10),
    st.floats(0.015, 0.31),
)
def test_start_frame_roots_path_and_preserves_shape(xy, heading0, body_length):
    path = to_start_frame(xy, heading0, body_length)
    np.testing.assert_array_equal(path[0], [0.0, 0.0])
    # rigid motion then scaling: all pairwise distances shrink by the body length
    before = np.linalg.norm(xy[:, None] - xy[None], axis=2) / body_length
    after = np.linalg.norm(path[:, None] - path[None], axis=2)
    np.testing.assert_allclose(after, before, atol=1e-9 * max(1.0, before.max()))


@given(st.floats(-math.pi, math.pi), st.floats(0.01, 1.0))
def test_start_frame_puts_initial_heading_on_plus_x(heading0, step):
    xy = np.array([[0.3, 0.1], [0.3 + step * math.cos(heading0), 0.1 + step * math.sin(heading0)]])
    np.testing.assert_allclose(to_start_frame(xy, heading0, body_length=step), [[0, 0], [1, 0]], atol=1e-9)


def test_start_frame_makes_frechet_blind_to_start_pose():
    rng = np.random.default_rng(3)
    path = rng.normal(size=(50, 2)).cumsum(0) * 0.01
    angle = 1.1
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    moved = path @ rotation.T + [0.4, -0.2]
    a = to_start_frame(path, 0.2, 0.1)
    b = to_start_frame(moved, 0.2 + angle, 0.1)
    assert frechet_distance(a, b) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("xy", "heading0", "body_length", "message"),
    [
        ([[np.nan, 0.0], [1.0, 0.0]], 0.0, 0.1, r"xy\[0\] must be finite"),
        ([[0.0, 0.0], [1.0, 0.0]], np.nan, 0.1, "heading0 must be a finite number"),
        ([[0.0, 0.0], [1.0, 0.0]], 0.0, 0.0, "body_length must be a finite number > 0"),
        ([[0.0, 0.0, 0.0]], 0.0, 0.1, "xy must have 2 columns"),
    ],
)
def test_start_frame_bad_input(xy, heading0, body_length, message):
    with pytest.raises(ValueError, match=message):
        to_start_frame(xy, heading0, body_length)
