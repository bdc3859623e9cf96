"""Extraction end to end on a synthetic recording, against its truth; outputs, CLI and bad input."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from v2sf_data.behavior.extract import ExtractionError, extract_recording, extract_top_video, save_extraction
from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_data.behavior.table import BEHAVIOR_SCHEMA, Behavior, Summary
from v2sf_data.blm import BLM, load_coefficients
from v2sf_data.contracts import CONTROL_DT_S, CONTROL_RATE_HZ, STATIONS
from v2sf_data.locomotion import dominant_frequency, swim_speed, tail_beat_frequency
from v2sf_data.recording import RecordingInfo
from v2sf_data.synth import SynthRequest, Truth, synthesize
from v2sf_data.video import VideoWriter

INTERIOR = (STATIONS >= 0.1) & (STATIONS <= 0.9)
BIN = Path(sys.executable).parent


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "v2sf-data"), *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return synthesize(tmp_path_factory.mktemp("recordings"), SynthRequest("white_bass", 1, 10.0, 1 / 3, seed=11))


@pytest.fixture(scope="module")
def extraction(recording):
    return extract_recording(recording)


def truth_on(behavior: Behavior, truth: Truth, values: np.ndarray) -> np.ndarray:
    flat = values.reshape(len(truth.t_s), -1)
    return np.column_stack([np.interp(behavior.t_s, truth.t_s, column) for column in flat.T]).reshape(
        (behavior.n_frames,) + values.shape[1:])


def test_extraction_meets_the_accuracy_targets(recording, extraction):
    truth = Truth.load(recording / "truth.npz")
    behavior, summary = extraction.behavior, extraction.summary
    clean = behavior.clean
    assert clean.mean() >= 0.9
    kappa_true = truth_on(behavior, truth, truth.kappa_bl)
    rmse = np.sqrt(np.mean((behavior.kappa_bl[clean][:, INTERIOR] - kappa_true[clean][:, INTERIOR]) ** 2))
    assert rmse <= 0.25
    assert abs(summary.body_length_m / truth.body_length_m - 1) <= 0.05
    assert summary.size_source == "front_view"
    assert abs(summary.body_length_top_m / truth.body_length_m - 1) <= 0.05
    frequency_true = dominant_frequency(kappa_true, CONTROL_DT_S)
    assert abs(summary.dominant_freq_hz - frequency_true) <= 0.05
    assert abs(summary.tailbeat_freq_hz - tail_beat_frequency(kappa_true, CONTROL_DT_S)) <= 0.05
    path_true = np.where(clean[:, None], truth_on(behavior, truth, truth.centroid_m[:, :2]), np.nan)
    speed_true = swim_speed(path_true, CONTROL_DT_S, truth.body_length_m)
    assert abs(summary.swim_speed_bl_s / speed_true - 1) <= 0.05
    centre_error = np.linalg.norm(behavior.xy_m[clean] - path_true[clean], axis=1)
    assert np.median(centre_error) < 0.02 * truth.body_length_m
    heading_true = truth_on(behavior, truth, np.unwrap(truth.heading_rad))
    heading_error = np.angle(np.exp(1j * (behavior.heading_rad[clean] - heading_true[clean])))
    assert np.median(np.abs(heading_error)) < np.radians(5)  # head first, in the tank frame


def test_the_time_base_is_30_hz_from_the_first_frame(recording, extraction):
    info = RecordingInfo.load(recording)
    behavior, summary = extraction.behavior, extraction.summary
    np.testing.assert_allclose(behavior.t_s, np.arange(behavior.n_frames) / CONTROL_RATE_HZ, atol=1e-12)
    assert behavior.n_frames == int(np.floor((info.n_frames - 1) / info.fps * CONTROL_RATE_HZ + 1e-9)) + 1
    assert summary.n_frames == behavior.n_frames and summary.n_clean == int(behavior.clean.sum())
    assert sum(summary.quality_counts.values()) == behavior.n_frames
    assert summary.video["frames_decoded"] == summary.video["frames_expected"] == info.n_frames


def test_outputs_round_trip_with_their_schema(tmp_path, extraction):
    save_extraction(extraction, tmp_path)
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "behavior.parquet")
    assert table.schema.equals(BEHAVIOR_SCHEMA, check_metadata=False)
    assert table.schema.field("curvature").type.list_size == 20
    loaded = Behavior.load(tmp_path / "behavior.parquet")
    np.testing.assert_array_equal(loaded.quality, extraction.behavior.quality)
    np.testing.assert_allclose(loaded.kappa_bl, extraction.behavior.kappa_bl, rtol=1e-6, atol=1e-6)  # float32
    np.testing.assert_array_equal(loaded.xy_m, extraction.behavior.xy_m)
    assert Summary.load(tmp_path / "summary.json") == extraction.summary
    assert sorted(path.name for path in tmp_path.iterdir()) == ["behavior.parquet", "canonical.json", "canonical.png",
                                                                "canonical_faint_mask.png", "canonical_mask.png",
                                                                "profiles.npz", "summary.json"]
    profiles = BodyProfiles.load(tmp_path / "profiles.npz")
    np.testing.assert_array_equal(profiles.half_height_bl, extraction.profiles.half_height_bl)
    assert profiles.body_length_m == extraction.summary.body_length_m


def test_extract_and_blm_commands(tmp_path, recording):
    out = tmp_path / "fish"
    result = cli("extract", str(recording), "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "frames clean" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert {"body_length_m", "size_source", "n_frames", "n_clean", "dominant_freq_hz", "swim_speed_bl_s"} <= set(summary)
    result = cli("blm", str(out), "--modes", "3")
    assert result.returncode == 0, result.stderr
    blm = BLM.load(out / "blm.npz")
    assert blm.n_modes == 3 and blm.basis_source == "own"
    coefficients = load_coefficients(out / "blm.npz")
    behavior = Behavior.load(out / "behavior.parquet")
    assert coefficients.shape == (behavior.n_frames, 3)
    assert np.isfinite(coefficients[behavior.clean]).all() and np.isnan(coefficients[~behavior.clean]).all()
    report = json.loads((out / "blm.json").read_text())
    assert report["held_out_rmse"] < 0.5 and report["n_clean"] == summary["n_clean"]


def test_many_recordings_resume_and_report_failures(tmp_path, recording):
    root = tmp_path / "recordings"
    shutil.copytree(recording, root / "white_bass" / recording.name)
    broken = root / "white_bass" / "white_bass_009"
    shutil.copytree(recording, broken)
    (broken / "top.mp4").write_bytes(b"\0" * 1000)
    out = tmp_path / "out"
    result = cli("extract", str(root), "--out", str(out), "--workers", "2")
    assert result.returncode == 1
    assert "white_bass_009" in result.stderr and "not a readable video" in result.stderr
    assert (out / recording.name / "summary.json").is_file()
    assert not (out / "white_bass_009").exists()
    again = cli("extract", str(root), "--out", str(out), "--workers", "1")
    assert "1 already extracted" in again.stdout


def test_bare_top_video(tmp_path, recording, extraction):
    info = RecordingInfo.load(recording)
    camera = info.cameras["top"]
    result = extract_top_video(recording / "top.mp4", camera.px_per_m, "white_bass")
    assert result.summary.size_source == "top_view"
    assert result.summary.body_length_m == pytest.approx(extraction.summary.body_length_top_m, rel=1e-6)
    np.testing.assert_allclose(result.behavior.kappa_bl[result.behavior.clean].mean(0),
                               extraction.behavior.kappa_bl[extraction.behavior.clean].mean(0), atol=0.05)
    with pytest.raises(ExtractionError, match="outside the plausible.*px-per-metre"):
        extract_top_video(recording / "top.mp4", camera.px_per_m / 50, "white_bass")
    result = cli("extract-video", str(recording / "top.mp4"), "--px-per-m", str(camera.px_per_m * 100),
                 "--species", "white_bass", "--out", str(tmp_path / "bad"))
    assert result.returncode == 1 and "plausible" in result.stderr.strip().splitlines()[-1]  # after the progress bar
    assert not (tmp_path / "bad" / "summary.json").exists()


def test_a_video_without_a_fish_is_an_error_not_a_result(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "empty.mp4"
    with VideoWriter(path, 128, 96, fps=30) as writer:
        for _ in range(40):
            writer.write(np.clip(200 + rng.normal(0, 2, (96, 128, 3)), 0, 255).astype(np.uint8))
    with pytest.raises(ExtractionError, match="no fish found"):
        extract_top_video(path, 400.0, "bluegill")


def test_a_truncated_recording_keeps_what_it_has(tmp_path, recording):
    copy = shutil.copytree(recording, tmp_path / "cut")
    top = copy / "top.mp4"
    top.write_bytes(top.read_bytes()[: top.stat().st_size // 2])
    with pytest.raises(ValueError, match="cut short"):
        extract_recording(copy)


def test_the_canonical_frame_is_the_best_scored_side_on_frame(tmp_path, extraction, recording):
    from v2sf_data.behavior.canonical import CandidateKeeper, choose_canonical, crop_frames, frame_scores
    from v2sf_data.behavior.tracking import track_fish
    from v2sf_data.recording import RecordingInfo

    canonical, crop, mask, faint = extraction.canonical
    info = RecordingInfo.load(recording)
    top = track_fish(recording / "top.mp4", info.cameras["top"], info.tank)
    keeper = CandidateKeeper(top, info.sync_offset_s, n_keep=2)
    front = track_fish(recording / "front.mp4", info.cameras["front"], info.tank, on_measured=keeper.offer)
    scores = frame_scores(top, front, info.sync_offset_s)
    assert canonical.index == int(np.argmax(scores["score"])) and canonical.score == pytest.approx(scores["score"].max())
    # the frame kept during tracking is the one decoding the video again gives, pixel for pixel
    assert len(keeper.frames) == 2 and canonical.index in keeper.frames
    args = (recording / "front.mp4", info.cameras["front"], info.tank, [choose_canonical(top, front, info.sync_offset_s)])
    (from_kept, decoded) = (crop_frames(*args, background=front.background, kept=keeper.frames)[0],
                            crop_frames(*args, background=front.background)[0])
    assert from_kept[0] == decoded[0] and all(np.array_equal(a, b) for a, b in zip(from_kept[1:], decoded[1:]))
    np.testing.assert_array_equal(from_kept[1], crop)
    assert all(0 <= value <= 1 for value in (canonical.lateral, canonical.straight_front, canonical.straight_top, canonical.area))
    assert canonical.lateral >= 0.9 and canonical.straight_front >= 0.95
    assert crop.shape[:2] == mask.shape and crop.shape[1] > 2 * crop.shape[0]  # a fish seen from the side is long
    assert 0.2 < mask.mean() < 0.9 and mask[:, 0].sum() == 0 and mask[:, -1].sum() == 0  # padded: the fish inside
    assert faint.shape == mask.shape and faint[mask].all() and faint.sum() > 1.05 * mask.sum()  # the body and its fins
    assert faint[:, 0].sum() == faint[:, -1].sum() == faint[0].sum() == faint[-1].sum() == 0  # the fins inside too
