"""``v2sf-data build``: recordings -> a Hugging Face dataset folder.

For every recording the build extracts the behaviour and fits the BLM (cached per fish
under ``OUT/.build/<fish_id>/``, so a killed build resumes where it stopped), copies the
videos to ``OUT/videos/<species>/<fish_id>/``, draws the benchmark's fixed episodes and
writes the config tables of :mod:`v2sf_data.schema` under ``OUT/data/`` and the dataset
card ``OUT/README.md``. Every file is written under a temporary name and renamed; the
card is written last and removed first, so a folder with a card is a finished dataset.

>>> build_dataset(["recordings/catfish/catfish_001"], "dataset")        # doctest: +SKIP
BuildReport(out=PosixPath('dataset'), n_fish=1, extracted=1, ...)
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from v2sf_data.behavior.extract import extract_recordings, is_extracted
from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary
from v2sf_data.blm import BLM, BLM_FILE, PAPER_BLM, BLMPreset, fit_extracted, load_coefficients
from v2sf_data.card import write_card
from v2sf_data.contracts import FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING
from v2sf_data.episodes import BENCHMARK_EPISODES, EpisodePreset, FishEpisodes, Window, episode_windows, select_benchmark_fish
from v2sf_data.executors import Executor
from v2sf_data.executors.local import LocalExecutor
from v2sf_data.files import copy_file_atomic, write_parquet_atomic
from v2sf_data.recording import FRONT_VIDEO, TOP_VIDEO, RecordingInfo
from v2sf_data.release import CALIBRATION_KEY, RELEASE_KEY, scan_release, sha256_file, stage_release
from v2sf_data.schema import (ASSET_DIR, BUILD_DIR, CARD_FILE, DATA_DIR, FISH, FRAMES, VIDEO_DIR, WINDOWS_CONFIG, Config,
                              dataset_configs, video_path)
from v2sf_data.stages import BuildStage, StageError, registered_stages, stage_columns
from v2sf_data.video import VideoError, is_seekable, reencode_video, video_info

class BuildError(ValueError):
    """A build that cannot go on; the message names the recordings or files at fault."""


@dataclass(frozen=True)
class BuildPreset:
    blm: BLMPreset = PAPER_BLM
    episodes: EpisodePreset = BENCHMARK_EPISODES
    video_scale: float = 1.0
    """Size of the dataset's videos relative to the raw ones. At 1 a raw video that is already
    seekable H.264 (a keyframe at least every 2 s) is copied, any other is re-encoded with a
    keyframe every second; below 1 every video is re-encoded at that scale."""


DEFAULT_BUILD = BuildPreset()


@dataclass(frozen=True)
class BuildReport:
    out: Path
    n_fish: int
    extracted: int
    """Recordings extracted by this run (the others were cached)."""
    episodes: dict[str, int] = field(default_factory=dict)
    """Episodes per task."""
    problems: list[str] = field(default_factory=list)
    """Inputs left out of the dataset, one line each (builds that keep going past bad input)."""


@dataclass(frozen=True)
class _Fish:
    info: RecordingInfo
    recording: Path
    summary: Summary
    behavior: Behavior
    blm: BLM
    coefficients: np.ndarray
    windows: list[Window]


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise BuildError(f"{out} exists and is not a folder; choose another OUT_DATASET")
    if out.is_dir() and any(out.iterdir()) and not ((out / CARD_FILE).is_file() or (out / BUILD_DIR).is_dir()):
        raise BuildError(f"{out} is a non-empty folder that is not a dataset being built; "
                         "choose a new or empty OUT_DATASET")


def build_dataset(recordings: Sequence[str | os.PathLike], out: str | os.PathLike, workers: int | None = None,
                  preset: BuildPreset = DEFAULT_BUILD, license: str | None = None, progress: bool = True,
                  keep_going: bool = False, problems: Sequence[str] = (),
                  stages: Sequence[BuildStage] | None = None, executor: Executor | None = None) -> BuildReport:
    """Build (or finish building) the dataset folder ``out`` from recording folders; the extraction runs
    ``workers`` processes at a time, or on ``executor`` (:mod:`v2sf_data.executors`); the per-fish stages run
    on ``executor`` too when it is not the local one (one job per fish), else in this process, one fish after
    another.

    ``stages``: the per-fish stages of other packages, each filling its config (default: every registered
    one, :func:`~v2sf_data.stages.registered_stages`, which fails when the ``assets`` stage is not installed;
    ``()`` builds the dataset without them).

    ``license`` is written into the card (default: ``cc-by-4.0`` for synthetic recordings,
    ``unknown`` otherwise). Raises :class:`BuildError` naming every recording that could
    not be extracted, after extracting all the others (their outputs are kept); with
    ``keep_going`` the dataset is built from the others instead and the failures join
    ``problems`` (inputs already left out) in the report and the card. A ``recording.json`` that cannot be read
    is such a failure too, found before any extraction (every one of them listed).
    """
    recordings = list(dict.fromkeys(Path(recording) for recording in recordings))
    if not recordings:
        raise BuildError("no recordings to build from")
    out = Path(out)
    _check_out(out)
    try:
        stages = registered_stages() if stages is None else tuple(stages)
    except StageError as exc:
        raise BuildError(str(exc)) from None
    infos, unreadable = {}, []
    for recording in recordings:
        try:
            infos[recording] = RecordingInfo.load(recording)
        except (ValueError, TypeError, AttributeError, OSError, RecursionError) as exc:  # every one of them listed
            unreadable.append(f"{recording}: {exc}" if str(recording) not in str(exc) else str(exc))
    if unreadable and not keep_going:
        raise BuildError(f"{len(unreadable)} of {len(recordings)} recordings cannot be read (fix or remove them and "
                         "run the build again):\n  " + "\n  ".join(unreadable))
    problems = [*problems, *(f"{line}; left out" for line in unreadable)]
    recordings = list(infos)
    if not recordings:
        raise BuildError("no recording could be read:\n  " + "\n  ".join(problems))
    ids = [info.fish_id for info in infos.values()]
    twice = sorted({fish_id for fish_id in ids if ids.count(fish_id) > 1})
    if twice:
        raise BuildError(f"fish ids occur in more than one recording: {', '.join(twice)}; a dataset holds each fish once")
    work = out / BUILD_DIR
    work.mkdir(parents=True, exist_ok=True)
    (out / CARD_FILE).unlink(missing_ok=True)  # unfinished from here until the card is rewritten

    folders = {recording: work / info.fish_id for recording, info in infos.items()}
    todo = {recording: folder for recording, folder in folders.items() if not is_extracted(folder)}
    copies = {recording: _seekable_targets(recording, infos[recording], out, preset) for recording in todo}
    failures = extract_recordings(todo, workers, progress, copies=copies, copy_scale=preset.video_scale,
                                  executor=executor)
    if failures and not keep_going:
        raise BuildError(f"{len(failures)} of {len(todo)} recordings could not be extracted (the others are kept; "
                         "fix or remove these and run the build again):\n  " + "\n  ".join(failures))
    problems = [*problems, *failures]
    folders = {recording: folder for recording, folder in folders.items() if is_extracted(folder)}
    if not folders:
        raise BuildError("no recording could be extracted:\n  " + "\n  ".join(problems))

    blms = _fit_blms(list(folders.values()), preset.blm, keep_going, problems)
    folders = {recording: folder for recording, folder in folders.items() if folder in blms}
    fish = []
    for recording, folder in tqdm(folders.items(), desc="tables", unit="fish", disable=not progress):
        summary, behavior = Summary.load(folder / SUMMARY_FILE), Behavior.load(folder / BEHAVIOR_FILE)
        windows = episode_windows(summary.fish_id, behavior.xy_m, behavior.clean, preset.episodes)
        fish.append(_Fish(infos[recording], recording, summary, behavior, blms[folder],
                          load_coefficients(folder / BLM_FILE), windows))
        _copy_videos(recording, infos[recording], out, preset)
    fish.sort(key=lambda f: f.info.fish_id)
    _remove_stale(out, {f.info.fish_id for f in fish})
    chosen = select_benchmark_fish(
        [FishEpisodes(f.info.fish_id, f.info.species, f.summary.n_clean,
                      {task: sum(w.task == task for w in f.windows) for task in TASKS}) for f in fish],
        preset.episodes)

    configs: dict[str, Config] = {**dataset_configs(preset.blm.n_modes), **{stage.config.name: stage.config for stage in stages}}
    tables = {FISH: _fish_columns(fish, chosen), FRAMES: _frame_columns(fish), WINDOWS_CONFIG: _window_columns(fish)}
    for stage in stages:
        rows = _stage_rows(stage, [(folders[f.recording], f.info.species, f.info.fish_id) for f in fish], out,
                           executor, progress)
        try:
            tables[stage.config.name] = stage_columns(stage, rows, [f.info.fish_id for f in fish])
        except StageError as exc:
            raise BuildError(str(exc)) from None
    written = {configs[name].path for name in tables}
    for table in (out / DATA_DIR).glob("*.parquet"):  # an earlier build's table (of a stage left out this time)
        if table.relative_to(out).as_posix() not in written:
            table.unlink()
    for name, columns in tables.items():
        (out / configs[name].path).parent.mkdir(parents=True, exist_ok=True)
        write_parquet_atomic(out / configs[name].path, configs[name].to_arrow(columns))
    synthetic = all(f.info.generator is not None for f in fish)
    write_card(out, configs, tables[FISH], [f.info for f in fish], preset,
               license or ("cc-by-4.0" if synthetic else "unknown"), n_frames=len(tables[FRAMES]["frame"]),
               problems=problems)
    return BuildReport(out, len(fish), len(todo),
                       {task: sum(w.task == task for f in fish for w in f.windows) for task in TASKS}, problems)


def _stage_row(stage: BuildStage, extraction_dir: Path, out: Path, species: str, fish_id: str) -> Mapping[str, object]:
    """The job of a stage's fan-out: one fish's row (the stage writes its files under ``out``)."""
    return stage.row(extraction_dir, out, species, fish_id)


def _stage_rows(stage: BuildStage, fish: list[tuple[Path, str, str]], out: Path, executor: Executor | None,
                progress: bool) -> list[Mapping[str, object]]:
    """``stage``'s row of every ``(extraction folder, species, fish id)``, in that order: one job per fish on
    ``executor``, except on the local executor (or None): one after another in this process, where a fish's
    stage costs less than starting a pool's workers (docs/scaling.md); a stage that raises stops the build."""
    if executor is None or isinstance(executor, LocalExecutor):
        executor = LocalExecutor(1)
    rows: list[Mapping[str, object] | None] = [None] * len(fish)
    arguments = [(stage, folder, out, species, fish_id) for folder, species, fish_id in fish]
    with tqdm(total=len(fish), desc=stage.config.name, unit="fish", disable=not progress) as bar:
        for outcome in executor.map(_stage_row, arguments, shared=[out]):
            rows[outcome.index] = outcome.result()
            bar.update()
    return rows  # type: ignore[return-value]


