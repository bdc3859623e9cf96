"""Stable-Baselines3 PPO and SAC models with ``MlpPolicy`` as policy networks.

PPO's deterministic action is ``action_net(policy_net(x))`` (the Gaussian mean); SAC's is
``tanh(mu(latent_pi(x)))``, in [-1, 1] as the environments' action spaces. A
``VecNormalize`` the model was trained behind becomes the network's normaliser
(``clip((x - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from v2sf_eval.importers.sequential import Normalizer, checked, mlp_from_layers
from v2sf_eval.policy import MLPPolicy, PolicyError

INSTALL_HINT = 'pip install "video2swimfish[importers]" (or stable-baselines3)'


def _normalizer(vec_normalize: Any | None) -> Normalizer | None:
    if vec_normalize is None or not getattr(vec_normalize, "norm_obs", False):
        return None
    rms = vec_normalize.obs_rms
    if isinstance(rms, dict):
        raise PolicyError("VecNormalize over a dict observation space; the environments' observations are flat boxes")
    return Normalizer(np.asarray(rms.mean, np.float64), np.sqrt(np.asarray(rms.var, np.float64) + vec_normalize.epsilon),
                      float(vec_normalize.clip_obs))


def from_sb3(model: Any, vec_normalize: Any | None = None) -> MLPPolicy:
    """The deterministic policy of a trained SB3 ``PPO`` or ``SAC`` ``MlpPolicy`` model (``model``), behind the
    ``VecNormalize`` it was trained with (``vec_normalize``, if any), as a checked ``MLPPolicy``."""
    try:
        from stable_baselines3 import PPO, SAC
        from stable_baselines3.common.torch_layers import FlattenExtractor
    except ImportError:
        raise PolicyError(f"from_sb3 needs Stable-Baselines3: {INSTALL_HINT}") from None
    policy = getattr(model, "policy", None)
    space = getattr(model, "action_space", None)
    if not isinstance(model, (PPO, SAC)):
        raise PolicyError(f"from_sb3 takes a stable_baselines3 PPO or SAC model, got {type(model).__name__}")
    if not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
        raise PolicyError("the model's action space is not [-1, 1]: train it on a V2SF environment")
    if isinstance(model, PPO):
        if not isinstance(policy.pi_features_extractor, FlattenExtractor) or getattr(policy, "use_sde", False):
            raise PolicyError("only PPO MlpPolicy (flat observations, no gSDE) is imported")
        layers, squash = [*policy.mlp_extractor.policy_net, policy.action_net], "none"
    else:
        actor = policy.actor
        if not isinstance(actor.features_extractor, FlattenExtractor) or actor.use_sde:
            raise PolicyError("only SAC MlpPolicy (flat observations, no gSDE) is imported")
        layers, squash = [*actor.latent_pi, actor.mu], "tanh"
    network = mlp_from_layers(layers, _normalizer(vec_normalize), squash)

    def reference(observations: np.ndarray) -> np.ndarray:
        if vec_normalize is not None:
            observations = vec_normalize.normalize_obs(observations)
        with torch.no_grad():
            tensor, _ = policy.obs_to_tensor(observations)
            return policy._predict(tensor.to(policy.device), deterministic=True).cpu().numpy()

    return checked(network, reference, f"SB3 {type(model).__name__}")
