"""Metric names, as the published benchmark spells them. Import these; never retype them.

Per-episode keys and aggregate keys share one vocabulary: an aggregate of a per-episode
metric keeps its name (it is the mean over episodes); rates are named ``*_rate``.
"""

from __future__ import annotations

from v2sf_data.contracts import N_STATIONS

COMPLETION_RATE = "completion_rate"
FRECHET_DIST_BL = "frechet_dist_bl"
WASSERSTEIN_CURVATURE = "wasserstein_curvature"
DOMINANT_FREQ_HZ = "dominant_freq_hz"
DOMINANT_FREQ_ERROR_HZ = "dominant_freq_error_hz"
TAILBEAT_FREQ_HZ = "tailbeat_freq_hz"
"""Not published: ``tail_beat_frequency``, the tail-beat frequency the turning rhythm cannot capture
(``TAILBEAT_FREQ_ERROR_HZ``: its absolute error, per episode)."""
TAILBEAT_FREQ_ERROR_HZ = "tailbeat_freq_error_hz"
SWIM_SPEED_BL_S = "swim_speed_bl_s"
SWIM_SPEED_ERROR = "swim_speed_error"
PHASE_MONOTONICITY = "phase_monotonicity"
HEADING_STABILITY = "heading_stability"
BLOWUP_RATE = "blowup_rate"

OF_MEAN_SUFFIX = "_of_mean"
"""Suffix of the error-of-the-mean form |mean(sim) - mean(real)|, for comparison with
the published numbers (which were computed that way)."""

# Per-episode bookkeeping keys (not published metrics).
COMPLETED = "completed"
BLOWUP = "blowup"
REAL_DOMINANT_FREQ_HZ = "real_dominant_freq_hz"
REAL_TAILBEAT_FREQ_HZ = "real_tailbeat_freq_hz"
REAL_SWIM_SPEED_BL_S = "real_swim_speed_bl_s"
N_EPISODES = "n_episodes"
N_FISH = "n_fish"


def wasserstein_station(index: int) -> str:
    """Name of the W1 distance at station ``index`` (0 = head), e.g. ``wasserstein_station_3``."""
    if not 0 <= index < N_STATIONS:
        raise ValueError(f"station index must be in 0..{N_STATIONS - 1}, got {index}")
    return f"wasserstein_station_{index}"


WASSERSTEIN_STATIONS: tuple[str, ...] = tuple(wasserstein_station(i) for i in range(N_STATIONS))

FIDELITY_METRICS: tuple[str, ...] = (
    FRECHET_DIST_BL,
    WASSERSTEIN_CURVATURE,
    *WASSERSTEIN_STATIONS,
    DOMINANT_FREQ_HZ,
    DOMINANT_FREQ_ERROR_HZ,
    TAILBEAT_FREQ_HZ,
    TAILBEAT_FREQ_ERROR_HZ,
    SWIM_SPEED_BL_S,
    SWIM_SPEED_ERROR,
    HEADING_STABILITY,
    PHASE_MONOTONICITY,
)
"""Per-episode metrics averaged over episodes (those without a blow-up) by ``aggregate``."""

HIGHER, LOWER = "higher", "lower"
BETTER: dict[str, str] = {
    COMPLETION_RATE: HIGHER,
    FRECHET_DIST_BL: LOWER,
    WASSERSTEIN_CURVATURE: LOWER,
    **{name: LOWER for name in WASSERSTEIN_STATIONS},
    DOMINANT_FREQ_ERROR_HZ: LOWER,
    TAILBEAT_FREQ_ERROR_HZ: LOWER,
    SWIM_SPEED_ERROR: LOWER,
    HEADING_STABILITY: HIGHER,
    PHASE_MONOTONICITY: HIGHER,
    BLOWUP_RATE: LOWER,
}
"""Which way is better for each aggregated metric that has a direction. The raw frequencies and
speed (``dominant_freq_hz``, ``tailbeat_freq_hz``, ``swim_speed_bl_s``) have none: their target is
the real fish's own value, which their ``*_error`` form measures."""
