"""One episode's metrics and their aggregation over episodes and fish."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from v2sf_data.contracts import N_STATIONS
from v2sf_data import array_checks as _checks
from v2sf_eval.metrics import names as n
from v2sf_eval.metrics.curvature import wasserstein_curvature
from v2sf_data.locomotion import dominant_frequency, swim_speed, tail_beat_frequency
from v2sf_eval.metrics.kinematics import heading_stability, phase_monotonicity
from v2sf_eval.metrics.paths import frechet_distance, to_start_frame

EpisodeMetrics = dict[str, float]
"""Per-episode values keyed by the names in :mod:`v2sf_eval.metrics.names`."""


@dataclass(frozen=True)
class Trajectory:
    """One swim, simulated or real, sampled every ``dt`` seconds.

    Attributes
    ----------
    xy : (T, 2) float
        Centroid path in the tank frame (m); NaN rows for missing frames.
    heading : (T,) float
        Heading (rad, counter-clockwise from +x).
    curvature : (T, 20) float
        kappa*BL at the 20 stations, head first.
    dt : float
        Sampling interval (s); 1/30 at the benchmark's control rate.
    """

    xy: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, dtype=float)
        heading = np.asarray(self.heading, dtype=float)
        curvature = np.asarray(self.curvature, dtype=float)
        _checks.points("xy", xy, dims=2)
        _checks.series("heading", heading)
        if not (len(xy) == len(heading) == len(curvature)):
            raise ValueError(
                f"xy, heading and curvature must have one row per frame, "
                f"got {len(xy)}, {len(heading)} and {len(curvature)} rows"
            )
        if curvature.ndim != 2 or curvature.shape[1] != N_STATIONS:
            raise ValueError(f"curvature must have shape (T, {N_STATIONS}), got {curvature.shape}")
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "heading", heading)
        object.__setattr__(self, "curvature", curvature)
        object.__setattr__(self, "dt", _checks.positive("dt", self.dt))

    def path_in_start_frame(self, body_length: float) -> np.ndarray:
        """The path re-rooted at its first frame, in BL, shape (T, 2)."""
        return to_start_frame(self.xy, self.heading[0], body_length)


@dataclass(frozen=True)
class CompletionCriterion:
    """When a Task 1 episode counts as completed (lengths in BL)."""

    end_radius_bl: float = 0.5
    """The fish must be this close to the path end when its phase reaches it."""
    phase_tolerance_bl: float = 1e-6
    """Phase counts as at the end once within this of the path length (float round-off)."""


TASK1_COMPLETION = CompletionCriterion()


@dataclass(frozen=True)
class PathProgress:
    """Task 1 progress along the target path, one value per step (lengths in BL)."""

    phase_bl: np.ndarray
    """(T,) arc length of the nearest target-path point."""
    end_distance_bl: np.ndarray
    """(T,) distance from the fish to the target path's end."""
    path_length_bl: float
    """Total arc length of the target path."""


def completion(
    progress: PathProgress, blowup: bool = False, criterion: CompletionCriterion = TASK1_COMPLETION
) -> bool:
    """Whether a Task 1 episode completed: at some step the phase reached the path end
    while the fish was within ``criterion.end_radius_bl`` of it, and it never blew up.

    >>> progress = PathProgress(np.array([0.0, 2.0, 4.0]), np.array([4.0, 2.0, 0.3]), 4.0)
    >>> completion(progress), completion(progress, blowup=True)
    (True, False)
    """
    phase = _checks.series("progress.phase_bl", progress.phase_bl, min_length=1)
    distance = _checks.series("progress.end_distance_bl", progress.end_distance_bl, min_length=1)
    if phase.shape != distance.shape:
        raise ValueError(
            f"progress.phase_bl and progress.end_distance_bl must have the same shape, "
            f"got {phase.shape} and {distance.shape}"
        )
    path_length = _checks.positive("progress.path_length_bl", progress.path_length_bl)
    at_end = (phase >= path_length - criterion.phase_tolerance_bl) & (distance <= criterion.end_radius_bl)
    return bool(at_end.any()) and not blowup


def blowup_rate(blowups: Sequence[bool] | np.ndarray) -> float:
    """Fraction of episodes that ended in a blow-up.

    >>> blowup_rate([False, True, False, False])
    0.25
    """
    flags = np.asarray(blowups)
    if flags.ndim != 1 or flags.size == 0:
        raise ValueError(f"blowups must be a non-empty 1-D sequence of booleans, got shape {flags.shape}")
    if flags.dtype != bool:
        raise ValueError(f"blowups must hold booleans, got dtype {flags.dtype}")
    return float(flags.mean())


