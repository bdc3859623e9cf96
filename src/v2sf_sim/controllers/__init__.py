"""The action spaces a policy can act in: ``joint``, ``blm`` and ``cpg``.

Each controller keeps the per-environment state of its action space for a batch of
environments: ``reset(index, ...)`` for one environment, ``step(action (n_envs, k))``
for all, and ``state()`` for the part of the observation a policy needs to act in it.
``blm`` and ``cpg`` produce a target curvature (20 stations), decoded to yaw-hinge
targets by the fish's calibration; ``joint`` gives hinge targets directly.
"""

from v2sf_sim.controllers.blm import BLMController
from v2sf_sim.controllers.cpg import CPGController, CPGParams, fit_cpg
from v2sf_sim.controllers.joint import JointController

ACTION_SPACES = ("blm", "joint", "cpg")
"""The controllers by name; ``blm`` (the paper's) is the default."""

__all__ = ["ACTION_SPACES", "BLMController", "CPGController", "CPGParams", "JointController", "fit_cpg"]
