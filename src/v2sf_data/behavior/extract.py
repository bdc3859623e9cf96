"""From a recording to the fish's behaviour: body length, 30 Hz path, heading, speed, curvature.

:func:`extract_recording` reads a recording folder (top and front views with their
calibration); :func:`extract_top_video` does the same for a bare top-view video whose
scale is given. Both track the fish frame by frame (:mod:`tracking`), turn the top-view
midlines into metres in the tank frame, measure the body length, grade every frame
(:mod:`quality`), resample to the 30 Hz control rate and summarise.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import savgol_filter
from tqdm import tqdm

from v2sf_data.argparsing import package_version
from v2sf_data.behavior.canonical import (CANONICAL_FILE, DEFAULT_CANONICAL, CandidateKeeper, CanonicalFrame, CanonicalPreset,
                                          save_canonical, scored_canonical)
from v2sf_data.behavior.frame_scorers import FrameScorer
from v2sf_data.behavior.profiles import PROFILES_FILE, BodyProfiles, ProfilePreset, measure_profiles
from v2sf_data.behavior.quality import DEFAULT_QUALITY, Quality, QualityPreset, classify
from v2sf_data.behavior.segmentation import DEFAULT_SEGMENTATION, SegmentationPreset
from v2sf_data.behavior.streaming import DEFAULT_STREAMING, StreamingPreset
from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary, quality_counts
from v2sf_data.behavior.tracking import ViewTrack, track_fish
from v2sf_data.blm import BLM_FILE, BLM_SUMMARY_FILE
from v2sf_data.contracts import CONTROL_DT_S, CONTROL_RATE_HZ, N_STATIONS, SPECIES
from v2sf_data.executors import Executor
from v2sf_data.executors.local import LocalExecutor
from v2sf_data.locomotion import dominant_frequency, swim_speed, tail_beat_frequency
from v2sf_data.midline import curvature_at_stations, local_curvature_of_midlines, midline_heading
from v2sf_data.planar import unwrap_finite
from v2sf_data.recording import FRONT_VIDEO, PAPER_TANK, TOP_ROTATION, TOP_VIDEO, Camera, RecordingInfo, Tank
from v2sf_data.synth.species import species_median_body_length
from v2sf_data.video import seekable_writer, video_info

EXTRACTION_VERSION = "1"
"""Bump when a change to the extraction changes what it writes: every cache built on it is rebuilt
(:mod:`v2sf_data.manifest`)."""


@dataclass(frozen=True)
class BodyLengthPreset:
    min_frames: int = 150
    """A view measures the body length only from at least this many valid frames."""
    running_window: int = 31
    """Frames in the running median that rejects outlying lengths."""
    accepted_ratio: tuple[float, float] = (0.4, 2.5)
    """A frame's length is rejected outside this range of the running median."""
    min_lateral_ratio: float = 0.9
    """Front view: only frames where the top-view midline spans at least this fraction of its
    length along the tank (fish seen from the side within about 25 degrees)."""
    plausible_m: tuple[float, float] = (0.01, 0.5)
    """Body lengths outside this range are errors (wrong px-per-metre), never results."""
    max_view_disagreement: float = 0.10
    """Relative front/top disagreement above which the summary carries a warning."""


@dataclass(frozen=True)
class ExtractionPreset:
    segmentation: SegmentationPreset = DEFAULT_SEGMENTATION
    streaming: StreamingPreset = DEFAULT_STREAMING
    """The running background of videos without keyframes (:mod:`~v2sf_data.behavior.streaming`)."""
    quality: QualityPreset = DEFAULT_QUALITY
    body_length: BodyLengthPreset = field(default_factory=BodyLengthPreset)
    profiles: ProfilePreset = field(default_factory=ProfilePreset)
    canonical: CanonicalPreset = DEFAULT_CANONICAL
    midline_noise_px: float = 0.2
    """Positional noise of a contour midline point (px); sets the curvature spline's smoothing."""
    path_window_s: float = 0.3
    """Savitzky-Golay window smoothing the 30 Hz path and giving its velocity."""