def episode_metrics(
    sim: Trajectory,
    real: Trajectory,
    body_length: float,
    *,
    progress: PathProgress | None = None,
    blowup: bool = False,
) -> EpisodeMetrics:
    """Every benchmark metric of one episode, keyed by its published name.

    Parameters
    ----------
    sim, real : Trajectory
        The simulated roll-out and the real fish's swim it is compared with.
    body_length : float
        The fish's body length (m).
    progress : PathProgress, optional
        Task 1 only: adds ``completed`` and ``phase_monotonicity``.
    blowup : bool
        Whether the roll-out ended in a blow-up (never a completion).

    Returns
    -------
    dict[str, float]
        ``frechet_dist_bl`` (both paths in their own start frame), ``wasserstein_curvature``
        and ``wasserstein_station_<i>``, ``dominant_freq_hz``, ``tailbeat_freq_hz`` and
        ``swim_speed_bl_s`` of the roll-out with the real values and the absolute errors
        ``dominant_freq_error_hz``, ``tailbeat_freq_error_hz`` (Hz) and ``swim_speed_error``
        (BL/s), ``heading_stability``, ``blowup`` (0/1) and, for Task 1, ``completed`` (0/1)
        and ``phase_monotonicity``.
    """
    body_length = _checks.positive("body_length", body_length)
    w1_mean, w1_stations = wasserstein_curvature(sim.curvature, real.curvature)
    freq_sim = dominant_frequency(sim.curvature, sim.dt)
    freq_real = dominant_frequency(real.curvature, real.dt)
    beat_sim = tail_beat_frequency(sim.curvature, sim.dt)
    beat_real = tail_beat_frequency(real.curvature, real.dt)
    speed_sim = swim_speed(sim.xy, sim.dt, body_length)
    speed_real = swim_speed(real.xy, real.dt, body_length)
    metrics: EpisodeMetrics = {
        n.FRECHET_DIST_BL: frechet_distance(sim.path_in_start_frame(body_length), real.path_in_start_frame(body_length)),
        n.WASSERSTEIN_CURVATURE: w1_mean,
        **{name: float(value) for name, value in zip(n.WASSERSTEIN_STATIONS, w1_stations)},
        n.DOMINANT_FREQ_HZ: freq_sim,
        n.REAL_DOMINANT_FREQ_HZ: freq_real,
        n.DOMINANT_FREQ_ERROR_HZ: abs(freq_sim - freq_real),
        n.TAILBEAT_FREQ_HZ: beat_sim,
        n.REAL_TAILBEAT_FREQ_HZ: beat_real,
        n.TAILBEAT_FREQ_ERROR_HZ: abs(beat_sim - beat_real),
        n.SWIM_SPEED_BL_S: speed_sim,
        n.REAL_SWIM_SPEED_BL_S: speed_real,
        n.SWIM_SPEED_ERROR: abs(speed_sim - speed_real),
        n.HEADING_STABILITY: heading_stability(sim.heading, sim.dt),
        n.BLOWUP: float(bool(blowup)),
    }
    if progress is not None:
        metrics[n.COMPLETED] = float(completion(progress, blowup))
        metrics[n.PHASE_MONOTONICITY] = phase_monotonicity(progress.phase_bl)
    return metrics


def aggregate(episodes: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Aggregate per-episode metrics over episodes.

    ``completion_rate`` (Task 1 episodes only) and ``blowup_rate`` count every
    episode; each fidelity metric is the mean over the episodes without a blow-up
    (NaN if there are none). Errors are means of per-episode absolute errors; the
    error of the means, |mean(sim) - mean(real)|, is added with the ``_of_mean``
    suffix for comparison with the published numbers.
    """
    if len(episodes) == 0:
        raise ValueError("episodes is empty; nothing to aggregate")
    for index, episode in enumerate(episodes):
        if n.BLOWUP not in episode:
            raise ValueError(f"episodes[{index}] has no {n.BLOWUP!r} key; build it with episode_metrics()")
    blowups = np.array([bool(episode[n.BLOWUP]) for episode in episodes])
    stable = [episode for episode, blew_up in zip(episodes, blowups) if not blew_up]
    result: dict[str, float] = {n.N_EPISODES: float(len(episodes)), n.BLOWUP_RATE: blowup_rate(blowups)}
    if any(n.COMPLETED in episode for episode in episodes):
        result[n.COMPLETION_RATE] = float(np.mean([episode.get(n.COMPLETED, 0.0) for episode in episodes]))
    for name in n.FIDELITY_METRICS:
        if any(name in episode for episode in episodes):
            result[name] = _mean([episode[name] for episode in stable if name in episode])
    for error, sim, real in (
        (n.DOMINANT_FREQ_ERROR_HZ, n.DOMINANT_FREQ_HZ, n.REAL_DOMINANT_FREQ_HZ),
        (n.TAILBEAT_FREQ_ERROR_HZ, n.TAILBEAT_FREQ_HZ, n.REAL_TAILBEAT_FREQ_HZ),
        (n.SWIM_SPEED_ERROR, n.SWIM_SPEED_BL_S, n.REAL_SWIM_SPEED_BL_S),
    ):
        pairs = [(episode[sim], episode[real]) for episode in stable if sim in episode and real in episode]
        sim_mean, real_mean = (_mean(column) for column in zip(*pairs)) if pairs else (math.nan, math.nan)
        result[error + n.OF_MEAN_SUFFIX] = abs(sim_mean - real_mean)
    return result


def aggregate_over_fish(episodes_per_fish: Mapping[str, Sequence[Mapping[str, float]]]) -> dict[str, float]:
    """Aggregate each fish's episodes, then average the per-fish values (each fish weighs the same).

    ``n_episodes`` is the total over fish; ``n_fish`` the number of fish.
    """
    if len(episodes_per_fish) == 0:
        raise ValueError("episodes_per_fish is empty; nothing to aggregate")
    per_fish = [aggregate(episodes) for episodes in episodes_per_fish.values()]
    keys = [key for key in per_fish[0] if key != n.N_EPISODES]
    result = {key: _mean([fish[key] for fish in per_fish if key in fish]) for key in keys}
    result[n.N_EPISODES] = float(sum(fish[n.N_EPISODES] for fish in per_fish))
    result[n.N_FISH] = float(len(per_fish))
    return result


def _mean(values: Sequence[float]) -> float:
    finite = [value for value in values if math.isfinite(value)]
    return float(np.mean(finite)) if finite else math.nan
