"""H.264 MP4 writing and reading."""

import numpy as np
import pytest

from v2sf_data.video import VideoWriter, read_frames, video_info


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
