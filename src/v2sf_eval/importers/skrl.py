"""skrl Gaussian models (``GaussianMixin``) as policy networks.

The model's mean must come from one ``nn.Sequential`` child applied to the observations
(the shape of skrl's documented models and of its ``gaussian_model`` instantiator with one
network container), with an optional ``tanh`` on its output; the import is checked
against ``model.act(...)``'s ``mean_actions``. A ``RunningStandardScaler`` used as the
agent's observation preprocessor becomes the normaliser
(``clip((x - mean) / (sqrt(var) + epsilon), -clip_threshold, clip_threshold)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from v2sf_eval.importers.sequential import ImportCheckError, Normalizer, checked, mlp_from_layers, probe_observations
from v2sf_eval.policy import MLPPolicy, PolicyError

INSTALL_HINT = 'pip install "video2swimfish[importers]" (or skrl)'


def _normalizer(preprocessor: Any | None) -> Normalizer | None:
    if preprocessor is None:
        return None
    for name in ("running_mean", "running_variance", "epsilon", "clip_threshold"):
        if not hasattr(preprocessor, name):
            raise PolicyError(f"the preprocessor {type(preprocessor).__name__} is not a skrl RunningStandardScaler")
    std = (torch.sqrt(preprocessor.running_variance.float()) + preprocessor.epsilon).double().cpu().numpy()
    return Normalizer(preprocessor.running_mean.float().double().cpu().numpy(), std, float(preprocessor.clip_threshold))


def from_skrl(model: Any, preprocessor: Any | None = None) -> MLPPolicy:
    """The deterministic (mean) policy of a trained skrl Gaussian ``model``, behind the agent's observation
    ``preprocessor`` (a ``RunningStandardScaler``, if one was used), as a checked ``MLPPolicy``."""
    try:
        from skrl.models.torch import GaussianMixin
    except ImportError:
        raise PolicyError(f"from_skrl needs skrl: {INSTALL_HINT}") from None
    if not isinstance(model, GaussianMixin):
        raise PolicyError(f"from_skrl takes a skrl GaussianMixin model, got {type(model).__name__}")
    containers = [child for child in model.children() if isinstance(child, nn.Sequential)]
    others = [child for child in model.children() if not isinstance(child, nn.Sequential)]
    if len(containers) != 1 or others:
        raise PolicyError(f"the skrl model's mean must be one nn.Sequential child; it has {len(containers)} "
                          f"and {len(others)} other module(s)")
    normalizer = _normalizer(preprocessor)
    layers = list(containers[0])

    def reference(observations: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            tensor = torch.as_tensor(observations, device=model.device)
            if preprocessor is not None:
                tensor = preprocessor(tensor)
            _, outputs = model.act({"observations": tensor}, role="policy")
            return outputs["mean_actions"].cpu().numpy()

    probe = probe_observations(layers[0].in_features if isinstance(layers[0], nn.Linear) else 1)
    failures = []
    for squash in ("none", "tanh"):  # the instantiator's output expression may be ACTIONS or tanh(ACTIONS)
        try:
            return checked(mlp_from_layers(layers, normalizer, squash), reference, "skrl model", probe)
        except ImportCheckError as exc:
            failures.append(exc)
    raise min(failures, key=lambda failure: failure.gap)  # the closer of the two readings says what is off
