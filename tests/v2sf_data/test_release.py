"""The public release's layout: pairing, calibration, staging, bad input, and a build straight from a release root."""

import json
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.behavior.segmentation import Background, view_mask
from v2sf_data.behavior.streaming import StreamingPreset, lagged_backgrounds
from v2sf_data.build import BuildError, build_release
from v2sf_data.cli import main
from v2sf_data.recording import PAPER_TANK, RecordingInfo
from v2sf_data.release import (FRONT_ESTIMATED, RAW_VIDEO_DIR, RELEASE_CALIBRATION, RESIZED, SPECIES_UNKNOWN,
                               release_cameras, scan_release, sha256_file, stage_release)
from v2sf_data.synth import SynthSettings
from v2sf_data.synth.release import TRUTH_DIR, synthesize_release
from v2sf_data.video import video_info


def touch(root, *names):
    for name in names:
        path = root / RAW_VIDEO_DIR / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")


def test_pairs_by_number_and_names_every_misfit(tmp_path):
    touch(tmp_path, "brook_trout/top001.mp4", "brook_trout/front001.mp4", "brook_trout/top011.mp4",
          "brook_trout/front011.mp4", "brook_trout/top004.mp4", "brook_trout/front007.mp4", "brook_trout/Top002.mp4",
          "brook_trout/notes.txt", "brook_trout/.DS_Store", "brook_trout/fish_sizes.json", "goldfish/top001.mp4",
          "bluegil/top001.mp4")
    scan = scan_release(tmp_path)
    assert [f.fish_id for f in scan.fish] == ["brook_trout_001", "brook_trout_011"]
    report = "\n".join(scan.problems)
    assert "brook_trout/top004.mp4: no front004.mp4 beside it; fish brook_trout_004 skipped" in report
    assert "brook_trout/front007.mp4: no top007.mp4 beside it" in report
    assert "Top002.mp4: name does not match top<NNN>.mp4" in report and "notes.txt: name does not match" in report
    assert "goldfish/: unknown species folder 'goldfish'" in report
    assert "bluegil/: unknown species folder 'bluegil' (did you mean 'bluegill'?)" in report
    assert len(scan.problems) == 6  # hidden files and fish_sizes.json are not problems
    only = scan_release(tmp_path, fish=["brook_trout_011", "brook_trout_010"])
    assert [f.fish_id for f in only.fish] == ["brook_trout_011"]
    assert any(line.startswith("brook_trout_010: selected with --fish but not in") for line in only.problems)
    with pytest.raises(ValueError, match="--species 'catfsh' is not a release species \\(did you mean 'catfish'"):
        scan_release(tmp_path, species=["catfsh"])
    with pytest.raises(ValueError, match="no data/raw_videos/ folder; not a release root"):
        scan_release(tmp_path / RAW_VIDEO_DIR)


def test_calibration_table_and_flags():
    assert RELEASE_CALIBRATION.front("white_bass").px_per_inch == 89.4
    assert RELEASE_CALIBRATION.front("brook_trout").flags == (FRONT_ESTIMATED,)
    assert RELEASE_CALIBRATION.front("zebrafish").px_per_inch == 88.5
    assert SPECIES_UNKNOWN in RELEASE_CALIBRATION.front("zebrafish").flags
    full, quarter = release_cameras(2736, 1824, "catfish"), release_cameras(684, 456, "catfish")
    assert full["top"].px_per_m == pytest.approx(104 / 0.0254) and full["front"].px_per_m == pytest.approx(88.5 / 0.0254)
    assert quarter["top"].px_per_m == pytest.approx(full["top"].px_per_m / 4)


def test_synth_release_layout(tmp_path):
    synthesize_release(tmp_path, SynthSettings(fish_per_species=1, seconds=1.0, scale=0.1, seed=1), ("catfish",),
                       workers=1, progress=False)
    videos = sorted(p.relative_to(tmp_path).as_posix() for p in (tmp_path / "data").rglob("*.mp4"))
    assert videos == ["data/raw_videos/catfish/front001.mp4", "data/raw_videos/catfish/top001.mp4"]
    info = video_info(tmp_path / videos[1])
    assert (info.fps, info.n_frames, info.n_keyframes, info.codec) == (32.0, 32, 1, "h264")
    assert (tmp_path / TRUTH_DIR / "catfish" / "catfish_001" / "truth.npz").is_file()
    assert (tmp_path / "README.md").is_file()
    assert [f.fish_id for f in scan_release(tmp_path).fish] == ["catfish_001"]