DEFAULT_EXTRACTION = ExtractionPreset()


GRID_TOLERANCE = 0.02
"""Fraction of a 30 Hz step within which a video frame's time counts as the 30 Hz instant."""
MAX_FRAME_GAP = 1.5
"""Video frames further apart than this many median frame intervals have frames missing between
them: nothing is interpolated across (NaN, ``NO_BLOB``)."""
MIN_FRAMES_FOR_FREQUENCY = 8


class ExtractionError(ValueError):
    """The recording gives no usable behaviour (no fish, implausible size); the message says why."""


@dataclass(frozen=True)
class Extraction:
    behavior: Behavior
    summary: Summary
    profiles: BodyProfiles | None = None
    """Width and height profiles (recordings with a front view, when enough side-on frames)."""
    canonical: tuple[CanonicalFrame, np.ndarray, np.ndarray, np.ndarray] | None = None
    """The canonical front-view frame, its RGB crop, body mask and faint (body and fins) mask
    (recordings with a front view)."""


def extract_recording(directory: str | os.PathLike, preset: ExtractionPreset = DEFAULT_EXTRACTION,
                      on_frame: Callable[[], None] | None = None, scorer: FrameScorer | None = None,
                      copies: Mapping[str, Path] | None = None, copy_scale: float = 1.0) -> Extraction:
    """Behaviour of the fish in the recording folder ``directory`` (``recording.json``, ``top.mp4``,
    ``front.mp4``). ``on_frame`` is called once per decoded video frame (both views); ``scorer``
    chooses the canonical frame among the geometric rule's candidates (default: the rule itself;
    a :class:`~v2sf_data.behavior.frame_scorers.ScorerError` from it stops the extraction).
    ``copies`` (view name -> path) re-encodes those views into seekable H.264 copies (a keyframe
    every second, :data:`~v2sf_data.video.DEFAULT_ENCODER`) at ``copy_scale`` x their size in
    the same decode that tracks the fish. The canonical crop comes from a frame kept in that decode
    (:class:`~v2sf_data.behavior.canonical.CandidateKeeper`), else from the full-size front copy or the video."""
    directory = Path(directory)
    info = RecordingInfo.load(directory)
    copies = dict(copies or {})
    with ExitStack() as stack:
        writers = {view: stack.enter_context(seekable_writer(directory / name, copies[view], copy_scale))
                   for view, name in (("top", TOP_VIDEO), ("front", FRONT_VIDEO)) if view in copies}
        top = track_fish(directory / TOP_VIDEO, info.cameras["top"], info.tank, preset=preset.segmentation,
                         streaming=preset.streaming, on_frame=on_frame,
                         on_decoded=writers["top"].write_frame if "top" in writers else None)
        keeper = CandidateKeeper(top, info.sync_offset_s, preset.canonical.kept_frames)
        front = track_fish(directory / FRONT_VIDEO, info.cameras["front"], info.tank, preset=preset.segmentation,
                           streaming=preset.streaming, on_frame=on_frame,
                           on_decoded=writers["front"].write_frame if "front" in writers else None,
                           on_measured=keeper.offer)
    front_frames = copies["front"] if "front" in copies and copy_scale == 1.0 else directory / FRONT_VIDEO
    extraction = _extract(top, info.cameras["top"], info.species, info.fish_id, preset,
                          front=(front, info.cameras["front"], info.sync_offset_s), source=str(directory))
    warnings, profiles, canonical = [], None, None
    try:
        profiles = measure_profiles(top, front, extraction.summary.body_length_m, info.sync_offset_s, preset.profiles)
    except ValueError as exc:
        warnings.append(f"no body profiles: {exc}")
    canonical = scored_canonical(front_frames, info.cameras["front"], info.tank, top, front, info.sync_offset_s,
                                 scorer, preset.canonical, preset.segmentation, kept=keeper.frames)
    if canonical is None:
        warnings.append("no canonical frame: the fish is never seen whole and side-on in the front view")
    summary = replace(extraction.summary, warnings=[*extraction.summary.warnings, *warnings])
    return replace(extraction, summary=summary, profiles=profiles, canonical=canonical)


