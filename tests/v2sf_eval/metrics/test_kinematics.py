"""Speed, heading stability and phase monotonicity."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from v2sf_eval.metrics import heading_stability, phase_monotonicity, swim_speed


@given(
    st.floats(0.0, 5.0),
    st.floats(-math.pi, math.pi),
    st.floats(0.015, 0.31),
    st.integers(2, 200),
    st.sampled_from([1 / 30, 1 / 32, 1 / 120]),
)
def test_speed_of_a_straight_line_at_known_speed(speed_bl_s, direction, body_length, n_frames, dt):
    t = np.arange(n_frames) * dt
    xy = [0.3, 0.1] + np.outer(t * speed_bl_s * body_length, [math.cos(direction), math.sin(direction)])
    assert swim_speed(xy, dt, body_length) == pytest.approx(speed_bl_s, rel=1e-9, abs=1e-12)


def test_speed_drops_steps_touching_missing_frames():
    xy = np.array([[0.0, 0.0], [0.1, 0.0], [np.nan, np.nan], [5.0, 5.0], [5.1, 5.0]])
    assert swim_speed(xy, dt=1.0, body_length=0.1) == pytest.approx(1.0)


@given(st.floats(-10, 10), st.integers(2, 100))
def test_constant_heading_is_perfectly_stable(psi, n_frames):
    assert heading_stability(np.full(n_frames, psi), 1 / 30) == 1.0


@given(st.floats(-3, 3), st.floats(-2, 2))
def test_steady_turn_across_the_wrap_is_stable(start, rate):
    psi = np.angle(np.exp(1j * (start + rate * np.arange(120) / 30)))  # wrapped to (-pi, pi]
    assert heading_stability(psi, 1 / 30) == pytest.approx(1.0, abs=1e-9)


def test_heading_stability_formula():
    psi = np.array([0.0, 0.1, 0.0, 0.1, 0.0])
    rate = np.diff(psi) / 0.5
    assert heading_stability(psi, 0.5) == pytest.approx(1 / (1 + np.std(rate)))


def test_wobbling_heading_is_less_stable():
    t = np.arange(150) / 30
    calm = heading_stability(0.05 * np.sin(2 * np.pi * t), 1 / 30)
    wobbly = heading_stability(0.5 * np.sin(2 * np.pi * t), 1 / 30)
    assert 0 < wobbly < calm < 1


@given(st.lists(st.floats(0, 1), min_size=2, max_size=50))
def test_sorted_phase_is_monotone(values):
    assert phase_monotonicity(np.sort(values)) == 1.0


def test_phase_monotonicity_counts_backward_steps():
    assert phase_monotonicity([0.0, 0.2, 0.1, 0.3, 0.2]) == 0.5
    assert phase_monotonicity([0.0, np.nan, 0.1, 0.3]) == 1.0


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: swim_speed(np.zeros((1, 2)), 0.1, 0.1), "xy needs at least 2 finite points"),
        (lambda: swim_speed(np.zeros((5, 3)), 0.1, 0.1), "xy must have 2 columns"),
        (lambda: swim_speed(np.zeros((5, 2)), math.inf, 0.1), "dt must be a finite number > 0"),
        (lambda: swim_speed(np.zeros((5, 2)), 0.1, -1.0), "body_length must be a finite number > 0"),
        (lambda: swim_speed([[0, 0], [np.nan, 0], [1, 1]], 0.1, 0.1), "no two consecutive finite frames"),
        (lambda: heading_stability([0.1], 0.1), "psi needs at least 2 finite samples"),
        (lambda: heading_stability(np.zeros((3, 2)), 0.1), "psi must be a 1-D array"),
        (lambda: heading_stability([0.0, 1.0], np.nan), "dt must be a finite number > 0"),
        (lambda: phase_monotonicity([np.nan, 1.0]), "phase needs at least 2 finite samples"),
    ],
)
def test_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()
