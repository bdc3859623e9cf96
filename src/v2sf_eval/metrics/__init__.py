"""The benchmark's metric library: pure functions on NumPy arrays.

Path metrics work in the episode-start body frame, in body lengths; curvature is the
dimensionless kappa*BL at the 20 contract stations; rates are in Hz and BL/s. See
``docs/metrics.md`` for every formula.

>>> import numpy as np
>>> from v2sf_eval.metrics import frechet_distance
>>> frechet_distance(np.zeros((3, 2)), np.ones((4, 2)))
1.4142135623730951
"""

from v2sf_eval.metrics import names
from v2sf_eval.metrics.curvature import wasserstein_curvature
from v2sf_eval.metrics.episode import (
    TASK1_COMPLETION,
    CompletionCriterion,
    EpisodeMetrics,
    PathProgress,
    Trajectory,
    aggregate,
    aggregate_over_fish,
    blowup_rate,
    completion,
    episode_metrics,
)
from v2sf_data.locomotion import dominant_frequency, swim_speed, tail_beat_frequency
from v2sf_eval.metrics.kinematics import heading_stability, phase_monotonicity
from v2sf_eval.metrics.paths import frechet_distance, to_start_frame

__all__ = [
    "TASK1_COMPLETION",
    "CompletionCriterion",
    "EpisodeMetrics",
    "PathProgress",
    "Trajectory",
    "aggregate",
    "aggregate_over_fish",
    "blowup_rate",
    "completion",
    "dominant_frequency",
    "episode_metrics",
    "frechet_distance",
    "heading_stability",
    "names",
    "phase_monotonicity",
    "swim_speed",
    "tail_beat_frequency",
    "to_start_frame",
    "wasserstein_curvature",
]