def extract_top_video(path: str | os.PathLike, px_per_m: float, species: str, fish_id: str | None = None,
                      tank: Tank = PAPER_TANK, preset: ExtractionPreset = DEFAULT_EXTRACTION,
                      on_frame: Callable[[], None] | None = None) -> Extraction:
    """Behaviour from a bare top-view video at ``px_per_m`` (camera looking straight down, image
    centre over the tank centre, image x along the tank). The body length comes from this view."""
    if not (np.isfinite(px_per_m) and px_per_m > 0):
        raise ValueError(f"px-per-metre must be a finite number > 0, got {px_per_m!r}")
    if species not in SPECIES:
        raise ValueError(f"unknown species {species!r}; choose one of {', '.join(SPECIES)}")
    video = video_info(path)
    camera = Camera("top", video.width, video.height, float(px_per_m), TOP_ROTATION,
                    (tank.length_m / 2, tank.width_m / 2, 0.0))
    top = track_fish(path, camera, tank, preset=preset.segmentation, streaming=preset.streaming, on_frame=on_frame)
    return _extract(top, camera, species, fish_id or f"{species}_000", preset, front=None, source=str(path))


def _extract(top: ViewTrack, camera: Camera, species: str, fish_id: str, preset: ExtractionPreset,
             front: tuple[ViewTrack, Camera, float] | None, source: str) -> Extraction:
    if len(top.t_s) < 2:
        raise ExtractionError(f"{source}: the top view has {len(top.t_s)} frame(s); extraction needs at least 2")
    if not top.measured.any():
        raise ExtractionError(f"{source}: no fish found in any of the {len(top.t_s)} top-view frames "
                              f"({int(top.found.sum())} had a dark region, none a usable outline); "
                              "is there a fish, and is the background lighter than the fish?")
    warnings = [f"top view: {top.decode_error}"] if top.decode_error else []
    if len(top.t_s) < top.n_frames_expected and not top.decode_error:
        warnings.append(f"top view: {len(top.t_s)} of {top.n_frames_expected} announced frames decoded")
    midline_m = camera.unproject(top.midline_px.reshape(-1, 2))[:, :2].reshape(top.midline_px.shape)
    length_m = np.where(top.measured, np.linalg.norm(np.diff(midline_m, axis=1), axis=2).sum(axis=1), np.nan)
    sizes = preset.body_length
    top_length = _robust_length(length_m, top.measured, sizes)
    # The estimator's window is relative to the fish: scale by its typical midline length.
    scale_m = top_length or float(np.nanmedian(length_m))
    noise_bl = preset.midline_noise_px / camera.px_per_m / scale_m
    kappa_per_m = np.full((len(top.t_s), N_STATIONS), np.nan)
    if noise_bl > 0:  # every frame's local fits in one compiled call
        kappa_per_m[top.measured] = local_curvature_of_midlines(midline_m[top.measured], scale_m, noise_bl) / scale_m
    else:
        for index in np.flatnonzero(top.measured):
            kappa_per_m[index] = curvature_at_stations(midline_m[index], body_length=scale_m) / scale_m
    front_length = None
    if front is not None:
        front_track, front_camera, offset = front
        if front_track.decode_error:
            warnings.append(f"front view: {front_track.decode_error}")
        front_length = _front_body_length(front_track, front_camera, offset, top, midline_m, length_m, sizes)
    body_length, size_source = _choose_body_length(front_length, top_length, species)
    if front is not None and front_length is None:
        warnings.append(f"front view: fewer than {sizes.min_frames} usable side-on frames; body length from the "
                        f"{size_source.replace('_', ' ')}")
    elif size_source == "species_median":
        warnings.append(f"top view: fewer than {sizes.min_frames} clean frames; body length is the species median")
    low, high = sizes.plausible_m
    # a fallback must not hide a wrong scale: the top view's own lengths are checked whatever decides
    for length, how in ((body_length, size_source), (float(np.nanmedian(length_m)), "top-view midlines")):
        if not low <= length <= high:
            raise ExtractionError(
                f"{source}: measured body length {length * 100:.3g} cm ({how}) is outside the plausible "
                f"{low * 100:.3g}-{high * 100:.3g} cm; check the px-per-metre calibration ({camera.px_per_m:g} px/m "
                "for the top view)")
    if front_length is not None and top_length is not None and \
            abs(front_length / top_length - 1) > sizes.max_view_disagreement:
        warnings.append(f"body length from the front view ({front_length * 100:.3g} cm) and the top view "
                        f"({top_length * 100:.3g} cm) differ by more than "
                        f"{sizes.max_view_disagreement:.0%}; check both calibrations")

    kappa_bl = kappa_per_m * body_length
    with np.errstate(invalid="ignore"):
        max_kappa = np.max(np.abs(kappa_bl), axis=1)
    quality = classify(top.found, top.degenerate, length_m, max_kappa, preset.quality)
    centroid_m = np.where(top.measured[:, None], camera.unproject(top.centroid_px)[:, :2], np.nan)
    heading = midline_heading(midline_m)
    behavior = to_control_rate(top.t_s, centroid_m, heading, kappa_bl, quality, preset.path_window_s)

    clean = behavior.clean
    if clean.sum() >= 2:
        kappa_clean = np.where(clean[:, None], behavior.kappa_bl, np.nan)
        enough = clean.sum() >= MIN_FRAMES_FOR_FREQUENCY
        frequency = dominant_frequency(kappa_clean, CONTROL_DT_S) if enough else float("nan")
        tail_beat = tail_beat_frequency(kappa_clean, CONTROL_DT_S) if enough else float("nan")
        path = np.where(clean[:, None], behavior.xy_m, np.nan)
        speed = swim_speed(path, CONTROL_DT_S, body_length) if _has_consecutive(clean) else float("nan")
    else:
        frequency = tail_beat = speed = float("nan")
        warnings.append("fewer than 2 clean frames: no tail-beat frequency or swim speed")
    summary = Summary(
        fish_id=fish_id, species=species, body_length_m=float(body_length), size_source=size_source,
        n_frames=behavior.n_frames, n_clean=int(clean.sum()),
        dominant_freq_hz=_json_number(frequency), swim_speed_bl_s=_json_number(speed),
        tailbeat_freq_hz=_json_number(tail_beat),
        body_length_front_m=front_length, body_length_top_m=top_length,
        quality_counts=quality_counts(behavior.quality),
        video={"frames_expected": top.n_frames_expected, "frames_decoded": len(top.t_s),
               "duration_s": float(top.t_s[-1]) if len(top.t_s) else 0.0},
        warnings=warnings, extractor_version=package_version(),
    )
    return Extraction(behavior, summary)