def _fit_blms(folders: list[Path], preset: BLMPreset, keep_going: bool, problems: list[str]) -> dict[Path, BLM]:
    """:func:`fit_extracted`; with ``keep_going`` a fish whose BLM cannot be fitted is left out (named in ``problems``)."""
    remaining = list(folders)
    while True:
        try:
            return fit_extracted(remaining, preset)
        except ValueError as exc:
            bad = next((folder for folder in remaining if str(exc).startswith(str(folder))), None)
            if not keep_going or bad is None or len(remaining) == 1:
                raise
            remaining.remove(bad)
            problems.append(f"{bad.name}: no BLM ({exc}); left out")


def _seekable_targets(recording: Path, info: RecordingInfo, out: Path, preset: BuildPreset) -> dict[str, Path]:
    """The views of ``recording`` the dataset stores re-encoded (see :attr:`BuildPreset.video_scale`), and where."""
    targets = {}
    for view, name in (("top", TOP_VIDEO), ("front", FRONT_VIDEO)):
        source = recording / name
        try:
            seekable = is_seekable(video_info(source))
        except VideoError:  # the extraction names it
            continue
        if preset.video_scale != 1.0 or not seekable:
            targets[view] = out / video_path(info.species, info.fish_id, name)
    return targets


def _copy_videos(recording: Path, info: RecordingInfo, out: Path, preset: BuildPreset = DEFAULT_BUILD) -> None:
    """The dataset's videos of one fish: copies of seekable raw videos, re-encoded copies of the others
    (written during the extraction's decode; made here when the extraction was cached)."""
    reencoded = _seekable_targets(recording, info, out, preset)
    for view, name in (("top", TOP_VIDEO), ("front", FRONT_VIDEO)):
        source, target = recording / name, out / video_path(info.species, info.fish_id, name)
        if not source.is_file():
            raise BuildError(f"{source}: missing; every recording needs {TOP_VIDEO} and {FRONT_VIDEO}")
        if view in reencoded:
            if not target.is_file():
                reencode_video(source, target, preset.video_scale)
            continue
        if target.is_file() and target.stat().st_size == source.stat().st_size:
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        copy_file_atomic(source, target)


