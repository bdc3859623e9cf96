"""recording.json and the camera model."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from v2sf_data.recording import FRONT_ROTATION, PAPER_TANK, TOP_ROTATION, Camera, Generator, RecordingInfo

TOP = Camera("top", 912, 608, 1364.8, TOP_ROTATION, (0.381, 0.1495, 0.42), (0.381, 0.1495, 1.24))
FRONT = Camera("front", 912, 608, 1167.0, FRONT_ROTATION, (0.381, 0.0, 0.2225), (0.381, -0.78, 0.2225))


def info(**changes) -> RecordingInfo:
    values = dict(species="catfish", fish_id="catfish_002", fps=32.0, n_frames=640, cameras={"top": TOP, "front": FRONT},
                  truth="truth.npz", generator=Generator("v2sf-synth", "1.0", [0, 0, 2]))
    return RecordingInfo(**{**values, **changes})


def test_round_trip(tmp_path):
    original = info()
    original.save(tmp_path)
    assert RecordingInfo.load(tmp_path) == original
    assert json.loads((tmp_path / "recording.json").read_text())["cameras"]["top"]["px_per_m"] == 1364.8


def test_invalid_descriptions_are_named(tmp_path):
    with pytest.raises(ValueError, match="does not belong to species"):
        info(fish_id="bluegill_001")
    with pytest.raises(ValueError, match=r"missing \['front'\]"):
        info(cameras={"top": TOP})
    with pytest.raises(ValueError, match="no recording.json"):
        RecordingInfo.load(tmp_path)
    (tmp_path / "recording.json").write_text('{"species": "catfish"}')
    with pytest.raises(ValueError, match="not a valid recording description"):
        RecordingInfo.load(tmp_path)


coordinates = arrays(float, (5, 3), elements=st.floats(-1, 1))


@given(coordinates)
def test_top_view_maps_tank_frame_with_image_y_flipped(points):
    pixels = TOP.project(points)
    np.testing.assert_allclose(np.diff(pixels[:, 0]), np.diff(points[:, 0]) * TOP.px_per_m, atol=1e-9)
    np.testing.assert_allclose(np.diff(pixels[:, 1]), -np.diff(points[:, 1]) * TOP.px_per_m, atol=1e-9)
    on_surface = TOP.unproject(pixels, depth_m=0.0)
    np.testing.assert_allclose(on_surface[:, :2], points[:, :2], atol=1e-9)


@given(coordinates)
def test_front_view_sees_length_and_height(points):
    pixels = FRONT.project(points)
    np.testing.assert_allclose(np.diff(pixels[:, 1]), -np.diff(points[:, 2]) * FRONT.px_per_m, atol=1e-9)
    back = FRONT.unproject(pixels, depth_m=0.1)
    np.testing.assert_allclose(back[:, [0, 2]], points[:, [0, 2]], atol=1e-9)
    np.testing.assert_allclose(back[:, 1], 0.1)


def test_camera_axes_are_right_handed():
    for rotation in (TOP_ROTATION, FRONT_ROTATION):
        axes = np.asarray(rotation)
        np.testing.assert_allclose(np.cross(axes[0], axes[1]), axes[2])
    assert PAPER_TANK.water_depth_m == 0.42
