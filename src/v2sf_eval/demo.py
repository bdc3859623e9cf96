"""A self-contained demonstration of the metrics on analytic travelling-wave swimmers.

A reference "real" fish and three candidate swimmers are generated from travelling-wave
gaits; each candidate is scored against the fish over a few seeded episodes. The
faithful twin should score best on every fidelity metric, the stiff and frantic
swimmers worse. Used by ``v2sf-eval demo`` until the synthetic tank data set lands.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from v2sf_data.contracts import CONTROL_DT_S, STATIONS
from v2sf_eval.metrics import Trajectory, aggregate, episode_metrics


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
CANDIDATES: Mapping[str, Gait] = {
    "faithful_twin": replace(REFERENCE_FISH, tail_beat_hz=2.05, speed_bl_s=0.78),
    "stiff_swimmer": replace(REFERENCE_FISH, tail_beat_hz=1.2, tail_amplitude=0.6, speed_bl_s=0.4),
    "frantic_swimmer": replace(REFERENCE_FISH, tail_beat_hz=4.0, tail_amplitude=2.5, speed_bl_s=1.3, turn_rate_rad_s=0.0),
}


def travelling_wave_swim(
    gait: Gait,
    body_length: float,
    rng: np.random.Generator,
    *,
    duration_s: float = 5.0,
    dt: float = CONTROL_DT_S,
) -> Trajectory:
    """Sample one swim of ``gait`` for ``duration_s`` seconds at step ``dt``, random start pose and phase."""
    t = np.arange(int(round(duration_s / dt))) * dt
    phase0 = rng.uniform(0, 2 * np.pi)
    envelope = gait.tail_amplitude * (0.2 + 0.8 * STATIONS**2)
    wave = np.sin(2 * np.pi * (gait.tail_beat_hz * t[:, None] - STATIONS / gait.wavelength_bl) + phase0)
    turning_bend = gait.turn_rate_rad_s / gait.speed_bl_s
    curvature = envelope * wave + turning_bend + gait.curvature_noise * rng.standard_normal(wave.shape)

    heading = rng.uniform(-np.pi, np.pi) + gait.turn_rate_rad_s * t
    heading += 0.05 * np.sin(2 * np.pi * gait.tail_beat_hz * t + phase0)  # head yaw with each beat
    velocity = gait.speed_bl_s * body_length * np.column_stack([np.cos(heading), np.sin(heading)])
    xy = rng.uniform([0.2, 0.1], [0.5, 0.2]) + np.cumsum(velocity * dt, axis=0) - velocity[0] * dt
    return Trajectory(xy=xy, heading=heading, curvature=curvature, dt=dt)


def run_demo(n_episodes: int = 5, body_length: float = 0.12, seed: int = 0) -> dict[str, dict[str, float]]:
    """Aggregate metrics of each candidate against the reference fish, keyed by candidate name."""
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    results = {}
    for index, (name, gait) in enumerate(CANDIDATES.items()):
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