def _remove_stale(out: Path, fish_ids: set[str]) -> None:
    """Videos and assets of fish an earlier build of ``out`` had and this one does not (they would be pushed)."""
    for folder in [*(out / VIDEO_DIR).glob("*/*"), *(out / ASSET_DIR).glob("*/*")]:
        if folder.is_dir() and folder.name not in fish_ids:
            shutil.rmtree(folder)


def _optional(value: float | None) -> float | None:
    return None if value is None or not np.isfinite(value) else float(value)


def _fish_columns(fish: list[_Fish], chosen: dict[str, set[str]]) -> dict[str, list]:
    return {
        "fish_id": [f.info.fish_id for f in fish],
        "species": [f.info.species for f in fish],
        "body_length_m": [f.summary.body_length_m for f in fish],
        "size_source": [f.summary.size_source for f in fish],
        "fps": [f.info.fps for f in fish],
        "n_frames": [f.behavior.n_frames for f in fish],
        "n_clean": [f.summary.n_clean for f in fish],
        "top_video": [video_path(f.info.species, f.info.fish_id, TOP_VIDEO) for f in fish],
        "front_video": [video_path(f.info.species, f.info.fish_id, FRONT_VIDEO) for f in fish],
        "blm_mean": [f.blm.mean for f in fish],
        "blm_components": [f.blm.components for f in fish],
        "blm_explained_variance": [f.blm.explained_variance_ratio for f in fish],
        "blm_a_max": [f.blm.a_max for f in fish],
        "blm_delta_a_max": [f.blm.delta_a_max for f in fish],
        "basis_source": [f.blm.basis_source for f in fish],
        "dominant_freq_hz": [_optional(f.summary.dominant_freq_hz) for f in fish],
        "swim_speed_bl_s": [_optional(f.summary.swim_speed_bl_s) for f in fish],
        "in_trajectory_following": [f.info.fish_id in chosen[TRAJECTORY_FOLLOWING] for f in fish],
        "in_free_swimming": [f.info.fish_id in chosen[FREE_SWIMMING] for f in fish],
        **_provenance_columns(fish),
    }


