"""The benchmark's episodes: which fish take part, and where each 5 s episode starts.

- Task 1 (``trajectory_following``): a window of ``EPISODE_FRAMES`` 30 Hz frames of the
  fish's own path, every frame with a measured position, at least
  ``min_clean_fraction`` of them clean.
- Task 2 (``free_swimming``): an initial state with at least 5 s of clean data ahead:
  every frame of the window clean.

Every recording is split in time: its first ``floor(training_fraction * n_frames)``
frames (40%) are its *training segment*, the rest its *benchmark segment*. Benchmark
episodes start only in the benchmark segment (at or after :func:`split_frame`); training
episodes (:func:`training_starts`, every valid start whose whole window ends by the
split) lie wholly before it, so no training window shares a frame with a benchmark
window of either task and the benchmark episodes stay held out. A declared temporal
split rather than "every frame outside the drawn windows": 20 + 20 random 5 s windows
cover nearly every frame of a 20 s recording, and most of a 150 s one.

Benchmark starts are drawn without replacement from the valid ones by a generator seeded
with the preset's seed, the fish id and the task, so the episodes of a fish never move
when other fish are added. Fish are chosen as in the paper: per species the two (Task 1) or the one
(Task 2) with the most clean frames among those with at least one episode, ties broken by
fish id.

>>> clean = np.ones(156, bool); clean[5] = False       # 5.2 s, one unclean frame
>>> valid_starts(FREE_SWIMMING, np.ones(156, bool), clean)
array([6])
>>> len(valid_starts(TRAJECTORY_FOLLOWING, np.ones(156, bool), clean))
7
>>> split_frame(600)                                     # a 20 s recording
240
>>> everywhere = np.ones(600, bool)
>>> starts = training_starts(FREE_SWIMMING, everywhere, everywhere)
>>> int(starts[0]), int(starts[-1]), int(starts[-1]) + EPISODE_FRAMES   # windows end by frame 240
(0, 90, 240)
>>> starts = benchmark_starts(FREE_SWIMMING, everywhere, everywhere)
>>> int(starts[0]), int(starts[-1])
(240, 450)
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from v2sf_data.argparsing import did_you_mean
from v2sf_data.contracts import EPISODE_FRAMES, FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING

EPISODES_VERSION = "2"
"""Bump when a change to the episode draw changes the windows (:mod:`v2sf_data.manifest`).
2: benchmark windows only after the training segment (``EpisodePreset.training_fraction``)."""

BENCHMARK_POOL = "benchmark"
"""The fixed benchmark episodes (the dataset's ``windows`` config): what ``v2sf-eval submit`` scores."""
TRAINING_POOL = "training"
"""Every valid start in the fish's training segment (:func:`training_starts`): for training, never scored."""
EPISODE_POOLS = (BENCHMARK_POOL, TRAINING_POOL)
"""The episode pools an environment can start from (its ``episodes`` argument)."""


def check_episode_pool(name: str) -> str:
    """``name`` if it is one of :data:`EPISODE_POOLS`, else a ``ValueError`` naming the closest valid one."""
    if name not in EPISODE_POOLS:
        raise ValueError(f"unknown episodes {name!r}; {did_you_mean(name, EPISODE_POOLS)}"
                         f"(episodes: {', '.join(EPISODE_POOLS)})")
    return name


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
    training_fraction: float = 0.4
    """Leading fraction of every recording kept for training (:func:`split_frame`): benchmark windows start
    after it, training windows end within it."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.training_fraction < 1.0:
            raise ValueError(f"training_fraction must be in [0, 1), got {self.training_fraction}")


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


def split_frame(n_frames: int, preset: EpisodePreset = BENCHMARK_EPISODES) -> int:
    """The first frame of a recording's benchmark segment: ``floor(training_fraction * n_frames)`` of its
    ``n_frames`` 30 Hz frames (frames before it are the training segment)."""
    if n_frames < 0:
        raise ValueError(f"n_frames must be >= 0, got {n_frames}")
    return math.floor(preset.training_fraction * n_frames)


def benchmark_starts(task: str, path_measured: np.ndarray, clean: np.ndarray,
                     preset: EpisodePreset = BENCHMARK_EPISODES) -> np.ndarray:
    """``(m,)`` the valid ``task`` starts (:func:`valid_starts`) in the benchmark segment (``>= split_frame``):
    those the benchmark's episodes are drawn from."""
    starts = valid_starts(task, path_measured, clean, preset)
    return starts[starts >= split_frame(len(clean), preset)]


def training_starts(task: str, path_measured: np.ndarray, clean: np.ndarray,
                    preset: EpisodePreset = BENCHMARK_EPISODES) -> np.ndarray:
    """``(m,)`` the valid ``task`` starts (:func:`valid_starts`) whose whole window lies in the training segment
    (``start + EPISODE_FRAMES <= split_frame``), from ``path_measured (N,)`` and ``clean (N,)``."""
    starts = valid_starts(task, path_measured, clean, preset)
    return starts[starts + EPISODE_FRAMES <= split_frame(len(clean), preset)]


def _generator(preset: EpisodePreset, fish_id: str, task: str) -> np.random.Generator:
    return np.random.default_rng([preset.seed, zlib.crc32(fish_id.encode()), TASKS.index(task)])


def episode_windows(fish_id: str, xy_m: np.ndarray, clean: np.ndarray,
                    preset: EpisodePreset = BENCHMARK_EPISODES) -> list[Window]:
    """The fish's fixed episodes of both tasks, from its 30 Hz path ``xy_m (N, 2)`` and ``clean (N,)``, drawn from
    :func:`benchmark_starts`."""
    xy_m, clean = np.asarray(xy_m, float), np.asarray(clean, bool)
    if xy_m.shape != (len(clean), 2):
        raise ValueError(f"xy_m must be ({len(clean)}, 2) like clean, got {xy_m.shape}")
    measured = np.isfinite(xy_m).all(axis=1)
    windows = []
    for task in TASKS:
        starts = benchmark_starts(task, measured, clean, preset)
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
