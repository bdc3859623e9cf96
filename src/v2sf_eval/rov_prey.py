"""The ROV case study's prey driver from a policy file: the fish's own Task 2 (``free_swimming``) policy.

>>> prey_from_policy(None, "catfish_001").label
'open_loop_cpg'
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from v2sf_data.contracts import FREE_SWIMMING
from v2sf_eval.policy import PolicyError, load
from v2sf_sim.tasks.rov_capture import Prey


def prey_from_policy(path: str | os.PathLike | None, fish_id: str) -> Prey:
    """The prey ``fish_id`` driven by the free-swimming policy file ``path`` (its network for that fish; ``None``:
    the open-loop CPG). A file that is missing, made for another task or without a network for the fish is a
    one-line error."""
    if path is None:
        return Prey()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"prey policy {path} does not exist; give the fish's Task 2 policy (e.g. "
                                f"baselines/blm_il/fish/{fish_id}.safetensors) or none for the open-loop CPG")
    policy = load(path)
    if FREE_SWIMMING not in policy.tasks:
        raise PolicyError(f"prey policy {path} was made for {', '.join(policy.tasks)}, not {FREE_SWIMMING}: "
                          f"the prey swims by its own Task 2 policy")
    if fish_id not in policy.actors:
        raise PolicyError(f"prey policy {path} has no network of {fish_id} (it has {', '.join(sorted(policy.actors))}): "
                          "the prey must swim as that individual")
    actor, spec = policy.actors[fish_id], policy.spec_for(fish_id)
    size = int(spec["size"]) if spec else None
    action_size = int(spec["action_size"]) if spec and "action_size" in spec else None

    def act(observation: np.ndarray) -> np.ndarray:
        return actor.act(observation, action_size if action_size is not None else observation.shape[1])

    return Prey(policy.action_space, act, f"{policy.metadata.name} ({policy.sha256[:12]})", size)
