"""The baselines' networks, declared once: the paper's [128, 64] ELU MLP, and its export.

Every learned baseline (PPO's actor, behaviour cloning, the inverse-dynamics model's
policy) acts through :func:`mean_network`, so a cloned policy can start PPO and any of
them becomes a policy file the same way (:func:`to_policy_network`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from torch import nn

from v2sf_eval.importers.sequential import Normalizer, mlp_from_layers
from v2sf_eval.policy import MLPPolicy

HIDDEN_LAYERS: tuple[int, ...] = (128, 64)
"""The paper's actor and critic hidden widths."""
ACTIVATION = nn.ELU
LOG_STD_INIT = -0.5
"""The paper's state-independent log standard deviation at the start of PPO."""
OBSERVATION_CLIP = 5.0
"""Normalised observations are clipped to +-this (skrl's ``RunningStandardScaler`` default)."""


def mlp(sizes: Sequence[int]) -> nn.Sequential:
    """Linear layers of ``sizes`` ([input, hidden..., output]) with ELU between them, none after the last."""
    layers: list[nn.Module] = []
    for index, (width_in, width_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(width_in, width_out))
        if index < len(sizes) - 2:
            layers.append(ACTIVATION())
    return nn.Sequential(*layers)


def mean_network(observation_size: int, action_size: int, hidden: Sequence[int] = HIDDEN_LAYERS) -> nn.Sequential:
    """The policy's mean: normalised observation ``(n, observation_size)`` -> action ``(n, action_size)``."""
    return mlp([observation_size, *hidden, action_size])


def to_policy_network(network: nn.Sequential, mean: np.ndarray, std: np.ndarray,
                      clip: float | None = OBSERVATION_CLIP) -> MLPPolicy:
    """An ``MLPPolicy`` (the policy file's architecture) acting as ``network`` on observations normalised by
    ``clip((x - mean) / std, -clip, clip)``; ``mean``, ``std``: (observation_size,)."""
    return mlp_from_layers(list(network), Normalizer(np.asarray(mean, float), np.asarray(std, float), clip))