def _json_number(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _has_consecutive(clean: np.ndarray) -> bool:
    return bool(np.any(clean[1:] & clean[:-1]))


def _robust_length(lengths: np.ndarray, valid: np.ndarray, preset: BodyLengthPreset) -> float | None:
    """Median of ``lengths`` over ``valid`` frames within ``accepted_ratio`` of their running median;
    None with fewer than ``min_frames`` such frames."""
    values = lengths[valid & np.isfinite(lengths)]
    if len(values) < preset.min_frames:
        return None
    running = median_filter(values, size=min(preset.running_window, len(values)), mode="nearest")
    low, high = preset.accepted_ratio
    kept = values[(values >= low * running) & (values <= high * running)]
    return float(np.median(kept)) if len(kept) >= preset.min_frames else None


def _front_body_length(front: ViewTrack, camera: Camera, sync_offset_s: float, top: ViewTrack,
                       top_midline_m: np.ndarray, top_length_m: np.ndarray, preset: BodyLengthPreset) -> float | None:
    """Body length from the side silhouette: its length in the front view, divided by how much of
    the fish's length lies along the tank at that instant (measured on the synchronised top-view
    midline), over frames where the fish is seen nearly side-on."""
    if not front.measured.any():
        return None
    span_x = np.abs(top_midline_m[:, 0, 0] - top_midline_m[:, -1, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        lateral = span_x / top_length_m
    instant = top.t_s + sync_offset_s
    index = np.clip(np.searchsorted(front.t_s, instant), 0, len(front.t_s) - 1)
    previous = np.clip(index - 1, 0, len(front.t_s) - 1)
    index = np.where(np.abs(front.t_s[previous] - instant) < np.abs(front.t_s[index] - instant), previous, index)
    period = float(np.median(np.diff(front.t_s))) if len(front.t_s) > 1 else np.inf
    synchronous = np.abs(front.t_s[index] - instant) <= 0.5 * period  # no pairing past either video's end
    front_length_m = front.midline_length_px[index] / camera.px_per_m
    valid = synchronous & front.measured[index] & top.measured & (lateral >= preset.min_lateral_ratio)
    with np.errstate(invalid="ignore", divide="ignore"):
        return _robust_length(front_length_m / lateral, valid, preset)


def _choose_body_length(front_m: float | None, top_m: float | None, species: str) -> tuple[float, str]:
    if front_m is not None:
        return front_m, "front_view"
    if top_m is not None:
        return top_m, "top_view"
    return species_median_body_length(species), "species_median"


def to_control_rate(t_s: np.ndarray, centroid_m: np.ndarray, heading_rad: np.ndarray, kappa_bl: np.ndarray,
                    quality: np.ndarray, path_window_s: float = DEFAULT_EXTRACTION.path_window_s) -> Behavior:
    """Resample per-video-frame measurements (times ``t_s``) to the 30 Hz grid starting at ``t_s[0]``.

    Values are interpolated linearly between the two video frames around each 30 Hz instant
    (NaN if either is missing; the frame itself when the instant falls on it). A 30 Hz frame
    is clean only if both video frames are; otherwise it takes the first failing code. The
    path is then smoothed (Savitzky-Golay, ``path_window_s``, quadratic) over each run of
    measured frames, which also gives the speed.
    """
    t_s = np.asarray(t_s, float)
    if len(t_s) < 2 or np.any(np.diff(t_s) <= 0):
        raise ValueError(f"need at least 2 video frames with increasing times, got {len(t_s)}")
    # a 30 Hz instant within GRID_TOLERANCE of a frame's time is that frame (timestamps are rounded)
    n = int(np.floor((t_s[-1] - t_s[0]) * CONTROL_RATE_HZ + GRID_TOLERANCE)) + 1
    grid = t_s[0] + np.arange(n) / CONTROL_RATE_HZ
    right = np.clip(np.searchsorted(t_s, grid, side="right"), 1, len(t_s) - 1)
    left = right - 1
    span = t_s[right] - t_s[left]
    weight = np.clip((grid - t_s[left]) / span, 0.0, 1.0)
    on_left, on_right = weight * span * CONTROL_RATE_HZ < GRID_TOLERANCE, (1 - weight) * span * CONTROL_RATE_HZ < GRID_TOLERANCE
    dropped = (span > MAX_FRAME_GAP * np.median(np.diff(t_s))) & ~on_left & ~on_right  # frames missing from the video

    def interpolate(values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, float)
        shape = (-1,) + (1,) * (values.ndim - 1)
        w = weight.reshape(shape)
        mixed = (1 - w) * values[left] + w * values[right]
        gap = np.isnan(mixed)  # on a frame, a missing neighbour does not matter
        mixed = np.where(gap & on_left.reshape(shape), values[left], mixed)
        mixed = np.where(gap & on_right.reshape(shape), values[right], mixed)
        return np.where(dropped.reshape(shape), np.nan, mixed)

    unwrapped = unwrap_finite(heading_rad)
    heading = np.angle(np.exp(1j * interpolate(unwrapped)))
    q_left, q_right = quality[left], quality[right]
    quality_30 = np.where(on_right, q_right, np.where(on_left | (q_left != Quality.OK), q_left, q_right)).astype(np.int8)
    quality_30[dropped] = Quality.NO_BLOB
    xy, velocity = _smooth_path(interpolate(centroid_m), max(3, int(round(path_window_s * CONTROL_RATE_HZ)) | 1))
    return Behavior(grid - t_s[0], xy, heading, np.linalg.norm(velocity, axis=1), interpolate(kappa_bl), quality_30)


def _smooth_path(xy: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Savitzky-Golay smoothed positions and velocity (per second) over each run of finite rows;
    runs shorter than ``window`` keep their positions and get NaN velocity."""
    smooth, velocity = xy.copy(), np.full_like(xy, np.nan)
    finite = np.isfinite(xy).all(axis=1)
    edges = np.flatnonzero(np.diff(np.r_[0, finite.astype(np.int8), 0]))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start >= window:
            run = xy[start:stop]
            smooth[start:stop] = savgol_filter(run, window, 2, axis=0)
            velocity[start:stop] = savgol_filter(run, window, 2, deriv=1, delta=CONTROL_DT_S, axis=0)
    return smooth, velocity


STALE_ON_REWRITE = (SUMMARY_FILE, PROFILES_FILE, CANONICAL_FILE, BLM_FILE, BLM_SUMMARY_FILE)
"""Files derived from an extraction, removed before it is written again."""


def save_extraction(extraction: Extraction, out_dir: str | os.PathLike) -> Path:
    """Write ``behavior.parquet``, ``profiles.npz`` and the canonical frame (when there are), then
    ``summary.json`` (the completion mark) into ``out_dir``, each atomically."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in STALE_ON_REWRITE:  # an interrupted rewrite must not leave an old summary beside a new table
        (out_dir / stale).unlink(missing_ok=True)
    extraction.behavior.save(out_dir / BEHAVIOR_FILE)
    if extraction.profiles is not None:
        extraction.profiles.save(out_dir / PROFILES_FILE)
    if extraction.canonical is not None:
        save_canonical(out_dir, *extraction.canonical)
    extraction.summary.save(out_dir / SUMMARY_FILE)
    return out_dir


def is_extracted(out_dir: str | os.PathLike) -> bool:
    """Both outputs are there (``summary.json`` is written last)."""
    return (Path(out_dir) / SUMMARY_FILE).is_file() and (Path(out_dir) / BEHAVIOR_FILE).is_file()


def _extract_into(recording: Path, out_dir: Path, copies: Mapping[str, Path] | None = None,
                  copy_scale: float = 1.0) -> Summary:
    extraction = extract_recording(recording, copies=copies, copy_scale=copy_scale)
    save_extraction(extraction, out_dir)
    return extraction.summary


def extract_recordings(todo: dict[Path, Path], workers: int | None = None, progress: bool = True,
                       on_done: Callable[[Summary], None] | None = None,
                       copies: Mapping[Path, Mapping[str, Path]] | None = None, copy_scale: float = 1.0,
                       executor: Executor | None = None) -> list[str]:
    """Extract each recording ``todo[recording] -> out_dir``, ``workers`` processes at a time
    (default: all cores) or on ``executor``. One broken recording does not stop the others: returns one
    ``"<recording>: <reason>"`` per failure. ``on_done`` sees each finished fish's summary.
    ``copies[recording]`` asks for seekable copies of its views (see :func:`extract_recording`)."""
    copies = copies or {}
    failures = []
    executor = executor or LocalExecutor(workers)
    recordings = list(todo)
    arguments = [(recording, todo[recording], copies.get(recording), copy_scale) for recording in recordings]
    shared = sorted({Path(out_dir).parent for out_dir in todo.values()})
    with tqdm(total=len(todo), unit="fish", desc="extract", disable=not progress) as bar:
        for outcome in executor.map(_extract_into, arguments, shared=shared):
            if outcome.error is not None:  # one broken recording must not stop the others
                failures.append(f"{recordings[outcome.index]}: {outcome.error}")
            elif on_done is not None:
                on_done(outcome.value)
            bar.update()
    return sorted(failures)
