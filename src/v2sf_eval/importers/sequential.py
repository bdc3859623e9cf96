"""The common core of the importers: Linear + activation layers onto an ``MLPPolicy``, checked.

:func:`mlp_from_layers` copies the weights; :func:`checked` compares the copy with the
source model's deterministic action on probe observations and refuses any difference.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from v2sf_eval.policy import ACTIVATIONS, MLPPolicy, PolicyError

PROBE_OBSERVATIONS = 1000
"""Observations each import is checked on."""
PROBE_SCALE = 3.0
"""Standard deviation of the probe observations (the environments' observations are O(1))."""
ACTION_TOLERANCE = 1e-5
"""Largest difference allowed between the copy's and the source's executed actions (in [-1, 1]). Not 1e-6: a
library normalising in float32 (skrl) and the copy in float64 differ by ~1e-7 in each input, which a trained
network's gain can carry past 1e-6; a copy that computes something else is off by orders of magnitude more."""


class ImportCheckError(PolicyError):
    """The imported copy does not act as the source model does (by up to ``gap``)."""

    def __init__(self, message: str, gap: float = float("inf")) -> None:
        super().__init__(message)
        self.gap = gap


@dataclass(frozen=True)
class Normalizer:
    """An observation normaliser ``clip((x - mean) / std, -clip, clip)``; ``mean``, ``std``: (observation,)."""

    mean: np.ndarray
    std: np.ndarray
    clip: float | None = None


def activation_name(module: nn.Module) -> str:
    """The :data:`~v2sf_eval.policy.ACTIVATIONS` key of an activation module with its torch defaults."""
    for name, kind in ACTIVATIONS.items():
        if type(module) is kind and repr(module) == repr(kind()):
            return name
    raise PolicyError(f"activation {module!r} is not one of {', '.join(sorted(ACTIVATIONS))} with torch's defaults")


def mlp_from_layers(layers: Sequence[nn.Module], normalizer: Normalizer | None = None,
                    squash: str = "none") -> MLPPolicy:
    """An ``MLPPolicy`` holding copies of ``layers`` (Linear, activation, Linear, ..., Linear; one activation
    kind throughout), after an optional ``normalizer`` and before an optional ``squash`` (``"tanh"``)."""
    layers = [layer for layer in layers if not isinstance(layer, (nn.Identity, nn.Flatten))]
    linears, activations = layers[0::2], layers[1::2]
    if not linears or not all(isinstance(layer, nn.Linear) for layer in linears) or len(linears) != len(activations) + 1:
        raise PolicyError("the network must be Linear layers with one activation between each two "
                          f"(got {', '.join(type(layer).__name__ for layer in layers)})")
    names = {activation_name(activation) for activation in activations}
    if len(names) > 1:
        raise PolicyError(f"the hidden layers mix activations ({', '.join(sorted(names))}); an MLPPolicy has one kind")
    sizes = [linears[0].in_features] + [layer.out_features for layer in linears]
    if any(a.out_features != b.in_features for a, b in zip(linears[:-1], linears[1:])):
        raise PolicyError(f"consecutive Linear layers do not fit together: {[(l.in_features, l.out_features) for l in linears]}")
    network = MLPPolicy(sizes, activation=names.pop() if names else "elu", normalize=normalizer is not None,
                        clip=None if normalizer is None else normalizer.clip, squash=squash)
    with torch.no_grad():
        for index, linear in enumerate(linears):
            target = network.mean[2 * index]
            target.weight.copy_(linear.weight.detach().float())
            target.bias.copy_(linear.bias.detach().float() if linear.bias is not None else torch.zeros_like(target.bias))
        if normalizer is not None:
            for buffer, value in ((network.observation_mean, normalizer.mean), (network.observation_std, normalizer.std)):
                value = np.asarray(value, dtype=np.float64).reshape(-1)
                if value.shape != buffer.shape:
                    raise PolicyError(f"the normaliser has {value.shape[0]} entries, the network takes {buffer.shape[0]}")
                buffer.copy_(torch.from_numpy(value))
    return network.eval()


def probe_observations(size: int, n: int = PROBE_OBSERVATIONS, seed: int = 0) -> np.ndarray:
    """(n, size) float32 observations to check an import on."""
    return (np.random.default_rng(seed).standard_normal((n, size)) * PROBE_SCALE).astype(np.float32)


def checked(network: MLPPolicy, reference: Callable[[np.ndarray], np.ndarray], what: str,
            observations: np.ndarray | None = None) -> MLPPolicy:
    """``network`` if its actions, clipped to [-1, 1] as the environments clip them, match ``reference``'s
    (observations (n, obs) float32 -> actions (n, action)) within :data:`ACTION_TOLERANCE`; else
    :class:`ImportCheckError`."""
    if observations is None:
        observations = probe_observations(network.config["sizes"][0])
    with torch.no_grad():
        ours = network(torch.as_tensor(observations)).numpy()
    theirs = np.asarray(reference(observations), dtype=np.float64).reshape(ours.shape)
    gap = float(np.abs(np.clip(ours, -1, 1) - np.clip(theirs, -1, 1)).max())
    if not gap <= ACTION_TOLERANCE:
        raise ImportCheckError(f"{what}: the imported copy's actions differ from the model's by up to {gap:.3g} "
                               f"(tolerance {ACTION_TOLERANCE:g}); its forward pass does more than Linear layers, "
                               "one activation kind, an optional tanh and an observation normaliser", gap)
    return network


def from_sequential(module: nn.Sequential, normalizer: Normalizer | None = None, squash: str = "none") -> MLPPolicy:
    """A plain ``torch.nn.Sequential`` of Linear layers and activations (its output is the deterministic action),
    with an optional observation ``normalizer`` applied before it and ``squash`` (``"tanh"``) after it."""
    if not isinstance(module, nn.Sequential):
        raise PolicyError(f"from_sequential takes a torch.nn.Sequential, got {type(module).__name__}")
    network = mlp_from_layers(list(module), normalizer, squash)

    def reference(observations: np.ndarray) -> np.ndarray:
        x = observations.astype(np.float64)
        if normalizer is not None:
            x = (x - normalizer.mean) / normalizer.std
            x = x if normalizer.clip is None else np.clip(x, -normalizer.clip, normalizer.clip)
        with torch.no_grad():
            out = module(torch.as_tensor(x, dtype=torch.float32))
        return (torch.tanh(out) if squash == "tanh" else out).numpy()

    return checked(network, reference, "torch.nn.Sequential")