def _provenance_columns(fish: list[_Fish]) -> dict[str, list]:
    """Scales and raw files of each fish (``recording.json``'s release and calibration blocks when it
    has them; else its own cameras and videos, hashed here)."""
    rows = [(f, f.info.extra.get(RELEASE_KEY) or {}, f.info.extra.get(CALIBRATION_KEY) or {}) for f in fish]

    def raw(f: _Fish, release: dict, view: str, name: str) -> tuple[str, str]:
        if view in release:
            return release[view]["path"], release[view]["sha256"]
        return f"{f.info.species}/{f.info.fish_id}/{name}", sha256_file(f.recording / name)

    tops = [raw(f, release, "top", TOP_VIDEO) for f, release, _ in rows]
    fronts = [raw(f, release, "front", FRONT_VIDEO) for f, release, _ in rows]
    default_source = {True: "synthetic: the renderer's exact cameras (recording.json)", False: "recording.json"}
    return {
        "top_px_per_m": [f.info.cameras["top"].px_per_m for f in fish],
        "front_px_per_m": [f.info.cameras["front"].px_per_m for f in fish],
        "calibration_source": [calibration.get("source") or default_source[f.info.generator is not None]
                               for f, _, calibration in rows],
        "calibration_flags": [list(calibration.get("flags", [])) for _, _, calibration in rows],
        "raw_top_video": [path for path, _ in tops], "raw_top_sha256": [digest for _, digest in tops],
        "raw_front_video": [path for path, _ in fronts], "raw_front_sha256": [digest for _, digest in fronts],
        "published_asset": [release.get("published_asset") for _, release, _ in rows],
        "reference_body_length_m": [_optional(release.get("reference_body_length_m")) for _, release, _ in rows],
    }


