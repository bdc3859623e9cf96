"""Policy files from models trained with common RL libraries (``docs/submitting.md``).

Each importer maps a trained model's deterministic action path (observation normaliser,
Linear layers, activations, output squash) onto an :class:`~v2sf_eval.policy.MLPPolicy`
and then checks the copy against the library's own deterministic action on
:data:`~v2sf_eval.importers.sequential.PROBE_OBSERVATIONS` observations: a model whose
forward pass does something the copy cannot represent is refused, never approximated.

- :func:`from_sequential`: a plain ``torch.nn.Sequential`` of Linear layers and activations.
- :func:`from_sb3`: Stable-Baselines3 PPO or SAC with ``MlpPolicy`` (and its ``VecNormalize``).
- :func:`from_skrl`: a skrl Gaussian model whose mean is one ``nn.Sequential`` (and its
  ``RunningStandardScaler``).

The libraries are optional (``pip install "video2swimfish[importers]"``); each importer
needs only the library whose model it is given.
"""

from v2sf_eval.importers.sb3 import from_sb3
from v2sf_eval.importers.sequential import ImportCheckError, Normalizer, from_sequential
from v2sf_eval.importers.skrl import from_skrl

__all__ = ["ImportCheckError", "Normalizer", "from_sb3", "from_sequential", "from_skrl"]
