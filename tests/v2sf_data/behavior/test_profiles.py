"""Body profiles from the two tracked views, against the synthetic body plan."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from v2sf_data.behavior.tracking import track_fish
from v2sf_data.recording import RecordingInfo
from v2sf_data.synth import BODY_PLANS, SynthRequest, Truth, synthesize
from v2sf_sim.assets.mesh import body_mesh
from v2sf_data.behavior.profiles import ProfilePreset, half_extent_profile, measure_profiles


@pytest.fixture(scope="module")
def sturgeon(tmp_path_factory):
    recording = synthesize(tmp_path_factory.mktemp("profiles"), SynthRequest("lake_sturgeon", 1, 8.0, 1 / 3, seed=2))
    info = RecordingInfo.load(recording)
    top = track_fish(recording / "top.mp4", info.cameras["top"], info.tank)
    front = track_fish(recording / "front.mp4", info.cameras["front"], info.tank)
    return info, Truth.load(recording / info.truth), top, front


def test_profiles_match_the_body_plan(sturgeon):
    info, truth, top, front = sturgeon
    profiles = measure_profiles(top, front, truth.body_length_m, info.sync_offset_s)
    plan = BODY_PLANS[info.species]
    width, height = plan.width(profiles.stations), plan.height(profiles.stations)
    assert np.sqrt(np.mean((profiles.half_width_bl - width) ** 2)) < 0.01
    assert np.sqrt(np.mean((profiles.half_height_bl - height) ** 2)) < 0.01
    true_volume = np.trapezoid(np.pi * width * height, profiles.stations) * truth.body_length_m**3
    assert abs(profiles.volume_m3 / true_volume - 1) < 0.10
    assert profiles.half_width_bl[0] == profiles.half_height_bl[-1] == 0.0  # the tips
    mesh = body_mesh(profiles)
    assert mesh.is_watertight and abs(mesh.volume / true_volume - 1) < 0.10


def test_too_few_frames_is_an_error(sturgeon):
    info, truth, top, front = sturgeon
    with pytest.raises(ValueError, match=r"top view: \d+ straight frames, a profile needs at least 100000"):
        measure_profiles(top, front, truth.body_length_m, info.sync_offset_s, ProfilePreset(min_frames=100_000))


def _ellipse_track(length_px: float, half_px: float, n_frames: int = 3):
    """A ViewTrack of a rasterised, lightly blurred ellipse (the fish's outline at its simplest),
    segmented at 45% of its contrast as segmentation does, its midline from the outline."""
    import cv2

    from v2sf_data.behavior.contour_midline import midline_from_contour
    from v2sf_data.behavior.tracking import ViewTrack

    size = (int(half_px * 2 + 20), int(length_px + 20))
    yy, xx = np.mgrid[0 : size[0], 0 : size[1]].astype(float)
    centre = np.array([size[1] / 2 + 0.3, size[0] / 2 + 0.2])
    supersample = 8  # area coverage of each pixel by the ellipse, 8 x 8 samples per pixel
    offsets = (np.arange(supersample) + 0.5) / supersample - 0.5
    coverage = np.zeros(size)
    for dy in offsets:
        for dx in offsets:
            coverage += (((xx + dx - centre[0]) / (length_px / 2)) ** 2 + ((yy + dy - centre[1]) / half_px) ** 2) <= 1
    image = cv2.GaussianBlur((coverage / supersample**2).astype(np.float32), (0, 0), 0.7)
    body = (image > 0.45 * image.max()).astype(np.uint8)
    contours, _ = cv2.findContours(body, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = max(contours, key=cv2.contourArea)[:, 0, :].astype(float)
    line = midline_from_contour(outline, outline.mean(axis=0))
    t = np.arange(n_frames, dtype=float)
    return ViewTrack(t, np.ones(n_frames, bool), np.zeros(n_frames, bool), np.tile(centre, (n_frames, 1)),
                     np.tile(line.points, (n_frames, 1, 1)), np.tile(line.half_width, (n_frames, 1)),
                     np.full(n_frames, float(body.sum())), n_frames, None)


@settings(max_examples=12, deadline=None)
@given(length_px=st.floats(50, 250), aspect=st.floats(0.03, 0.12))
def test_the_half_pixel_edge_correction_recovers_a_known_outline(length_px, aspect):
    """Corrected, the profile of a rasterised ellipse matches its true half-height within 0.25 px (median)
    over the middle of the body, at every size; uncorrected it is about half a pixel short.
    (The truth is taken where each station lies on the straight midline, so that the pointed
    tips, which the outline resolves less well, do not enter.)"""
    half_px = aspect * length_px
    assume(half_px >= 3.0)  # thinner outlines are quantised to whole pixels (a 1.7 px half-height reads 2.0)
    track = _ellipse_track(length_px, half_px)
    head, tail = track.midline_px[0, 0], track.midline_px[0, -1]
    centre_x, direction = (head[0] + tail[0]) / 2, np.sign(tail[0] - head[0])
    stations = np.linspace(0.25, 0.75, 11)
    frames = np.ones(len(track.t_s), bool)
    for edge_px, expected in ((0.5, 0.0), (0.0, -0.5)):
        length = track.midline_length_px[0] + 2 * edge_px
        x = head[0] - direction * edge_px + direction * stations * length
        truth_px = half_px * np.sqrt(np.clip(1 - ((x - centre_x) / (length_px / 2)) ** 2, 0, None))
        measured_px = half_extent_profile(track, frames, stations, edge_px) * length
        assert np.abs(np.median(measured_px - truth_px) - expected) < 0.25, (edge_px, measured_px - truth_px)


def test_a_negative_edge_is_an_error(sturgeon):
    _, _, top, _ = sturgeon
    with pytest.raises(ValueError, match="edge_px must be >= 0 pixels, got -1"):
        half_extent_profile(top, top.measured, np.linspace(0, 1, 5), edge_px=-1)