def test_synth_release_encodings_by_name(tmp_path, capsys):
    """``--encoding camera``: High profile (CABAC, deblocking) with one keyframe; the default, ultrafast, is
    Constrained Baseline at the release's crf; ``--crf`` sets another quality (fewer bytes at a higher one);
    the names are the encoder table's own."""
    import av

    from v2sf_data.cli import RELEASE_ENCODINGS
    from v2sf_data.video import RELEASE_BYTES_CRF, SINGLE_KEYFRAME_ENCODINGS

    assert set(RELEASE_ENCODINGS) == set(SINGLE_KEYFRAME_ENCODINGS)
    profiles, sizes = {}, {}
    for name, flags in (("default", []), ("camera", ["--encoding", "camera"]), ("crf 30", ["--crf", "30"])):
        out = tmp_path / name.replace(" ", "-")
        main(["synth", str(out), "--layout", "release", "--species", "catfish", "--seconds", "0.5", "--scale", "0.1",
              "--workers", "1", *flags])
        top = out / RAW_VIDEO_DIR / "catfish" / "top001.mp4"
        assert video_info(top).n_keyframes == 1
        with av.open(str(top)) as container:
            profiles[name] = container.streams.video[0].profile
        sizes[name] = top.stat().st_size
    assert profiles == {"default": "Constrained Baseline", "camera": "High", "crf 30": "Constrained Baseline"}
    assert sizes["crf 30"] < sizes["default"]  # the same frames at a lower quality
    printed = capsys.readouterr().out
    assert f"ultrafast encoding at crf {RELEASE_BYTES_CRF:g}" in printed and "camera encoding at crf 20" in printed
    assert "ultrafast encoding at crf 30" in printed
    for flag in (["--encoding", "camera"], ["--crf", "18"]):
        assert main(["synth", str(tmp_path / "recordings"), *flag, "--seconds", "0.5", "--scale", "0.1"]) != 0
        assert not (tmp_path / "recordings").exists()
        assert f"{flag[0]} chooses the release layout's" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["synth", str(tmp_path / "bad"), "--layout", "release", "--crf", "52"])
    assert "--crf must be a number in 0-51" in capsys.readouterr().err


def test_synth_release_refuses_a_fish_made_with_other_encoder_settings(tmp_path, capsys):
    """A fish already made is kept when asked for again with the same settings, and refused (one line, nothing
    touched) when asked for with another ``--crf`` or ``--encoding``, or when its settings were never recorded."""
    from v2sf_data.synth.release import ENCODING_FILE

    def synth(*flags: str) -> int:
        return main(["synth", str(tmp_path), "--layout", "release", "--species", "catfish", "--seconds", "0.5",
                     "--scale", "0.1", "--workers", "1", *flags])

    assert synth() == 0
    top = tmp_path / RAW_VIDEO_DIR / "catfish" / "top001.mp4"
    made = sha256_file(top)
    capsys.readouterr()
    assert synth() == 0 and "1 already there, making 0" in capsys.readouterr().out
    for flags in (["--crf", "30"], ["--encoding", "camera"]):
        assert synth(*flags) != 0
        error = capsys.readouterr().err
        assert "catfish_001" in error and "was made with encoder settings" in error and "remove" in error
        assert len(error.strip().splitlines()) == 1
    (tmp_path / TRUTH_DIR / "catfish" / "catfish_001" / ENCODING_FILE).unlink()
    assert synth() != 0 and "unrecorded encoder settings" in capsys.readouterr().err
    assert sha256_file(top) == made


def test_streaming_background_holds_a_bounded_lag():
    mask = view_mask(release_cameras(64, 48, "catfish")["top"], PAPER_TANK)
    frames = [(k / 32, np.full((48, 64), 100 + k % 7, np.uint8)) for k in range(200)]
    held = []

    def source():
        for k, frame in enumerate(frames):
            held.append(k)
            yield frame

    out = []
    for t, frame, background in lagged_backgrounds(source(), mask, 32.0, [frames[0][1]] * 3,
                                                   StreamingPreset(warmup_s=1.0, lag_s=0.5, sample_interval_s=1.0)):
        assert len(held) - len(out) <= 17  # decoded but not yet handed on: the lag (16 frames), never the video
        out.append(t)
        assert background.image.shape == (48, 64)
    assert out == [t for t, _ in frames]


@settings(max_examples=30, deadline=None, derandomize=True)
@given(n_frames=st.integers(1, 90), lag_s=st.sampled_from([0.05, 0.2, 0.5, 1.0]),
       interval_s=st.sampled_from([0.1, 0.3, 0.6, 1.0]), warmup_s=st.sampled_from([0.0, 0.5, 1.5]),
       seed=st.integers(0, 2**16))
