"""H.264 MP4 writing and reading."""

import av
import numpy as np
import pytest

from v2sf_data.video import FrameReader, VideoError, VideoWriter, read_frames, sample_luma, video_info


def gradient_frames(n: int, height: int = 48, width: int = 64) -> list[np.ndarray]:
    v, u = np.mgrid[0:height, 0:width]
    return [np.stack([(u * 4 + 8 * i) % 256, v * 5, np.full_like(u, 128)], axis=2).astype(np.uint8) for i in range(n)]


def test_round_trip_keeps_count_timing_and_content(tmp_path):
    path = tmp_path / "clip.mp4"
    frames = gradient_frames(10)
    with VideoWriter(path, 64, 48, fps=32) as writer:
        for frame in frames:
            writer.write(frame)
    info = video_info(path)
    assert (info.n_frames, info.fps, info.width, info.height, info.codec) == (10, 32.0, 64, 48, "h264")
    decoded = list(read_frames(path))
    assert [t for t, _ in decoded] == pytest.approx([i / 32 for i in range(10)])
    for (_, image), original in zip(decoded, frames):
        assert np.abs(image.astype(int) - original).mean() < 6  # lossy, but the same picture


def test_video_appears_only_when_complete(tmp_path):
    path = tmp_path / "clip.mp4"
    with pytest.raises(RuntimeError):
        with VideoWriter(path, 64, 48, fps=32) as writer:
            writer.write(gradient_frames(1)[0])
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_bad_sizes_are_refused(tmp_path):
    with pytest.raises(ValueError, match="must be even"):
        VideoWriter(tmp_path / "odd.mp4", 63, 48, fps=32)
    with VideoWriter(tmp_path / "ok.mp4", 64, 48, fps=32) as writer:
        with pytest.raises(ValueError, match=r"frame must be uint8 of shape \(48, 64, 3\)"):
            writer.write(np.zeros((48, 64), np.uint8))
        writer.write(gradient_frames(1)[0])


def write_clip(path, n=70, fps=32):
    with VideoWriter(path, 64, 48, fps=fps) as writer:
        for frame in gradient_frames(n):
            writer.write(frame)
    return path


def test_luma_frames_match_the_picture_and_keyframes_come_every_second(tmp_path):
    path = write_clip(tmp_path / "clip.mp4")
    info = video_info(path)
    assert info.n_keyframes == 3  # frames 0, 32, 64
    grey = [image for _, image in FrameReader(path, luma=True)]
    rgb = [image for _, image in read_frames(path)]
    assert grey[0].shape == (48, 64) and grey[0].dtype == np.uint8
    luma = rgb[5] @ np.array([0.299, 0.587, 0.114])  # BT.601 (limited range: 16-235)
    assert np.corrcoef(grey[5].ravel(), luma.ravel())[0, 1] > 0.99
    samples = sample_luma(path, 4)  # 3 keyframes >= 4 // 2: the keyframes alone are decoded
    assert [sample.tobytes() for sample in samples] == [grey[index].tobytes() for index in (0, 32, 64)]
    assert [s.tobytes() for s in sample_luma(path, 2)] == [grey[index].tobytes() for index in (0, 64)]
    assert len(sample_luma(path, 20)) == 20  # too few keyframes: a full pass, every k-th frame


def test_a_truncated_video_ends_early_with_a_reason(tmp_path):
    original = av.open(str(write_clip(tmp_path / "clip.mp4")))
    streamable = tmp_path / "faststart.mp4"  # index first, as web-ready files are: a cut copy still opens
    with av.open(str(streamable), "w", options={"movflags": "faststart"}) as out:
        stream = out.add_stream_from_template(original.streams.video[0])
        for packet in original.demux(original.streams.video[0]):
            if packet.dts is not None:
                packet.stream = stream
                out.mux(packet)
    original.close()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(streamable.read_bytes()[: streamable.stat().st_size * 2 // 3])
    reader = FrameReader(cut, luma=True)
    frames = list(reader)
    assert 0 < len(frames) < 70 and reader.frames_read == len(frames)
    assert reader.error and "decoding stopped" in reader.error
    info = video_info(cut)
    assert info.n_frames < info.n_frames_declared == 70

    unfinished = tmp_path / "unfinished.mp4"  # index last (as this project writes): a cut file does not open
    unfinished.write_bytes((tmp_path / "clip.mp4").read_bytes()[:2000])
    with pytest.raises(VideoError, match="cut short"):
        video_info(unfinished)


@pytest.mark.parametrize("content, message", [(None, "no such video file"), (b"not a video at all" * 100, "not a readable video")])
def test_unreadable_files_raise_a_clear_error(tmp_path, content, message):
    path = tmp_path / "bad.mp4"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(VideoError, match=message):
        video_info(path)
    with pytest.raises(VideoError, match=message):
        list(FrameReader(path))
