"""Video files: H.264 MP4 writing and frame reading with PyAV.

Videos are written as H.264 (libx264, yuv420p, no B-frames, single-threaded so the same
frames give the same bytes on every machine) in MP4, playable in the rerun viewer.
A video is written to a temporary name beside its target and renamed when complete,
so an interrupted write never leaves a file that looks finished.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from types import TracebackType

import av
import numpy as np

from v2sf_data.files import partial_path


@dataclass(frozen=True)
class EncoderSettings:
    """libx264 settings of every video this project writes."""

    crf: int = 20
    """Constant rate factor (lower = better quality; about 18 is visually lossless)."""
    preset: str = "ultrafast"
    """x264 speed/compression trade-off."""


DEFAULT_ENCODER = EncoderSettings()


class VideoWriter:
    """Write RGB frames ``(height, width, 3) uint8`` to an H.264 MP4 at ``fps``.

    Use as a context manager; the file appears at ``path`` only if the block finishes
    without an exception. Width and height must be even (yuv420p).
    """

    def __init__(self, path: str | os.PathLike, width: int, height: int, fps: float,
                 encoder: EncoderSettings = DEFAULT_ENCODER) -> None:
        if width % 2 or height % 2 or width < 2 or height < 2:
            raise ValueError(f"video size must be even and positive for yuv420p, got {width}x{height}")
        self.path = Path(path)
        self.width, self.height = int(width), int(height)
        self._partial = partial_path(self.path)
        self._container = av.open(str(self._partial), mode="w", format="mp4")
        rate = Fraction(fps).limit_denominator(1001)
        self._stream = self._container.add_stream("libx264", rate=rate)
        self._stream.width, self._stream.height, self._stream.pix_fmt = self.width, self.height, "yuv420p"
        self._stream.time_base = 1 / rate
        self._stream.options = {
            "crf": str(encoder.crf),
            "preset": encoder.preset,
            "x264-params": "bframes=0:threads=1",
        }
        self.frames_written = 0

    def write(self, frame: np.ndarray) -> None:
        """Append one RGB frame of shape ``(height, width, 3)``, dtype uint8."""
        if frame.shape != (self.height, self.width, 3) or frame.dtype != np.uint8:
            raise ValueError(
                f"frame must be uint8 of shape {(self.height, self.width, 3)}, got {frame.dtype} {frame.shape}"
            )
        video_frame = av.VideoFrame.from_ndarray(frame, format="rgb24")
        video_frame.pts = self.frames_written
        self._container.mux(self._stream.encode(video_frame))
        self.frames_written += 1

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None) -> None:
        try:
            if kind is None:
                self._container.mux(self._stream.encode())
            self._container.close()
        finally:
            if kind is None:
                os.replace(self._partial, self.path)
            else:
                self._partial.unlink(missing_ok=True)


@dataclass(frozen=True)
class VideoInfo:
    """What a video file says about itself."""

    n_frames: int
    fps: float
    width: int
    height: int
    codec: str


def video_info(path: str | os.PathLike) -> VideoInfo:
    """Frame count, rate, size and codec of the first video stream of ``path``."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        n_frames = stream.frames or sum(1 for _ in container.demux(stream) if _.size)
        return VideoInfo(n_frames, float(stream.average_rate), stream.width, stream.height, stream.codec_context.name)


def read_frames(path: str | os.PathLike) -> Iterator[tuple[float, np.ndarray]]:
    """Decode ``path`` frame by frame, yielding ``(time_s, rgb (height, width, 3) uint8)``.

    Streams: memory does not grow with the length of the video.
    """
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            yield float(frame.pts * stream.time_base), frame.to_ndarray(format="rgb24")