def test_streaming_background_is_the_lagged_rule_and_hands_on_settled_frames_at_once(n_frames, lag_s, interval_s,
                                                                                      warmup_s, seed):
    """Each frame's background is the median of the samples up to ``lag`` frames after it (all of them near
    the end), exactly as a strict lag gives; a frame is handed on as soon as the last sample of that stretch
    is decoded (at once where there is none: it is tracked while in cache); the memory bound stays the lag."""
    fps, shape = 20.0, (6, 8)
    rng = np.random.default_rng(seed)
    frames = [rng.integers(0, 256, shape, dtype=np.uint8) for _ in range(n_frames)]
    initial = [rng.integers(0, 256, shape, dtype=np.uint8) for _ in range(3)]
    mask = np.ones(shape, bool)
    preset = StreamingPreset(warmup_s=warmup_s, lag_s=lag_s, sample_interval_s=interval_s)
    lag, interval = max(1, round(lag_s * fps)), max(1, round(interval_s * fps))
    sampled = [k for k in range(n_frames) if k > 0 and k % interval == 0 and k / fps > warmup_s]
    decoded = []

    def source():
        for k, frame in enumerate(frames):
            decoded.append(k)
            yield k / fps, frame

    out = list(enumerate(lagged_backgrounds(source(), mask, fps, initial, preset)))
    assert [t for _, (t, _, _) in out] == [k / fps for k in range(n_frames)]
    for i, (_, frame, background) in out:
        assert frame is frames[i]
        ring = [*initial, *(frames[k] for k in sampled if k <= min(i + lag, n_frames - 1))][-9:]
        np.testing.assert_array_equal(background.image, Background.from_frames(ring, mask).image)
    handed, decoded[:] = [], []  # when each frame is handed on: the count of frames decoded by then
    for _ in lagged_backgrounds(source(), mask, fps, initial, preset):
        handed.append(len(decoded))
    expected = []
    due = [k for k in range(1, n_frames + lag + 1) if k % interval == 0 and k / fps > warmup_s]  # the end is not
    for i in range(n_frames):  # known ahead: once the last sample due up to i + lag is decoded (or the video ends)
        last = max([i, *(k for k in due if k <= i + lag)])
        expected.append(min(last + 1, n_frames))
    assert handed == expected
    assert max(h - i for i, h in enumerate(handed)) <= lag + 1


@pytest.mark.parametrize("field, value", [("warmup_s", float("nan")), ("warmup_s", -1.0), ("lag_s", float("inf")),
                                          ("sample_interval_s", 0.0)])
def test_streaming_preset_refuses_what_would_never_sample(field, value):
    with pytest.raises(ValueError, match=f"StreamingPreset.{field} must be a finite number of seconds"):
        StreamingPreset(**{field: value})


def test_staging_names_unreadable_videos_and_keeps_the_hashes(tiny_release, tmp_path):
    root = tmp_path / "release"
    shutil.copytree(tiny_release, root)
    raw = root / RAW_VIDEO_DIR / "bluegill"
    (raw / "top005.mp4").write_bytes((raw / "top001.mp4").read_bytes()[:4000])  # cut short: no index
    (raw / "front005.mp4").write_bytes((raw / "front001.mp4").read_bytes())
    (raw / "top006.mp4").write_bytes(b"not a video at all")
    (raw / "front006.mp4").write_bytes((raw / "front001.mp4").read_bytes())
    (raw / "top008.mp4").write_bytes((raw / "top001.mp4").read_bytes())
    (raw / "front008.mp4").write_bytes((raw / "front001.mp4").read_bytes().replace(b"avc1", b"zzzz"))  # a codec unknown to FFmpeg
    (raw / "fish_sizes.json").write_text(json.dumps({"per_fish": {"003": {"length_m": 0.0712, "suspect": False}}}))
    folders, problems = stage_release(scan_release(root), tmp_path / "staged")
    assert [f.name for f in folders] == ["bluegill_001", "bluegill_003"]
    assert len(problems) == 3 and problems[0].startswith("bluegill_005: ") and "top005.mp4" in problems[0]
    assert problems[1].startswith("bluegill_006: ") and "not a readable video" in problems[1]
    assert problems[2].startswith("bluegill_008: ") and "front008.mp4: cannot decode it (no decoder for its video codec" in problems[2]
    assert "re-encode it to H.264" in problems[2] and "\n" not in problems[2]
    info = RecordingInfo.load(folders[1])
    assert info.extra["release"]["top"]["path"] == "data/raw_videos/bluegill/top003.mp4"
    assert info.extra["release"]["top"]["sha256"] == sha256_file(raw / "top003.mp4")
    assert info.extra["release"]["top"]["n_keyframes"] == 1 and info.extra["release"]["top"]["codec"] == "h264"
    assert RESIZED in info.extra["calibration"]["flags"]
    assert info.extra["release"]["reference_body_length_m"] == 0.0712  # a cross-check, never the length itself
    assert RecordingInfo.load(folders[0]).extra["release"]["reference_body_length_m"] is None


def test_cli_build_of_a_release_with_only_bad_input_names_each(tmp_path, capsys):
    touch(tmp_path, "catfish/top002.mp4", "koi/top001.mp4")
    assert main(["build", str(tmp_path), str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "no fish to build" in err and "catfish/top002.mp4: no front002.mp4" in err and "koi/: unknown species" in err
    with pytest.raises(BuildError, match="no fish to build"):
        build_release(tmp_path, tmp_path / "out2", progress=False)
    assert main(["build", str(tmp_path / "nothing"), str(tmp_path / "o"), "--species", "catfish"]) == 1
    assert "select fish of a release root" in capsys.readouterr().err
