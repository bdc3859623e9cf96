"""The benchmark's episodes: which fish take part, and where each 5 s episode starts.

- Task 1 (``trajectory_following``): a window of ``EPISODE_FRAMES`` 30 Hz frames of the
  fish's own path, every frame with a measured position, at least
  ``min_clean_fraction`` of them clean.
- Task 2 (``free_swimming``): an initial state with at least 5 s of clean data ahead:
  every frame of the window clean.

Starts are drawn without replacement from the valid ones by a generator seeded with the
preset's seed, the fish id and the task, so the episodes of a fish never move when other
fish are added. Fish are chosen as in the paper: per species the two (Task 1) or the one
(Task 2) with the most clean frames among those with at least one episode, ties broken by
fish id.

>>> clean = np.ones(156, bool); clean[5] = False       # 5.2 s, one unclean frame
>>> valid_starts(FREE_SWIMMING, np.ones(156, bool), clean)
array([6])
>>> len(valid_starts(TRAJECTORY_FOLLOWING, np.ones(156, bool), clean))
7
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from v2sf_data.contracts import EPISODE_FRAMES, FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING

EPISODES_VERSION = "1"
"""Bump when a change to the episode draw changes the windows (:mod:`v2sf_data.manifest`)."""


@dataclass(frozen=True)
class EpisodePreset:
    """How the benchmark's fixed episodes are drawn."""

    episodes_per_fish: int = 20
    """Episodes per fish and task (the paper's 20 Task 2 initial states); fewer when fewer starts are valid."""
    min_clean_fraction: float = 0.6
    """Task 1: fraction of a window's frames that must be clean."""
    seed: int = 0
    trajectory_fish_per_species: int = 2
    free_swimming_fish_per_species: int = 1


BENCHMARK_EPISODES = EpisodePreset()


@dataclass(frozen=True)
class EpisodeRule:
    """Where one task's episodes may start and how many fish of a species take part."""

    path_measured: bool
    """Every frame of the window needs a measured position."""
    min_clean_fraction: float
    """Fraction of the window's frames that must be clean (1: all of them)."""
    fish_per_species: int


def episode_rules(preset: EpisodePreset = BENCHMARK_EPISODES) -> dict[str, EpisodeRule]:
    """Each benchmark task's episode rule (see the module docstring), in the order of ``TASKS``."""
    return {TRAJECTORY_FOLLOWING: EpisodeRule(True, preset.min_clean_fraction, preset.trajectory_fish_per_species),
            FREE_SWIMMING: EpisodeRule(False, 1.0, preset.free_swimming_fish_per_species)}


@dataclass(frozen=True)
class Window:
    """One episode: frames ``[start_frame, end_frame)`` of a fish's 30 Hz behaviour."""

    task: str
    episode: int
    start_frame: int
    end_frame: int
    clean_fraction: float


def _window_sums(flags: np.ndarray, length: int) -> np.ndarray:
    """Number of True values in every window of ``length`` (one per possible start)."""
    total = np.concatenate([[0], np.cumsum(flags, dtype=np.int64)])
    return total[length:] - total[:-length]


def valid_starts(task: str, path_measured: np.ndarray, clean: np.ndarray,
                 preset: EpisodePreset = BENCHMARK_EPISODES) -> np.ndarray:
    """Start frames ``(m,)`` at which a ``task`` episode may begin (see the module docstring)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
    path_measured, clean = np.asarray(path_measured, bool), np.asarray(clean, bool)
    if len(clean) < EPISODE_FRAMES:
        return np.zeros(0, dtype=np.int64)
    rule = episode_rules(preset)[task]
    ok = _window_sums(clean, EPISODE_FRAMES) >= rule.min_clean_fraction * EPISODE_FRAMES
    if rule.path_measured:
        ok &= _window_sums(path_measured, EPISODE_FRAMES) == EPISODE_FRAMES
    return np.flatnonzero(ok)


def _generator(preset: EpisodePreset, fish_id: str, task: str) -> np.random.Generator:
    return np.random.default_rng([preset.seed, zlib.crc32(fish_id.encode()), TASKS.index(task)])


def episode_windows(fish_id: str, xy_m: np.ndarray, clean: np.ndarray,
                    preset: EpisodePreset = BENCHMARK_EPISODES) -> list[Window]:
    """The fish's fixed episodes of both tasks, from its 30 Hz path ``xy_m (N, 2)`` and ``clean (N,)``."""
    xy_m, clean = np.asarray(xy_m, float), np.asarray(clean, bool)
    if xy_m.shape != (len(clean), 2):
        raise ValueError(f"xy_m must be ({len(clean)}, 2) like clean, got {xy_m.shape}")
    measured = np.isfinite(xy_m).all(axis=1)
    windows = []
    for task in TASKS:
        starts = valid_starts(task, measured, clean, preset)
        count = min(preset.episodes_per_fish, len(starts))
        chosen = np.sort(_generator(preset, fish_id, task).choice(starts, size=count, replace=False))
        windows += [Window(task, episode, int(start), int(start) + EPISODE_FRAMES,
                           float(clean[start:start + EPISODE_FRAMES].mean()))
                    for episode, start in enumerate(chosen)]
    return windows


@dataclass(frozen=True)
class FishEpisodes:
    """What selection needs to know of one fish."""

    fish_id: str
    species: str
    n_clean: int
    episodes: dict[str, int]
    """Episodes per task."""


def select_benchmark_fish(fish: Iterable[FishEpisodes],
                          preset: EpisodePreset = BENCHMARK_EPISODES) -> dict[str, set[str]]:
    """The fish ids of each task's benchmark set: per species, most clean frames first."""
    fish = list(fish)
    chosen: dict[str, set[str]] = {}
    for task, rule in episode_rules(preset).items():
        count = rule.fish_per_species
        taken: dict[str, int] = {}
        chosen[task] = set()
        for candidate in sorted((f for f in fish if f.episodes.get(task, 0) > 0), key=lambda f: (-f.n_clean, f.fish_id)):
            if taken.get(candidate.species, 0) < count:
                chosen[task].add(candidate.fish_id)
                taken[candidate.species] = taken.get(candidate.species, 0) + 1
    return chosen
