"""Body profiles from the two tracked views, against the synthetic body plan."""

import numpy as np
import pytest

from v2sf_data.behavior.tracking import track_fish
from v2sf_data.recording import RecordingInfo
from v2sf_data.synth import BODY_PLANS, SynthRequest, Truth, synthesize
from v2sf_sim.assets.mesh import body_mesh
from v2sf_data.behavior.profiles import ProfilePreset, measure_profiles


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
