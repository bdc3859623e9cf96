"""Tracking the fish through one view: silhouette and midline in every video frame.

One streaming pass over the video (plus a cheap pass over its keyframes for the median
background; a video without keyframes gets a running background in the same pass,
:mod:`streaming`); memory holds a few frames and the per-frame measurements, never the video.
The same tracker serves the top view (midline, path, curvature) and the front view (the
side silhouette's length for the body length).
"""

from __future__ import annotations

import os
import statistics
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace

import av
import numpy as np

from v2sf_data.behavior.contour_midline import N_MIDLINE_POINTS, midline_from_contour, orient
from v2sf_data.behavior.segmentation import DEFAULT_SEGMENTATION, Background, SegmentationPreset, find_fish, view_mask
from v2sf_data.behavior.streaming import DEFAULT_STREAMING, StreamingPreset, lagged_backgrounds
from v2sf_data.recording import Camera, Tank
from v2sf_data.video import FrameReader, VideoError, sample_luma, video_info

HEAD_MEMORY_FRAMES = 3
"""After a gap longer than this, the head is chosen afresh (wider half) instead of by proximity."""
MIN_VIDEO_FRAMES = 3
LENGTH_MEMORY_FRAMES = 31
"""The running body-length estimate that sizes the search window is the median of this many frames."""
MIN_BLOB_FRACTION = 0.25
"""A region smaller than this fraction of the track's median area is degenerate (a fragment)."""


@dataclass(frozen=True)
class ViewTrack:
    """Per-video-frame measurements of one view, in image pixels (NaN where absent)."""

    t_s: np.ndarray
    """(T,) frame time (s) from the video's timestamps, first frame = 0."""
    found: np.ndarray
    """(T,) bool, a candidate region was found."""
    degenerate: np.ndarray
    """(T,) bool, the region gave no usable midline."""
    centroid_px: np.ndarray
    """(T, 2) area centroid (u, v)."""
    midline_px: np.ndarray
    """(T, N_MIDLINE_POINTS, 2) midline (u, v), head first."""
    half_width_px: np.ndarray
    """(T, N_MIDLINE_POINTS) half the silhouette's cross-section at each midline point (0 at the
    tips): the half-width seen from above, the half-height seen from the side."""
    area_px: np.ndarray
    """(T,) region area."""
    n_frames_expected: int
    """Frames the container announces (a truncated file decodes fewer)."""
    decode_error: str | None
    background: Background | None = None
    """The background of the last frame (the empty view; re-used to crop frames of this view)."""

    @property
    def measured(self) -> np.ndarray:
        """(T,) bool, frames with a midline."""
        return self.found & ~self.degenerate

    @property
    def midline_length_px(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.midline_px, axis=1), axis=2).sum(axis=1)


