"""Video files: H.264 MP4 writing, frame reading and AV1 clips with PyAV.

Videos are written as H.264 (libx264, yuv420p, no B-frames, single-threaded so the same
frames give the same bytes on every machine) in MP4, playable in the rerun web viewer and
in its native viewer where FFmpeg is installed. :func:`av1_clip` re-encodes chosen frames
as AV1 (PyAV's ``libsvtav1``), which rerun's native viewer decodes itself.
A video is written to a temporary name beside its target and renamed when complete,
so an interrupted write never leaves a file that looks finished.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path
from types import TracebackType

import av
import numpy as np

from v2sf_data.files import partial_path


@dataclass(frozen=True)
class EncoderSettings:
    """libx264 settings of every video this project writes."""

    crf: float = 20
    """Constant rate factor (lower = better quality and more bytes; about 18 is visually lossless)."""
    preset: str = "ultrafast"
    """x264 speed/compression trade-off."""
    keyframe_interval_s: float | None = 1.0
    """A keyframe every second: readers can sample the video cheaply (background estimation) and
    seek in it. None: a single keyframe at t = 0 and no scene-cut keyframes (as the public
    release's raw videos are)."""

    def x264_params(self, fps: float) -> str:
        """The ``x264-params`` option string at ``fps`` frames per second."""
        if self.keyframe_interval_s is None:
            return "bframes=0:threads=1:keyint=infinite:scenecut=0"
        return f"bframes=0:threads=1:keyint={max(1, round(fps * self.keyframe_interval_s))}"


DEFAULT_ENCODER = EncoderSettings()
SINGLE_KEYFRAME = EncoderSettings(keyframe_interval_s=None)
"""One keyframe at t = 0 and no scene-cut keyframes, as the public release's raw videos are (seeking is
O(n)), in the fastest-decoding H.264 there is (``ultrafast``: CAVLC entropy coding, no in-loop deblocking)."""
RELEASE_BYTES_CRF = 17.5
"""The crf at which ``ultrafast`` codes the synthetic tank's full-resolution frames in about the release's bytes:
35 KB a frame, where the release stores 28-34 (6.5 GB a species of 20 pairs of 150-180 s); crf 20 gives 10 KB."""
RELEASE_SINGLE_KEYFRAME = replace(SINGLE_KEYFRAME, crf=RELEASE_BYTES_CRF)
""":data:`SINGLE_KEYFRAME` at the release's bytes a frame: the cheapest H.264 to decode for that much data."""
CAMERA_SINGLE_KEYFRAME = EncoderSettings(preset="veryfast", keyframe_interval_s=None)
"""One keyframe at t = 0 in H.264 as cameras and archive encoders write it: High profile with CABAC entropy
coding and the in-loop deblocking filter (x264 ``veryfast``). At crf 20 it decodes 1.5x slower a frame than
:data:`SINGLE_KEYFRAME` at a quarter of its bytes (docs/extraction.md); the release's codec is not documented."""
SINGLE_KEYFRAME_ENCODINGS = {"ultrafast": RELEASE_SINGLE_KEYFRAME, "camera": CAMERA_SINGLE_KEYFRAME}
"""The single-keyframe encodings of release-shaped synthetic videos, by name (``--crf`` sets another quality)."""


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
        self._frame_time_base = Fraction(1) / rate
        self._stream.options = {
            "crf": str(encoder.crf),
            "preset": encoder.preset,
            "x264-params": encoder.x264_params(fps),
        }
        self.frames_written = 0

    def write(self, frame: np.ndarray) -> None:
        """Append one RGB frame of shape ``(height, width, 3)``, dtype uint8."""
        if frame.shape != (self.height, self.width, 3) or frame.dtype != np.uint8:
            raise ValueError(
                f"frame must be uint8 of shape {(self.height, self.width, 3)}, got {frame.dtype} {frame.shape}"
            )
        self.write_frame(av.VideoFrame.from_ndarray(frame, format="rgb24"))

    def write_frame(self, frame: av.VideoFrame) -> None:
        """Append one decoded frame as it came from a decoder (re-encoding without a copy to numpy);
        it is scaled to this writer's size and converted to yuv420p when it differs."""
        if (frame.width, frame.height, frame.format.name) != (self.width, self.height, "yuv420p"):
            frame = frame.reformat(width=self.width, height=self.height, format="yuv420p")
        frame.pts = self.frames_written
        frame.time_base = self._frame_time_base
        frame.pict_type = av.video.frame.PictureType.NONE  # the source's keyframes do not force this file's
        self._container.mux(self._stream.encode(frame))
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


class VideoError(ValueError):
    """A video that cannot be opened or decoded; the message names the file."""


@dataclass(frozen=True)
class VideoInfo:
    """What a video file says about itself."""

    n_frames: int
    fps: float
    width: int
    height: int
    codec: str
    n_keyframes: int
    n_frames_declared: int
    """Frames the container's header announces (0 if it does not say); more than ``n_frames`` when
    the file was cut short."""


def _open(path: str | os.PathLike) -> av.container.InputContainer:
    if not Path(path).is_file():
        raise VideoError(f"{path}: no such video file")
    try:
        container = av.open(str(path))
    except av.error.FFmpegError as exc:
        raise VideoError(f"{path}: not a readable video ({exc}); a file cut short before its recorder "
                         "finished it cannot be opened: re-export or re-copy it") from None
    if not container.streams.video:
        container.close()
        raise VideoError(f"{path}: the file holds no video stream")
    if container.streams.video[0].codec_context is None:
        container.close()
        raise VideoError(f"{path}: cannot decode it (no decoder for its video codec in this PyAV's FFmpeg "
                         f"{av.ffmpeg_version_info}); re-encode it to H.264 or install a PyAV whose FFmpeg decodes it")
    return container


def video_info(path: str | os.PathLike) -> VideoInfo:
    """Frame and keyframe counts (of the packets present, without decoding), rate, size and codec."""
    with _open(path) as container:
        stream = container.streams.video[0]
        n_frames = n_keyframes = 0
        try:
            for packet in container.demux(stream):
                if packet.size:
                    n_frames += 1
                    n_keyframes += bool(packet.is_keyframe)
        except av.error.FFmpegError:
            pass  # a truncated file: count what is there
        rate = float(stream.average_rate or stream.guessed_rate or 0.0)
        return VideoInfo(n_frames, rate, stream.width, stream.height, stream.codec_context.name, n_keyframes,
                         int(stream.frames or 0))


def probe_decodable(path: str | os.PathLike) -> None:
    """Decode the first frame of ``path`` (cheap: it is a keyframe); :class:`VideoError` naming the file
    and its codec when PyAV cannot decode it."""
    with _open(path) as container:
        stream = container.streams.video[0]
        try:
            for _ in container.decode(stream):
                return
        except av.error.FFmpegError as exc:
            raise VideoError(f"{path}: cannot decode its first frame (codec {stream.codec_context.name!r}: {exc}); "
                             "re-encode it to H.264 or install a PyAV whose FFmpeg decodes it") from None
    raise VideoError(f"{path}: the video stream holds no decodable frame (codec {stream.codec_context.name!r})")


_PLANAR_LUMA = {"yuv420p", "yuvj420p", "yuv422p", "yuvj422p", "yuv444p", "yuvj444p", "nv12", "gray"}


def _luma(frame: av.VideoFrame) -> np.ndarray:
    """The grey levels ``(height, width) uint8`` of a decoded frame (its Y plane, without conversion when planar)."""
    if frame.format.name not in _PLANAR_LUMA:
        return frame.to_ndarray(format="gray")
    plane = frame.planes[0]
    return np.frombuffer(plane, np.uint8).reshape(plane.height, plane.line_size)[:, : plane.width]


def rgb_and_luma(frame: av.VideoFrame) -> tuple[np.ndarray, np.ndarray]:
    """A decoded frame as RGB ``(H, W, 3) uint8`` and grey levels ``(H, W) uint8`` (copies)."""
    return frame.to_ndarray(format="rgb24"), _luma(frame).copy()


class FrameReader:
    """Decode a video frame by frame: iterate for ``(time_s, image)``.

    ``luma=True`` yields grey levels ``(height, width) uint8`` (the Y plane, read-only
    view), otherwise RGB ``(height, width, 3) uint8``. Streams: memory does not grow with
    the length. A decoding error after the first frame (a truncated file) ends the
    iteration instead of raising; ``error`` then says what happened and ``frames_read``
    how far it got. Times are the frames' timestamps relative to the first frame.
    ``on_decoded`` sees every decoded ``av.VideoFrame`` first (e.g. :meth:`VideoWriter.write_frame`
    re-encoding the video in the same decode).
    """

    def __init__(self, path: str | os.PathLike, luma: bool = False,
                 on_decoded: Callable[[av.VideoFrame], None] | None = None) -> None:
        self.path, self.luma, self.on_decoded = Path(path), luma, on_decoded
        self.error: str | None = None
        self.frames_read = 0

    def __iter__(self) -> Iterator[tuple[float, np.ndarray]]:
        with _open(self.path) as container:
            stream = container.streams.video[0]
            start = None
            ticks = (stream.time_base.numerator, stream.time_base.denominator) if stream.time_base is not None else None
            frames = container.decode(stream)
            while True:
                try:
                    frame = next(frames)
                except StopIteration:
                    break
                except av.error.FFmpegError as exc:
                    if self.frames_read == 0:
                        raise VideoError(f"{self.path}: cannot decode the first frame ({exc})") from None
                    self.error = f"decoding stopped after frame {self.frames_read}: {exc}"
                    break
                pts = frame.pts
                if pts is None or ticks is None:  # raw streams: times from the frame rate
                    rate = float(stream.average_rate or stream.guessed_rate or 0) or None
                    if rate is None:
                        raise VideoError(f"{self.path}: frames carry no timestamps and the stream no frame rate")
                    t = self.frames_read / rate
                else:
                    start = pts if start is None else start
                    t = (pts - start) * ticks[0] / ticks[1]  # float(Fraction)'s value: one correctly rounded division
                self.frames_read += 1
                if self.on_decoded is not None:
                    self.on_decoded(frame)
                yield t, _luma(frame) if self.luma else frame.to_ndarray(format="rgb24")


def copy_size(width: int, height: int, scale: float) -> tuple[int, int]:
    """The even frame size of a copy of a ``width`` x ``height`` video at ``scale`` (yuv420p needs even sizes)."""
    if not 0 < scale <= 1:
        raise ValueError(f"a copy's scale must be in (0, 1], got {scale}")
    return tuple(max(2, 2 * round(size * scale / 2)) for size in (width, height))


def seekable_writer(source: str | os.PathLike, target: str | os.PathLike, scale: float = 1.0,
                    encoder: EncoderSettings = DEFAULT_ENCODER) -> VideoWriter:
    """A :class:`VideoWriter` for a seekable copy of ``source`` (its rate, ``scale`` x its size, a
    keyframe every ``encoder.keyframe_interval_s``): feed it the decoded frames with ``write_frame``."""
    info = video_info(source)
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    return VideoWriter(target, *copy_size(info.width, info.height, scale), info.fps, encoder)


def reencode_video(source: str | os.PathLike, target: str | os.PathLike, scale: float = 1.0,
                   encoder: EncoderSettings = DEFAULT_ENCODER) -> int:
    """Re-encode ``source`` into ``target`` (``scale`` x its size, ``encoder``'s keyframes) in one decode; returns the frames written."""
    with seekable_writer(source, target, scale, encoder) as writer:
        reader = FrameReader(source, luma=True, on_decoded=writer.write_frame)
        for _ in reader:
            pass
    return writer.frames_written


def is_seekable(info: VideoInfo, max_keyframe_interval_s: float = 2.0) -> bool:
    """H.264 with keyframes at least every ``max_keyframe_interval_s`` (random access is cheap and rerun plays it)."""
    if info.codec != "h264" or info.n_keyframes == 0 or info.fps <= 0:
        return False
    return info.n_frames / info.fps / info.n_keyframes <= max_keyframe_interval_s


def read_frames(path: str | os.PathLike) -> Iterator[tuple[float, np.ndarray]]:
    """Decode ``path`` frame by frame, yielding ``(time_s, rgb (height, width, 3) uint8)`` (see :class:`FrameReader`)."""
    return iter(FrameReader(path))


def sample_luma(path: str | os.PathLike, n_samples: int, info: VideoInfo | None = None,
                first_frames: int | None = None) -> list[np.ndarray]:
    """About ``n_samples`` grey frames spread evenly over the video, for a background estimate.

    When there are at least ``n_samples // 2`` keyframes, only the chosen keyframes are
    decoded (each decodes on its own; the other packets are only read); otherwise the video
    is decoded once (only its ``first_frames`` frames, when given) and every k-th frame kept.
    Memory: ``n_samples`` frames.
    """
    info = info or video_info(path)
    if info.n_frames == 0:
        raise VideoError(f"{path}: the video has no frames")
    keyframes_only = first_frames is None and info.n_keyframes >= max(n_samples // 2, 1)
    count = info.n_keyframes if keyframes_only else min(info.n_frames, first_frames or info.n_frames)
    wanted = set(np.linspace(0, count - 1, min(n_samples, count)).round().astype(int).tolist())
    samples = []
    with _open(path) as container:
        stream = container.streams.video[0]
        try:
            if keyframes_only:  # keyframes decode on their own: feed the decoder just the wanted ones
                keyframes = (packet for packet in container.demux(stream) if packet.size and packet.is_keyframe)
                for index, packet in enumerate(keyframes):
                    if index in wanted:
                        samples += [_luma(frame).copy() for frame in stream.codec_context.decode(packet)]
                samples += [_luma(frame).copy() for frame in stream.codec_context.decode(None)]
            else:
                for index, frame in enumerate(container.decode(stream)):
                    if index in wanted:
                        samples.append(_luma(frame).copy())
                    if index + 1 >= count:
                        break
        except av.error.FFmpegError as exc:
            if not samples:
                raise VideoError(f"{path}: cannot decode ({exc})") from None
    return samples


class VideoFile:
    """Random access to a video's frames by index or time, without decoding from the start each time.

    Opening reads the packet headers once (no decoding) to learn every frame's timestamp and
    the keyframes. :meth:`frame` seeks to the last keyframe at or before the frame and
    decodes forward to it; a frame ahead of the last one read within the same keyframe
    interval continues the decoding instead, so reading in order costs one decode per frame.
    Frames are RGB ``(height, width, 3) uint8``, or grey levels ``(height, width)`` with
    ``luma=True``. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike, luma: bool = False) -> None:
        self.path, self.luma = Path(path), luma
        self._container = _open(path)
        self._stream = self._container.streams.video[0]
        pts, keyframes = [], []
        for packet in self._container.demux(self._stream):
            if packet.size and packet.pts is not None:
                pts.append(packet.pts)
                if packet.is_keyframe:
                    keyframes.append(packet.pts)
        if not pts:
            self.close()
            raise VideoError(f"{path}: no frames with timestamps; random access needs them (decode it in order "
                             "with read_frames instead)")
        self._pts = np.sort(np.asarray(pts, dtype=np.int64))
        self._keyframes = np.searchsorted(self._pts, np.sort(np.asarray(keyframes or pts[:1], dtype=np.int64)))
        """Frame indices of the keyframes."""
        self.times_s = (self._pts - self._pts[0]) * float(self._stream.time_base)
        """(n,) presentation time of every frame since the first (s)."""
        self.fps = float(self._stream.average_rate or self._stream.guessed_rate or 0.0)
        self.width, self.height = self._stream.width, self._stream.height
        self._frames: Iterator[av.VideoFrame] | None = None
        self._last: int | None = None
        """Index of the last frame decoded, while the decoder stands right after it."""
        self.seeks = 0
        """Seeks made so far (the cost of random access; sequential reads make none)."""

    def __len__(self) -> int:
        return len(self._pts)

    def _keyframe_before(self, index: int) -> int:
        """Index of the last keyframe at or before frame ``index``."""
        return int(self._keyframes[max(np.searchsorted(self._keyframes, index, side="right") - 1, 0)])

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index``, 0-based (0 to ``len(self) - 1``; a negative or larger index is an :class:`IndexError`)."""
        decoded = self._decoded(index)
        return _luma(decoded).copy() if self.luma else decoded.to_ndarray(format="rgb24")

    def colour_and_luma(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame ``index`` as RGB ``(H, W, 3) uint8`` and grey levels ``(H, W) uint8`` from one decode."""
        return rgb_and_luma(self._decoded(index))

    def _decoded(self, index: int) -> av.VideoFrame:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < len(self):
            raise IndexError(f"{self.path}: frame {index!r} out of range; valid frames are 0 to {len(self) - 1} "
                             f"(the video has {len(self)}; count from the end with len(video) - k)")
        index = int(index)
        # Decoding on from the last frame read beats a seek unless a keyframe lies beyond the next frame.
        if not (self._last is not None and self._last < index and self._keyframe_before(index) <= self._last + 1):
            self._container.seek(int(self._pts[self._keyframe_before(index)]), stream=self._stream, backward=True)
            self._frames = self._container.decode(self._stream)
            self.seeks += 1
        target = int(self._pts[index])
        self._last = None
        try:
            for decoded in self._frames:
                if decoded.pts is not None and decoded.pts >= target:
                    if decoded.pts != target:
                        break
                    self._last = index
                    return decoded
        except av.error.FFmpegError as exc:
            raise VideoError(f"{self.path}: cannot decode frame {index} ({exc})") from None
        raise VideoError(f"{self.path}: frame {index} (pts {target}) is listed but could not be decoded")

    def frame_at(self, t_s: float) -> np.ndarray:
        """The frame shown at time ``t_s`` (s since the first frame): the nearest timestamp."""
        if not (np.isfinite(t_s) and -0.5 / max(self.fps, 1e-9) <= t_s <= self.times_s[-1] + 0.5 / max(self.fps, 1e-9)):
            raise IndexError(f"{self.path}: time {t_s} s outside the video (0 to {self.times_s[-1]:.3f} s)")
        return self.frame(int(np.argmin(np.abs(self.times_s - t_s))))

    def close(self) -> None:
        self._container.close()

    def __enter__(self) -> VideoFile:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


AV1_ENCODER = "libsvtav1"
"""PyAV's AV1 encoder (SVT-AV1, shipped inside PyAV's wheels)."""


@dataclass(frozen=True)
class AV1Settings:
    """SVT-AV1 settings of the clips rerun recordings embed: fast, small, good enough to watch."""

    preset: int = 12
    """SVT-AV1 speed preset (0 slowest .. 13 fastest; above 10 is meant for tooling like this)."""
    crf: int = 35
    """Constant rate factor (0 lossless .. 63 smallest)."""


def av1_clip(path: str | os.PathLike, frames: Iterable[int], settings: AV1Settings = AV1Settings()) -> bytes:
    """The frames ``frames`` (indices in display order) of the video at ``path`` re-encoded as AV1 in
    MP4, in memory. The clip keeps each frame's timing relative to the first kept frame (a gap stays a
    gap), so frame ``i`` sits at ``(i - min(frames)) / fps`` s; an odd size is scaled to the even one below.

    Raises
    ------
    VideoError
        If the file cannot be read, an index is past its last frame, or no AV1 encoder is available.
    """
    keep = sorted(set(int(index) for index in frames))
    if not keep or keep[0] < 0:
        raise VideoError(f"{path}: frame indices must be >= 0 and at least one, got {keep[:3]}")
    if AV1_ENCODER not in av.codecs_available:
        raise VideoError(f"{path}: PyAV has no {AV1_ENCODER} encoder here; install PyAV's own wheel (pip install av)")
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its banner on stderr unless told errors only
    wanted, written = set(keep), 0
    buffer = io.BytesIO()
    with _open(path) as source:
        stream = source.streams.video[0]
        rate = Fraction(stream.average_rate or stream.guessed_rate or 30).limit_denominator(1001)
        width, height = stream.width - stream.width % 2, stream.height - stream.height % 2
        with av.open(buffer, mode="w", format="mp4") as target:
            encoder = target.add_stream(AV1_ENCODER, rate=rate)
            encoder.width, encoder.height, encoder.pix_fmt = width, height, "yuv420p"
            encoder.options = {"preset": str(settings.preset), "crf": str(settings.crf)}
            for index, frame in enumerate(source.decode(stream)):
                if index > keep[-1]:
                    break
                if index in wanted:
                    image = frame.reformat(width=width, height=height, format="yuv420p")
                    image.pts, image.time_base = index, 1 / rate
                    target.mux(encoder.encode(image))
                    written += 1
            target.mux(encoder.encode(None))
    if written != len(keep):
        raise VideoError(f"{path}: has {index + 1 if written else 0} frames, asked for frame {keep[-1]}")
    return buffer.getvalue()
