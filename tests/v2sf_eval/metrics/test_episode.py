"""Per-episode metrics, completion, blow-ups and aggregation."""

import math

import numpy as np
import pytest

from v2sf_data.contracts import CONTROL_DT_S, N_STATIONS
from v2sf_eval.demo import REFERENCE_FISH, Gait, travelling_wave_swim
from v2sf_eval.metrics import (
    PathProgress,
    Trajectory,
    aggregate,
    aggregate_over_fish,
    blowup_rate,
    completion,
    episode_metrics,
    names,
)

BODY_LENGTH = 0.1
COMMON_KEYS = {
    "frechet_dist_bl",
    "wasserstein_curvature",
    *(f"wasserstein_station_{i}" for i in range(20)),
    "dominant_freq_hz",
    "real_dominant_freq_hz",
    "dominant_freq_error_hz",
    "tailbeat_freq_hz",
    "real_tailbeat_freq_hz",
    "tailbeat_freq_error_hz",
    "swim_speed_bl_s",
    "real_swim_speed_bl_s",
    "swim_speed_error",
    "heading_stability",
    "blowup",
}


def swim(gait: Gait = REFERENCE_FISH, seed: int = 0) -> Trajectory:
    return travelling_wave_swim(gait, BODY_LENGTH, np.random.default_rng(seed))


def test_published_names_are_pinned():
    assert names.WASSERSTEIN_STATIONS[0] == "wasserstein_station_0"
    assert names.WASSERSTEIN_STATIONS[-1] == "wasserstein_station_19"
    published = {
        names.COMPLETION_RATE: "completion_rate",
        names.FRECHET_DIST_BL: "frechet_dist_bl",
        names.WASSERSTEIN_CURVATURE: "wasserstein_curvature",
        names.DOMINANT_FREQ_HZ: "dominant_freq_hz",
        names.DOMINANT_FREQ_ERROR_HZ: "dominant_freq_error_hz",
        names.SWIM_SPEED_BL_S: "swim_speed_bl_s",
        names.SWIM_SPEED_ERROR: "swim_speed_error",
        names.PHASE_MONOTONICITY: "phase_monotonicity",
        names.HEADING_STABILITY: "heading_stability",
        names.BLOWUP_RATE: "blowup_rate",
    }
    assert published == {value: value for value in published.values()}
    assert (names.TAILBEAT_FREQ_HZ, names.TAILBEAT_FREQ_ERROR_HZ, names.REAL_TAILBEAT_FREQ_HZ) == (
        "tailbeat_freq_hz", "tailbeat_freq_error_hz", "real_tailbeat_freq_hz")
    with pytest.raises(ValueError, match="station index must be in 0..19"):
        names.wasserstein_station(20)


def test_episode_against_itself_is_perfect():
    fish = swim()
    metrics = episode_metrics(fish, fish, BODY_LENGTH)
    assert set(metrics) == COMMON_KEYS
    for key in ("frechet_dist_bl", "wasserstein_curvature", "dominant_freq_error_hz", "tailbeat_freq_error_hz",
                "swim_speed_error", "blowup"):
        assert metrics[key] == 0.0
    assert metrics["dominant_freq_hz"] == pytest.approx(REFERENCE_FISH.tail_beat_hz, abs=0.05)
    assert metrics["tailbeat_freq_hz"] == pytest.approx(REFERENCE_FISH.tail_beat_hz, abs=0.05)
    assert metrics["swim_speed_bl_s"] == pytest.approx(REFERENCE_FISH.speed_bl_s, rel=0.01)


def test_frechet_uses_each_path_in_its_own_start_frame():
    # The same swim filmed from another start pose scores a perfect path match.
    fish = swim()
    angle, shift = 2.0, np.array([0.2, -0.05])
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    moved = Trajectory(fish.xy @ rotation.T + shift, fish.heading + angle, fish.curvature, fish.dt)
    assert episode_metrics(moved, fish, BODY_LENGTH)["frechet_dist_bl"] == pytest.approx(0.0, abs=1e-9)


def test_errors_are_absolute_and_in_published_units():
    slow = Gait(tail_beat_hz=1.0, speed_bl_s=0.5)
    metrics = episode_metrics(swim(slow, 1), swim(REFERENCE_FISH, 2), BODY_LENGTH)
    assert metrics["dominant_freq_error_hz"] == pytest.approx(1.0, abs=0.05)
    assert metrics["swim_speed_error"] == pytest.approx(0.3, abs=0.01)
    assert metrics["frechet_dist_bl"] > 0.5


def test_task1_progress_adds_completion_and_monotonicity():
    fish = swim()
    progress = PathProgress(np.linspace(0, 4, 150), np.linspace(4, 0.1, 150), 4.0)
    metrics = episode_metrics(fish, fish, BODY_LENGTH, progress=progress)
    assert metrics["completed"] == 1.0
    assert metrics["phase_monotonicity"] == 1.0
    assert episode_metrics(fish, fish, BODY_LENGTH, progress=progress, blowup=True)["completed"] == 0.0


