"""Resampling per-video-frame measurements to the 30 Hz control grid."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.behavior.extract import to_control_rate
from v2sf_data.behavior.quality import Quality
from v2sf_data.contracts import CONTROL_RATE_HZ, N_STATIONS


def video_frames(n: int, fps: float):
    t = np.arange(n) / fps
    return t, np.zeros(n, np.int8)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([24.0, 25.0, 29.97, 32.0, 60.0, 120.0]), st.floats(-1, 1), st.floats(-1, 1))
def test_linear_signals_come_through_exactly(fps, vx, slope):
    t, quality = video_frames(int(4 * fps), fps)
    centroid = np.column_stack([0.3 + vx * 0.05 * t, 0.1 + 0.02 * t])
    kappa = np.repeat((slope * t)[:, None], N_STATIONS, axis=1)
    behavior = to_control_rate(t, centroid, np.full(len(t), 0.5), kappa, quality)
    grid = np.arange(behavior.n_frames) / CONTROL_RATE_HZ
    np.testing.assert_allclose(behavior.t_s, grid, atol=1e-12)
    assert grid[-1] <= t[-1] + 1e-9 and t[-1] - grid[-1] < 1 / CONTROL_RATE_HZ
    np.testing.assert_allclose(behavior.kappa_bl[:, 0], slope * grid, atol=1e-9)
    np.testing.assert_allclose(behavior.xy_m[:, 0], 0.3 + vx * 0.05 * grid, atol=1e-9)  # a line stays a line
    np.testing.assert_allclose(behavior.speed_m_s, np.hypot(vx * 0.05, 0.02), atol=1e-9)
    assert behavior.clean.all()


def test_a_frame_is_clean_only_if_both_neighbours_are():
    t, quality = video_frames(64, 32.0)
    quality[10] = Quality.NO_BLOB
    centroid = np.zeros((64, 2))
    centroid[10] = np.nan
    behavior = to_control_rate(t, centroid, np.zeros(64), np.zeros((64, N_STATIONS)), quality)
    touching = np.flatnonzero((behavior.t_s > t[9]) & (behavior.t_s < t[11]))
    assert touching.size and (behavior.quality[touching] == Quality.NO_BLOB).all()
    assert np.isnan(behavior.xy_m[touching]).all()
    assert behavior.clean.sum() == behavior.n_frames - touching.size


def test_a_frame_on_a_video_instant_takes_that_frame_alone():
    t, quality = video_frames(33, 32.0)  # t = 1 s is video frame 32 and control frame 30
    quality[31] = Quality.DEGENERATE
    behavior = to_control_rate(t, np.zeros((33, 2)), np.zeros(33), np.zeros((33, N_STATIONS)), quality)
    assert behavior.t_s[-1] == pytest.approx(1.0) and behavior.quality[-1] == Quality.OK


def test_heading_is_interpolated_across_the_wrap():
    t, quality = video_frames(3, 15.0)  # 15 fps: the 30 Hz frame between two video frames is a midpoint
    heading = np.array([np.pi - 0.1, -np.pi + 0.1, -np.pi + 0.3])
    behavior = to_control_rate(t, np.zeros((3, 2)), heading, np.zeros((3, N_STATIONS)), quality)
    assert abs(abs(behavior.heading_rad[1]) - np.pi) < 1e-9


def test_nothing_is_invented_across_missing_video_frames():
    t = np.r_[np.arange(10), np.arange(40, 50)] / 30.0  # frames 10-39 were dropped by the camera
    quality = np.zeros(len(t), np.int8)
    behavior = to_control_rate(t, np.zeros((len(t), 2)), np.zeros(len(t)), np.zeros((len(t), N_STATIONS)), quality)
    inside = (behavior.t_s > t[9] + 1e-9) & (behavior.t_s < t[10] - 1e-9)
    assert inside.sum() == 30  # the 30 Hz instants 10..39
    assert (behavior.quality[inside] == Quality.NO_BLOB).all() and np.isnan(behavior.kappa_bl[inside]).all()
    assert behavior.clean[~inside].all()


def test_rounded_timestamps_keep_the_last_frame():
    t = np.round(np.arange(31) / 30.0, 3)  # millisecond timestamps: 1.0 s is the 31st frame
    behavior = to_control_rate(t, np.zeros((31, 2)), np.zeros(31), np.zeros((31, N_STATIONS)), np.zeros(31, np.int8))
    assert behavior.n_frames == 31


def test_fewer_than_two_frames_is_an_error():
    with pytest.raises(ValueError, match="at least 2 video frames"):
        to_control_rate(np.zeros(1), np.zeros((1, 2)), np.zeros(1), np.zeros((1, N_STATIONS)), np.zeros(1, np.int8))