def track_fish(path: str | os.PathLike, camera: Camera, tank: Tank, *,
               preset: SegmentationPreset = DEFAULT_SEGMENTATION,
               on_frame: Callable[[], None] | None = None,
               on_decoded: Callable[[av.VideoFrame], None] | None = None,
               streaming: StreamingPreset = DEFAULT_STREAMING,
               on_measured: Callable[[int, float, np.ndarray, float, av.VideoFrame], None] | None = None) -> ViewTrack:
    """Find the fish and its midline in every frame of the video at ``path`` seen by ``camera``.

    A video with keyframes gets the median of keyframes as its background; one without them
    (fewer than half of ``preset.background_samples``) a running one in the same decode
    (:func:`~v2sf_data.behavior.streaming.lagged_backgrounds`). ``on_decoded`` sees every
    decoded frame (e.g. to write a seekable copy in the same decode); ``on_measured(index, t_s,
    midline (N, 2) px, area px^2, decoded frame)`` every frame given a midline, with its decoded
    frame (e.g. to keep the candidates for the canonical frame instead of decoding them again)."""
    info = video_info(path)
    if info.n_frames < MIN_VIDEO_FRAMES:
        raise VideoError(f"{path}: the video has {info.n_frames} frame(s); extraction needs at least {MIN_VIDEO_FRAMES} "
                         "(a median background and a 30 Hz series)")
    if (info.width, info.height) != (camera.width, camera.height):
        raise ValueError(f"{path}: video is {info.width}x{info.height} px but its camera '{camera.name}' is "
                         f"calibrated for {camera.width}x{camera.height}; the calibration does not belong to this video")
    mask = view_mask(camera, tank)
    in_flight: deque[av.VideoFrame] = deque()  # decoded, not yet tracked (the streaming lag)
    if on_measured is not None:
        def hold(decoded: av.VideoFrame) -> None:
            if on_decoded is not None:
                on_decoded(decoded)
            in_flight.append(decoded)
        reader = FrameReader(path, luma=True, on_decoded=hold)
    else:
        reader = FrameReader(path, luma=True, on_decoded=on_decoded)
    if info.n_keyframes >= max(preset.background_samples // 2, 1):
        fixed = Background.from_frames(sample_luma(path, preset.background_samples, info), mask, preset)
        frames = ((t, frame, fixed) for t, frame in reader)
    else:
        fps = info.fps or 30.0
        initial = sample_luma(path, preset.background_samples, info, first_frames=int(round(streaming.warmup_s * fps)))
        frames = lagged_backgrounds(reader, mask, fps, initial, streaming, preset)
    background = None
    times, found, degenerate, centroids, midlines, half_widths, areas = [], [], [], [], [], [], []
    previous_centroid = previous_head = None
    since_seen, length_px = 0, None
    recent_lengths: list[float] = []
    for t, frame, background in frames:
        blob = find_fish(frame, background, previous_centroid if since_seen <= HEAD_MEMORY_FRAMES else None,
                         length_px, preset)
        line = None
        if blob is not None and not blob.cut_by_edge and blob.area >= preset.min_area_px:
            try:
                line = midline_from_contour(blob.contour, blob.centroid)
            except ValueError:
                line = None
        if line is not None:
            line = orient(line, previous_head if since_seen <= HEAD_MEMORY_FRAMES else None)
            previous_centroid, previous_head, since_seen = blob.centroid, line.points[0], 0
            recent_lengths = (recent_lengths + [line.length])[-LENGTH_MEMORY_FRAMES:]
            length_px = float(statistics.median(recent_lengths))  # np.median's value, without its 0.1 ms a call
        else:
            since_seen += 1
        decoded = in_flight.popleft() if on_measured is not None else None  # frames come out in decoding order
        if line is not None and decoded is not None:
            on_measured(len(times), t, line.points, blob.area, decoded)
        times.append(t)
        found.append(blob is not None)
        degenerate.append(blob is not None and line is None)
        centroids.append(blob.centroid if blob is not None else (np.nan, np.nan))
        midlines.append(line.points if line is not None else np.full((N_MIDLINE_POINTS, 2), np.nan))
        half_widths.append(line.half_width if line is not None else np.full(N_MIDLINE_POINTS, np.nan))
        areas.append(blob.area if blob is not None else np.nan)
        if on_frame is not None:
            on_frame()
    track = ViewTrack(np.asarray(times), np.asarray(found), np.asarray(degenerate), np.asarray(centroids, float),
                      np.asarray(midlines, float), np.asarray(half_widths, float), np.asarray(areas, float),
                      max(info.n_frames, info.n_frames_declared), reader.error, background)
    return _consistent_heads(_drop_fragments(track))


def _drop_fragments(track: ViewTrack) -> ViewTrack:
    """Mark regions far smaller than the fish's usual silhouette degenerate (a fin or a part cut off)."""
    if not track.measured.any():
        return track
    small = track.area_px < MIN_BLOB_FRACTION * np.nanmedian(track.area_px[track.measured])
    return replace(track, degenerate=track.degenerate | (track.found & small))


def _consistent_heads(track: ViewTrack) -> ViewTrack:
    """Within each run of consecutive measured frames the head was kept by proximity; turn a whole
    run around when its 'head' trails the motion more often than it leads (fish swim head first)."""
    midline, half_width = track.midline_px.copy(), track.half_width_px.copy()
    measured = track.measured
    edges = np.flatnonzero(np.diff(np.r_[0, measured.astype(np.int8), 0]))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start < 3:
            continue
        centre = track.centroid_px[start:stop]
        motion = np.gradient(centre, axis=0)
        forward = np.einsum("td,td->t", midline[start:stop, 0] - centre, motion)
        moving = np.abs(forward) > 1e-9
        if moving.sum() >= 3 and np.mean(forward[moving] < 0) > 0.5:
            midline[start:stop] = midline[start:stop, ::-1]
            half_width[start:stop] = half_width[start:stop, ::-1]
    return replace(track, midline_px=midline, half_width_px=half_width)
