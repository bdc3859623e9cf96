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
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
from tqdm import tqdm

from v2sf_data.behavior.extract import extract_recordings, is_extracted
from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary
from v2sf_data.blm import BLM, BLM_FILE, PAPER_BLM, BLMPreset, fit_extracted, load_coefficients
from v2sf_data.card import write_card
from v2sf_data.contracts import FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING
from v2sf_data.episodes import BENCHMARK_EPISODES, EpisodePreset, FishEpisodes, Window, episode_windows, select_benchmark_fish
from v2sf_data.files import copy_file_atomic, write_parquet_atomic
from v2sf_data.recording import FRONT_VIDEO, TOP_VIDEO, RecordingInfo
from v2sf_data.schema import (ASSET_DIR, ASSETS_CONFIG, BUILD_DIR, CARD_FILE, FISH, FRAMES, VIDEO_DIR, WINDOWS_CONFIG,
                              dataset_configs, video_path)

STAGE_GROUP = "video2swimfish.build_stages"
"""Entry points of stages other packages add to the build, each filling the config of its name:
``stage(extraction_dir, dataset_root, species, fish_id) -> row`` (``assets``: v2sf_sim)."""


class BuildError(ValueError):
    """A build that cannot go on; the message names the recordings or files at fault."""


@dataclass(frozen=True)
class BuildPreset:
    blm: BLMPreset = PAPER_BLM
    episodes: EpisodePreset = BENCHMARK_EPISODES


DEFAULT_BUILD = BuildPreset()


@dataclass(frozen=True)
class BuildReport:
    out: Path
    n_fish: int
    extracted: int
    """Recordings extracted by this run (the others were cached)."""
    episodes: dict[str, int] = field(default_factory=dict)
    """Episodes per task."""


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
                  preset: BuildPreset = DEFAULT_BUILD, license: str | None = None, progress: bool = True) -> BuildReport:
    """Build (or finish building) the dataset folder ``out`` from recording folders.

    ``license`` is written into the card (default: ``cc-by-4.0`` for synthetic recordings,
    ``unknown`` otherwise). Raises :class:`BuildError` naming every recording that could
    not be extracted, after extracting all the others (their outputs are kept).
    """
    recordings = list(dict.fromkeys(Path(recording) for recording in recordings))
    if not recordings:
        raise BuildError("no recordings to build from")
    out = Path(out)
    _check_out(out)
    infos = {recording: RecordingInfo.load(recording) for recording in recordings}
    ids = [info.fish_id for info in infos.values()]
    twice = sorted({fish_id for fish_id in ids if ids.count(fish_id) > 1})
    if twice:
        raise BuildError(f"fish ids occur in more than one recording: {', '.join(twice)}; a dataset holds each fish once")
    work = out / BUILD_DIR
    work.mkdir(parents=True, exist_ok=True)
    (out / CARD_FILE).unlink(missing_ok=True)  # unfinished from here until the card is rewritten

    folders = {recording: work / info.fish_id for recording, info in infos.items()}
    todo = {recording: folder for recording, folder in folders.items() if not is_extracted(folder)}
    failures = extract_recordings(todo, workers, progress)
    if failures:
        raise BuildError(f"{len(failures)} of {len(todo)} recordings could not be extracted (the others are kept; "
                         "fix or remove these and run the build again):\n  " + "\n  ".join(failures))

    blms = fit_extracted(list(folders.values()), preset.blm)
    fish = []
    for recording, folder in tqdm(folders.items(), desc="tables", unit="fish", disable=not progress):
        summary, behavior = Summary.load(folder / SUMMARY_FILE), Behavior.load(folder / BEHAVIOR_FILE)
        windows = episode_windows(summary.fish_id, behavior.xy_m, behavior.clean, preset.episodes)
        fish.append(_Fish(infos[recording], recording, summary, behavior, blms[folder],
                          load_coefficients(folder / BLM_FILE), windows))
        _copy_videos(recording, infos[recording], out)
    fish.sort(key=lambda f: f.info.fish_id)
    _remove_stale(out, {f.info.fish_id for f in fish})
    chosen = select_benchmark_fish(
        [FishEpisodes(f.info.fish_id, f.info.species, f.summary.n_clean,
                      {task: sum(w.task == task for w in f.windows) for task in TASKS}) for f in fish],
        preset.episodes)

    stages = {entry.name: entry.load() for entry in entry_points(group=STAGE_GROUP)}
    configs = dataset_configs(preset.blm.n_modes, with_assets=ASSETS_CONFIG in stages)
    tables = {FISH: _fish_columns(fish, chosen), FRAMES: _frame_columns(fish), WINDOWS_CONFIG: _window_columns(fish)}
    if ASSETS_CONFIG in stages:
        rows = [stages[ASSETS_CONFIG](folders[f.recording], out, f.info.species, f.info.fish_id)
                for f in tqdm(fish, desc="assets", unit="fish", disable=not progress)]
        tables[ASSETS_CONFIG] = {column.name: [row[column.name] for row in rows] for column in configs[ASSETS_CONFIG].columns}
    for name, columns in tables.items():
        (out / configs[name].path).parent.mkdir(parents=True, exist_ok=True)
        write_parquet_atomic(out / configs[name].path, configs[name].to_arrow(columns))
    synthetic = all(f.info.generator is not None for f in fish)
    write_card(out, configs, tables[FISH], [f.info for f in fish], preset,
               license or ("cc-by-4.0" if synthetic else "unknown"), n_frames=len(tables[FRAMES]["frame"]))
    return BuildReport(out, len(fish), len(todo),
                       {task: sum(w.task == task for f in fish for w in f.windows) for task in TASKS})


def _copy_videos(recording: Path, info: RecordingInfo, out: Path) -> None:
    for name in (TOP_VIDEO, FRONT_VIDEO):
        source, target = recording / name, out / video_path(info.species, info.fish_id, name)
        if not source.is_file():
            raise BuildError(f"{source}: missing; every recording needs {TOP_VIDEO} and {FRONT_VIDEO}")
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