def _frame_columns(fish: list[_Fish]) -> dict[str, np.ndarray]:
    def stack(values) -> np.ndarray:
        return np.concatenate([np.asarray(value) for value in values])

    behaviors = [f.behavior for f in fish]
    return {
        "fish_id": [f.info.fish_id for f in fish for _ in range(f.behavior.n_frames)],
        "frame": stack(np.arange(b.n_frames, dtype=np.int32) for b in behaviors),
        "t": stack(b.t_s for b in behaviors),
        "x": stack(b.xy_m[:, 0] for b in behaviors),
        "y": stack(b.xy_m[:, 1] for b in behaviors),
        "heading": stack(b.heading_rad for b in behaviors),
        "speed": stack(b.speed_m_s for b in behaviors),
        "curvature": stack(b.kappa_bl for b in behaviors),
        "blm_coefficients": stack(f.coefficients for f in fish),
        "quality": stack(b.quality for b in behaviors),
        "clean": stack(b.clean for b in behaviors),
    }


def _window_columns(fish: list[_Fish]) -> dict[str, list]:
    rows = [(f.info.fish_id, w) for f in fish for w in f.windows]
    return {
        "fish_id": [fish_id for fish_id, _ in rows],
        "task": [TASKS.index(w.task) for _, w in rows],
        "episode": [w.episode for _, w in rows],
        "start_frame": [w.start_frame for _, w in rows],
        "end_frame": [w.end_frame for _, w in rows],
        "start_t": [float(f.behavior.t_s[w.start_frame]) for f in fish for w in f.windows],
        "clean_fraction": [w.clean_fraction for _, w in rows],
    }


def is_built(out: str | os.PathLike) -> bool:
    """``out`` is a finished dataset folder (its card is written last)."""
    return (Path(out) / CARD_FILE).is_file()


RELEASE_LICENSE = "cc-by-nc-4.0"
"""The licence of the public release's recordings, and so of datasets built from them."""
STAGING_DIR = "recordings"
"""``OUT/.build/recordings/<species>/<fish_id>/``: the release's fish staged as recording folders."""


def build_release(root: str | os.PathLike, out: str | os.PathLike, species: Sequence[str] | None = None,
                  fish: Sequence[str] | None = None, workers: int | None = None, preset: BuildPreset = DEFAULT_BUILD,
                  license: str | None = None, progress: bool = True, executor: Executor | None = None) -> BuildReport:
    """Build the dataset ``out`` straight from a release root (``data/raw_videos/<species>/top<NNN>.mp4``,
    ``front<NNN>.mp4``; only ``species`` / ``fish`` ids when given). Every bad input (unpaired
    view, unknown species folder, foreign file name, unreadable or undecodable video, failed
    extraction) is left out and named in ``BuildReport.problems``; every other fish is built.
    Raises :class:`BuildError` only when no fish can be built."""
    out = Path(out)
    _check_out(out)
    scan = scan_release(root, species, fish)
    if not scan.fish:
        raise BuildError(f"{root}: no fish to build" + ("".join(f"\n  {line}" for line in scan.problems) or
                                                        " (no top<NNN>.mp4 + front<NNN>.mp4 pairs)"))
    folders, problems = stage_release(scan, out / BUILD_DIR / STAGING_DIR)
    if not folders:
        raise BuildError(f"{root}: no fish could be read:\n  " + "\n  ".join(problems))
    return build_dataset(folders, out, workers, preset, license or RELEASE_LICENSE, progress,
                         keep_going=True, problems=problems, executor=executor)
