"""Benchmark episodes: start rules against a brute-force check, the training/benchmark split, seeding, and fish
selection."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import EPISODE_FRAMES, FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING
from v2sf_data.episodes import (EPISODE_POOLS, EpisodePreset, FishEpisodes, benchmark_starts, check_episode_pool,
                                episode_windows, select_benchmark_fish, split_frame, training_starts, valid_starts)


def brute_force(task, measured, clean, min_clean):
    starts = []
    for start in range(len(clean) - EPISODE_FRAMES + 1):
        span = slice(start, start + EPISODE_FRAMES)
        ok = clean[span].all() if task == FREE_SWIMMING else measured[span].all() and clean[span].mean() >= min_clean
        starts += [start] if ok else []
    return starts


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 260).flatmap(lambda n: st.tuples(st.just(n), st.floats(0, 1), st.floats(0, 0.2), st.integers(0, 99))))
def test_valid_starts_match_a_brute_force_check(case):
    n, clean_rate, gap_rate, seed = case
    rng = np.random.default_rng(seed)
    clean = rng.random(n) < clean_rate
    measured = clean | (rng.random(n) > gap_rate)
    for task in TASKS:
        assert valid_starts(task, measured, clean).tolist() == brute_force(task, measured, clean, 0.6)


def test_episodes_are_seeded_by_fish_and_task():
    rng = np.random.default_rng(0)
    clean = rng.random(900) < 0.995
    xy = np.zeros((900, 2))
    first = episode_windows("catfish_001", xy, clean)
    assert first == episode_windows("catfish_001", xy, clean)
    assert [w.start_frame for w in first] != [w.start_frame for w in episode_windows("catfish_002", xy, clean)]
    assert [w.start_frame for w in first] != [w.start_frame for w in episode_windows("catfish_001", xy, clean, EpisodePreset(seed=1))]
    for task in TASKS:
        mine = [w for w in first if w.task == task]
        assert [w.episode for w in mine] == list(range(20))
        starts = [w.start_frame for w in mine]
        assert starts == sorted(set(starts))


@settings(max_examples=60)
@given(st.integers(0, 700), st.floats(0, 0.9), st.sampled_from([0.0, 0.003, 0.02, 0.3]), st.floats(0, 0.1),
       st.integers(0, 99))
def test_training_windows_keep_to_the_training_segment_and_miss_every_benchmark_window(n, fraction, unclean_rate,
                                                                                      gap_rate, seed):
    rng = np.random.default_rng(seed)
    clean = rng.random(n) >= unclean_rate
    measured = clean | (rng.random(n) > gap_rate)
    xy = np.where(measured[:, None], 0.0, np.nan) * np.ones((n, 2))
    preset = EpisodePreset(training_fraction=fraction)
    split = split_frame(n, preset)
    assert split == int(np.floor(fraction * n))
    windows = episode_windows("trout_007", xy, clean, preset)
    for task in TASKS:
        rule = brute_force(task, measured, clean, preset.min_clean_fraction)
        training = training_starts(task, measured, clean, preset).tolist()
        assert training == [start for start in rule if start + EPISODE_FRAMES <= split]  # the task's rule, all of it
        assert benchmark_starts(task, measured, clean, preset).tolist() == [start for start in rule if start >= split]
        for window in (w for w in windows if w.task == task):
            assert window.start_frame >= split and window.start_frame in rule
        for start in training:  # no frame in common with any benchmark window of either task
            assert all(start + EPISODE_FRAMES <= w.start_frame or start >= w.end_frame for w in windows)


def test_a_twenty_second_recording_splits_at_eight_seconds():
    every = np.ones(600, bool)
    assert split_frame(600) == 240 and split_frame(0) == 0 and split_frame(599) == 239
    windows = episode_windows("catfish_001", np.zeros((600, 2)), every)
    assert len(windows) == 40 and min(w.start_frame for w in windows) >= 240
    for task in TASKS:
        assert training_starts(task, every, every).tolist() == list(range(91))
    assert training_starts(FREE_SWIMMING, every, every, EpisodePreset(training_fraction=0.0)).tolist() == []
    assert len(episode_windows("catfish_001", np.zeros((600, 2)), every, EpisodePreset(training_fraction=0.0))) == 40


def test_few_valid_starts_give_fewer_episodes_and_none_give_none():
    clean = np.ones(253, bool)  # split at frame 101: benchmark starts 101, 102, 103
    windows = episode_windows("bluegill_001", np.zeros((len(clean), 2)), clean)
    assert [w.start_frame for w in windows if w.task == FREE_SWIMMING] == [101, 102, 103]
    assert episode_windows("bluegill_001", np.zeros((10, 2)), np.ones(10, bool)) == []
    gappy = np.zeros((len(clean), 2))
    gappy[150] = np.nan  # a path gap rules out Task 1 windows across it, clean or not
    assert [w.start_frame for w in episode_windows("bluegill_001", gappy, clean) if w.task == TRAJECTORY_FOLLOWING] == []


def test_selection_takes_most_clean_frames_per_species_among_fish_with_episodes():
    fish = [FishEpisodes("bluegill_001", "bluegill", 500, {TRAJECTORY_FOLLOWING: 20, FREE_SWIMMING: 0}),
            FishEpisodes("bluegill_002", "bluegill", 400, {TRAJECTORY_FOLLOWING: 20, FREE_SWIMMING: 5}),
            FishEpisodes("bluegill_003", "bluegill", 450, {TRAJECTORY_FOLLOWING: 20, FREE_SWIMMING: 5}),
            FishEpisodes("catfish_001", "catfish", 100, {TRAJECTORY_FOLLOWING: 0, FREE_SWIMMING: 0}),
            FishEpisodes("catfish_002", "catfish", 90, {TRAJECTORY_FOLLOWING: 3, FREE_SWIMMING: 1})]
    chosen = select_benchmark_fish(fish)
    assert chosen[TRAJECTORY_FOLLOWING] == {"bluegill_001", "bluegill_003", "catfish_002"}
    assert chosen[FREE_SWIMMING] == {"bluegill_003", "catfish_002"}


def test_bad_inputs():
    with pytest.raises(ValueError, match="unknown task"):
        valid_starts("swimming", np.ones(200, bool), np.ones(200, bool))
    with pytest.raises(ValueError, match=r"xy_m must be \(5, 2\)"):
        episode_windows("bluegill_001", np.zeros((4, 2)), np.ones(5, bool))
    with pytest.raises(ValueError, match=r"training_fraction must be in \[0, 1\), got 1.0"):
        EpisodePreset(training_fraction=1.0)
    assert [check_episode_pool(name) for name in EPISODE_POOLS] == list(EPISODE_POOLS)
    with pytest.raises(ValueError, match="unknown episodes 'train'; did you mean 'training'"):
        check_episode_pool("train")
