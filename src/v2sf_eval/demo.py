"""A demonstration of the metrics: analytic travelling-wave swimmers against a fish.

Three candidate swimmers (a faithful twin, a stiff and a frantic swimmer) are scored
against either an analytic reference fish over a few seeded episodes
(:func:`run_demo`), or against the truth of each fish of a folder of synthetic
recordings, with gaits fitted to that fish (:func:`run_demo_on_recordings`). The
faithful twin should score best on every fidelity metric. This is the README's main job
until the simulator and policies land.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from v2sf_data.contracts import CONTROL_DT_S, STATIONS, resample
from v2sf_data.recording import RECORDING_FILE, RecordingInfo
from v2sf_data.synth import Truth
from v2sf_eval.metrics import Trajectory, aggregate, aggregate_over_fish, episode_metrics


@dataclass(frozen=True)
class Gait:
    """A steady travelling-wave gait with a constant turning rate."""

    tail_beat_hz: float = 2.0
    """Tail-beat (body-wave) frequency (Hz)."""
    wavelength_bl: float = 1.0
    """Body-wave length (BL)."""
    tail_amplitude: float = 1.5
    """Peak kappa*BL of the wave at the tail; the envelope rises from 20% at the head."""
    speed_bl_s: float = 0.8
    """Forward speed (BL/s)."""
    turn_rate_rad_s: float = 0.3
    """Constant turning rate (rad/s); bends the body by turn_rate / speed in kappa*BL."""
    curvature_noise: float = 0.05
    """Standard deviation of white measurement noise on kappa*BL."""


REFERENCE_FISH = Gait()
EPISODE_S = 5.0
"""Length of one demo episode (s), as the benchmark's windows."""


def candidates(fish: Gait) -> dict[str, Gait]:
    """The three swimmers compared with ``fish``."""
    return {
        "faithful_twin": replace(fish, tail_beat_hz=fish.tail_beat_hz * 1.025, speed_bl_s=fish.speed_bl_s * 0.975),
        "stiff_swimmer": replace(fish, tail_beat_hz=fish.tail_beat_hz * 0.6, tail_amplitude=fish.tail_amplitude * 0.4,
                                 speed_bl_s=fish.speed_bl_s * 0.5),
        "frantic_swimmer": replace(fish, tail_beat_hz=fish.tail_beat_hz * 2.0, tail_amplitude=fish.tail_amplitude * 1.6,
                                   speed_bl_s=fish.speed_bl_s * 1.6, turn_rate_rad_s=0.0),
    }


def travelling_wave_swim(
    gait: Gait,
    body_length: float,
    rng: np.random.Generator,
    *,
    duration_s: float = EPISODE_S,
    dt: float = CONTROL_DT_S,
) -> Trajectory:
    """Sample one swim of ``gait`` for ``duration_s`` seconds at step ``dt``, random start pose and phase."""
    t = np.arange(int(round(duration_s / dt))) * dt
    phase0 = rng.uniform(0, 2 * np.pi)
    envelope = gait.tail_amplitude * (0.2 + 0.8 * STATIONS**2)
    wave = np.sin(2 * np.pi * (gait.tail_beat_hz * t[:, None] - STATIONS / gait.wavelength_bl) + phase0)
    turning_bend = -gait.turn_rate_rad_s / gait.speed_bl_s  # the body lies along its path, read snout to tail
    curvature = envelope * wave + turning_bend + gait.curvature_noise * rng.standard_normal(wave.shape)

    heading = rng.uniform(-np.pi, np.pi) + gait.turn_rate_rad_s * t
    heading += 0.05 * np.sin(2 * np.pi * gait.tail_beat_hz * t + phase0)  # head yaw with each beat
    velocity = gait.speed_bl_s * body_length * np.column_stack([np.cos(heading), np.sin(heading)])
    xy = rng.uniform([0.2, 0.1], [0.5, 0.2]) + np.cumsum(velocity * dt, axis=0) - velocity[0] * dt
    return Trajectory(xy=xy, heading=heading, curvature=curvature, dt=dt)


def run_demo(n_episodes: int = 5, body_length: float = 0.12, seed: int = 0) -> dict[str, dict[str, float]]:
    """Aggregate metrics of each candidate against the analytic reference fish, keyed by candidate name."""
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    results = {}
    for index, (name, gait) in enumerate(candidates(REFERENCE_FISH).items()):
        rng = np.random.default_rng([seed, index])
        episodes = [
            episode_metrics(
                travelling_wave_swim(gait, body_length, rng),
                travelling_wave_swim(REFERENCE_FISH, body_length, rng),
                body_length,
            )
            for _ in range(n_episodes)
        ]
        results[name] = aggregate(episodes)
    return results


def truth_swim(truth: Truth) -> Trajectory:
    """The fish's first ``EPISODE_S`` seconds from its truth, resampled to the 30 Hz control rate."""
    columns = np.column_stack([truth.centroid_m[:, :2], truth.heading_rad, truth.kappa_bl])
    t, resampled = resample(truth.t_s, columns)
    if t[-1] - t[0] < EPISODE_S - 1e-9:
        raise ValueError(f"recording is {truth.t_s[-1]:.2f} s long; the demo needs at least {EPISODE_S:g} s")
    window = slice(0, int(round(EPISODE_S / CONTROL_DT_S)))
    return Trajectory(xy=resampled[window, :2], heading=resampled[window, 2], curvature=resampled[window, 3:], dt=CONTROL_DT_S)


def fitted_gait(truth: Truth) -> Gait:
    """The travelling-wave gait closest to a fish's first ``EPISODE_S`` seconds: its median
    tail-beat frequency and speed, its net turning rate and its tail amplitude."""
    window = truth.t_s <= truth.t_s[0] + EPISODE_S
    heading = truth.heading_rad[window]
    return Gait(
        tail_beat_hz=float(np.median(truth.tail_beat_hz[window])),
        tail_amplitude=float(np.percentile(np.abs(truth.kappa_bl[window, -1]), 95)),
        speed_bl_s=float(np.median(truth.speed_m_s[window]) / truth.body_length_m),
        turn_rate_rad_s=float((heading[-1] - heading[0]) / (truth.t_s[window][-1] - truth.t_s[0])),
        curvature_noise=0.0,
    )


def run_demo_on_recordings(root: str | Path, seed: int = 0) -> dict[str, dict[str, float]]:
    """Each candidate, fitted to every synthetic fish under ``root``, scored against that fish's truth.

    Returns, per candidate, the metrics aggregated over fish (each fish weighs the same).
    """
    folders = sorted(path.parent for path in Path(root).glob(f"*/*/{RECORDING_FILE}"))
    if not folders:
        raise ValueError(f"{root}: no recordings (<species>/<fish_id>/{RECORDING_FILE}); make some with 'v2sf-data synth --mini {root}'")
    per_candidate: dict[str, dict[str, list]] = {}
    for index, folder in enumerate(folders):
        info = RecordingInfo.load(folder)
        if info.truth is None:
            raise ValueError(f"{folder}: a real recording has no truth; the demo needs synthetic recordings")
        truth = Truth.load(folder / info.truth)
        real = truth_swim(truth)
        rng = np.random.default_rng([seed, index])
        for name, gait in candidates(fitted_gait(truth)).items():
            sim = travelling_wave_swim(gait, truth.body_length_m, rng)
            per_candidate.setdefault(name, {}).setdefault(info.fish_id, []).append(
                episode_metrics(sim, real, truth.body_length_m))
    return {name: aggregate_over_fish(per_fish) for name, per_fish in per_candidate.items()}
