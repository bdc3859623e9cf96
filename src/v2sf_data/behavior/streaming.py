"""A background for videos without keyframes, in the same decode that tracks the fish.

A median background needs frames spread over time. Where keyframes exist they are decoded
on their own first (:func:`v2sf_data.video.sample_luma`); a single-keyframe video (the
public release's) would need a whole extra decode for that. Instead only its first
``warmup_s`` seconds are decoded for the first samples, and the tracker then reads frames
through :func:`lagged_backgrounds`: it holds the last ``lag_s`` seconds of frames, samples
one frame every ``sample_interval_s`` into the ring of ``background_samples`` (the oldest
leaves), and hands each frame on, ``lag_s`` late, with the median of the ring at that
moment (frames from up to ``background_samples x sample_interval_s`` seconds before to
``lag_s`` after it). Memory: ``lag_s x fps + background_samples`` frames, whatever the
video's length; decoding: ``1 + warmup_s / duration`` times the video.

A frame is held only while a sample that its background will include is still to come (the
``lag_s`` before each sample, until that sample is decoded); every other frame is handed on as
soon as it is decoded, with the same background the lag would have given it. Most frames
are so tracked while they are still in the CPU cache, and the decoder writes the next one into a
buffer just released instead of a cold one (a decoder holding 33 full-resolution frames costs
about 0.8 ms more a frame; docs/extraction.md).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from v2sf_data.behavior.segmentation import DEFAULT_SEGMENTATION, Background, SegmentationPreset

MIN_SAMPLES = 3
"""A median background needs at least this many frames."""


@dataclass(frozen=True)
class StreamingPreset:
    warmup_s: float = 10.0
    """The first samples come from this many seconds at the start (decoded once more)."""
    lag_s: float = 1.0
    """How far ahead of the frame being tracked the decoder runs (s); sets the memory."""
    sample_interval_s: float = 6.0
    """Time between background samples after the warm-up (s); with 9 samples the ring spans 54 s, so
    a fish resting for less than about half of that is not taken for the tank. Each sample costs
    a median of 9 frames (5x less than the 0.2 s it took at full resolution before the median ran
    band by band; docs/extraction.md)."""

    def __post_init__(self) -> None:
        for name, low in (("warmup_s", 0.0), ("lag_s", 0.0), ("sample_interval_s", None)):
            value = getattr(self, name)
            if not math.isfinite(value) or (value < low if low is not None else value <= 0):
                raise ValueError(f"StreamingPreset.{name} must be a finite number of seconds "
                                 f"{'>= 0' if low is not None else '> 0'}, got {value!r}")


DEFAULT_STREAMING = StreamingPreset()


def lagged_backgrounds(frames: Iterable[tuple[float, np.ndarray]], mask: np.ndarray, fps: float,
                       initial: list[np.ndarray], preset: StreamingPreset = DEFAULT_STREAMING,
                       segmentation: SegmentationPreset = DEFAULT_SEGMENTATION
                       ) -> Iterator[tuple[float, np.ndarray, Background]]:
    """``(t_s, frame (H, W) uint8, background)`` for every ``(t_s, frame)`` of ``frames``, in order,
    each with the running median background of the samples around it (see the module), starting
    from the ``initial`` samples ``[(H, W) uint8, ...]`` (those of the first ``warmup_s``).
    Frame ``i``'s background is the median of the samples taken at frames ``<= i + lag`` (all of
    them at the end of a shorter video); it is handed on as soon as no sample up to ``i + lag`` is
    still to come (at once, or when the sample it waits for is decoded). Frames are held, not
    copied: a decoded frame's buffer is reference-counted, so the decoder never writes into one a
    frame still holds."""
    lag = max(1, int(round(preset.lag_s * fps)))
    interval = max(1, int(round(preset.sample_interval_s * fps)))
    n_samples = max(MIN_SAMPLES, segmentation.background_samples)

    def sampled(index: int) -> bool:
        return index > 0 and index % interval == 0 and index / fps > preset.warmup_s

    first_sample = interval * max(1, int(preset.warmup_s * fps) // interval)  # at most a step or two short
    while not sampled(first_sample):
        first_sample += interval

    def next_sample(index: int) -> int:
        """The first frame after frame ``index`` that will be sampled (if the video is that long)."""
        return max(first_sample, (index // interval + 1) * interval)

    pending: deque[tuple[int, float, np.ndarray]] = deque()
    samples: deque[np.ndarray] = deque(initial, maxlen=n_samples)
    background, stale = None, True
    for index, (t, frame) in enumerate(frames):
        pending.append((index, t, frame))
        if sampled(index):
            samples.append(frame)
            stale = True
        # frame i's background (the samples up to i + lag) is known once no sample up to i + lag is still
        # to come; an early hand-on needs a background now (with fewer samples the video's end supplies them)
        known_up_to = next_sample(index) - 1 if len(samples) >= MIN_SAMPLES else index
        while pending and pending[0][0] + lag <= known_up_to:
            if stale or background is None:
                background, stale = Background.from_frames(list(samples), mask, segmentation), False
            _, t_out, out = pending.popleft()
            yield t_out, out, background
    if not pending:
        return
    if len(samples) < MIN_SAMPLES:  # a video shorter than the lag: sample what there is
        chosen = np.linspace(0, len(pending) - 1, min(n_samples, len(pending))).round().astype(int)
        samples = deque((pending[i][2] for i in dict.fromkeys(chosen.tolist())), maxlen=n_samples)
        stale = True
    if stale or background is None:
        background = Background.from_frames(list(samples), mask, segmentation)
    while pending:
        _, t_out, out = pending.popleft()
        yield t_out, out, background
