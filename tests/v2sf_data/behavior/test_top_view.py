"""Top-view segmentation and contour midlines, frame by frame, against the synthetic truth."""

import numpy as np
import pytest

from v2sf_data.behavior.contour_midline import midline_from_contour, orient
from v2sf_data.behavior.segmentation import Background, find_fish, view_mask
from v2sf_data.contracts import STATIONS
from v2sf_data.midline import curvature_at_stations
from v2sf_data.recording import RecordingInfo
from v2sf_data.synth import SynthRequest, Truth, synthesize
from v2sf_data.video import FrameReader

INTERIOR = (STATIONS >= 0.1) & (STATIONS <= 0.9)


@pytest.fixture(scope="module", params=["bluegill", "brown_trout"])
def recording(request, tmp_path_factory):
    directory = synthesize(tmp_path_factory.mktemp("top"), SynthRequest(request.param, 1, 3.0, 1 / 3, seed=4))
    info = RecordingInfo.load(directory)
    frames = [image.copy() for _, image in FrameReader(directory / "top.mp4", luma=True)]
    return info, Truth.load(directory / "truth.npz"), frames


def track(info, truth, frames):
    camera = info.cameras["top"]
    background = Background.from_frames(frames[::8], view_mask(camera, info.tank))
    body_px = truth.body_length_m * camera.px_per_m
    previous_centroid = previous_head = None
    for frame in frames:
        blob = find_fish(frame, background, previous_centroid, body_px)
        line = orient(midline_from_contour(blob.contour, blob.centroid), previous_head)
        previous_centroid, previous_head = blob.centroid, line.points[0]
        yield blob, line


def test_the_fish_is_found_where_it_is(recording):
    info, truth, frames = recording
    camera = info.cameras["top"]
    for index, (blob, _) in enumerate(track(info, truth, frames)):
        centroid = camera.unproject(blob.centroid[None])[0, :2]
        assert np.linalg.norm(centroid - truth.centroid_m[index, :2]) < 0.05 * truth.body_length_m


def test_midline_head_length_and_curvature(recording):
    info, truth, frames = recording
    camera = info.cameras["top"]
    body_px = truth.body_length_m * camera.px_per_m
    errors, head_first, lengths = [], [], []
    for index, (_, line) in enumerate(track(info, truth, frames)):
        xy = camera.unproject(line.points)[:, :2]
        kappa = curvature_at_stations(xy, truth.body_length_m, noise_bl=0.4 / body_px)
        errors.append(np.sqrt(np.mean((kappa[INTERIOR] - truth.kappa_bl[index, INTERIOR]) ** 2)))
        head, tail = truth.midline_m[index, 0, :2], truth.midline_m[index, -1, :2]
        head_first.append(np.linalg.norm(xy[0] - head) < np.linalg.norm(xy[0] - tail))
        lengths.append(line.length / body_px)
    assert np.median(errors) <= 0.25
    assert np.mean(head_first) >= 0.95
    assert abs(np.median(lengths) - 1) <= 0.05


def test_no_fish_no_blob(recording):
    info, _, frames = recording
    background = Background.from_frames(frames[::8], view_mask(info.cameras["top"], info.tank))
    assert find_fish(background.image, background) is None


def test_egg_shaped_outline_has_its_head_at_the_wide_end():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x = 50 * np.cos(t)
    y = 10 * np.sin(t) * (1 + 0.4 * np.cos(t))  # wider towards +x
    line = midline_from_contour(np.column_stack([x, y]) + 100, np.array([100.0, 100.0]))
    assert line.points[0, 0] > line.points[-1, 0]
    np.testing.assert_allclose(line.points[:, 1], 100, atol=1.0)
    with pytest.raises(ValueError, match="at least 8"):
        midline_from_contour(np.zeros((4, 2)), np.zeros(2))