@pytest.mark.parametrize(
    ("phase_end", "distance_end", "expected"),
    [(4.0, 0.5, True), (4.0, 0.51, False), (3.9, 0.1, False), (4.0 - 1e-9, 0.0, True)],
)
def test_completion_needs_phase_at_end_and_fish_near_it(phase_end, distance_end, expected):
    progress = PathProgress(np.array([0.0, 2.0, phase_end]), np.array([4.0, 2.0, distance_end]), 4.0)
    assert completion(progress) is expected


def test_completion_bad_input():
    with pytest.raises(ValueError, match="must have the same shape"):
        completion(PathProgress(np.zeros(3), np.zeros(4), 1.0))
    with pytest.raises(ValueError, match="progress.path_length_bl must be a finite number > 0"):
        completion(PathProgress(np.zeros(3), np.zeros(3), 0.0))


def test_blowup_rate():
    assert blowup_rate(np.array([True, False, False, False])) == 0.25
    with pytest.raises(ValueError, match="non-empty"):
        blowup_rate([])
    with pytest.raises(ValueError, match="booleans"):
        blowup_rate([0.0, 1.0])


def fake_episode(**values: float) -> dict[str, float]:
    return {"blowup": 0.0, **values}


def test_aggregate_means_and_error_of_mean():
    episodes = [
        fake_episode(dominant_freq_hz=2.0, real_dominant_freq_hz=1.0, dominant_freq_error_hz=1.0,
                     swim_speed_bl_s=1.0, real_swim_speed_bl_s=0.5, swim_speed_error=0.5, completed=1.0),
        fake_episode(dominant_freq_hz=1.0, real_dominant_freq_hz=2.0, dominant_freq_error_hz=1.0,
                     swim_speed_bl_s=0.5, real_swim_speed_bl_s=1.0, swim_speed_error=0.5, completed=0.0),
    ]
    result = aggregate(episodes)
    assert result["dominant_freq_error_hz"] == 1.0
    assert result["dominant_freq_error_hz_of_mean"] == 0.0  # errors cancel in the mean: why it misleads
    assert result["swim_speed_error"] == 0.5
    assert result["swim_speed_error_of_mean"] == 0.0
    assert result["completion_rate"] == 0.5
    assert result["blowup_rate"] == 0.0
    assert result["n_episodes"] == 2.0


def test_blown_up_episodes_count_as_failures_not_as_fidelity():
    episodes = [
        fake_episode(frechet_dist_bl=1.0, completed=1.0),
        {"blowup": 1.0, "frechet_dist_bl": 100.0, "completed": 0.0},
    ]
    result = aggregate(episodes)
    assert result["frechet_dist_bl"] == 1.0
    assert result["blowup_rate"] == 0.5
    assert result["completion_rate"] == 0.5
    assert math.isnan(aggregate(episodes[1:])["frechet_dist_bl"])


def test_task2_aggregate_has_no_completion_rate():
    fish = swim()
    result = aggregate([episode_metrics(fish, swim(seed=s), BODY_LENGTH) for s in (1, 2)])
    assert "completion_rate" not in result
    assert set(names.FIDELITY_METRICS) - set(result) == {"phase_monotonicity"}


def test_aggregate_over_fish_weighs_each_fish_equally():
    per_fish = {
        "catfish_001": [fake_episode(frechet_dist_bl=1.0)] * 3,
        "bluegill_001": [fake_episode(frechet_dist_bl=3.0)],
    }
    result = aggregate_over_fish(per_fish)
    assert result["frechet_dist_bl"] == 2.0
    assert result["n_episodes"] == 4.0
    assert result["n_fish"] == 2.0


def test_aggregate_bad_input():
    with pytest.raises(ValueError, match="episodes is empty"):
        aggregate([])
    with pytest.raises(ValueError, match=r"episodes\[0\] has no 'blowup' key"):
        aggregate([{"frechet_dist_bl": 1.0}])
    with pytest.raises(ValueError, match="episodes_per_fish is empty"):
        aggregate_over_fish({})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"xy": np.zeros((5, 2)), "heading": np.zeros(4), "curvature": np.zeros((5, N_STATIONS))}, "one row per frame"),
        ({"xy": np.zeros((5, 2)), "heading": np.zeros(5), "curvature": np.zeros((5, 3))}, r"curvature must have shape \(T, 20\)"),
        ({"xy": np.zeros((5, 3)), "heading": np.zeros(5), "curvature": np.zeros((5, N_STATIONS))}, "xy must have 2 columns"),
    ],
)
def test_trajectory_checks_its_arrays(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Trajectory(dt=CONTROL_DT_S, **kwargs)
