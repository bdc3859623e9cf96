"""The keyword arguments of every environment, declared once (single and vector environments alike)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

from v2sf_data.argparsing import did_you_mean
from v2sf_data.episodes import BENCHMARK_POOL
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS


@dataclass(frozen=True)
class EnvArguments:
    """What an environment is made of, besides its task."""

    fish_id: str | None = None
    """A fish of the dataset with an asset (default: the task's first benchmark fish)."""
    action_space: str = "blm"
    """``blm``, ``joint`` or ``cpg`` (:mod:`v2sf_sim.controllers`)."""
    source: str | os.PathLike | None = None
    """Dataset folder, hub repo id, ``"hub"``, or None for the embedded default set."""
    hydrodynamics: str = DEFAULT_HYDRODYNAMICS
    """``panel``, ``reactive`` (experimental) or ``inertia_box`` (``docs/simulation.md``)."""
    joint_dofs: str = "lateral"
    """``joint`` only: ``lateral`` (yaw hinges) or ``all`` (yaw, pitch, roll of every joint)."""
    preset: object | None = None
    """The task's own preset (Task 1: a ``TaskPreset``, e.g. ``REWARD_VARIANTS["published"]``); None: the task's default."""
    episodes: str = BENCHMARK_POOL
    """Where episodes start (:data:`v2sf_data.episodes.EPISODE_POOLS`): ``benchmark``, the fish's fixed benchmark
    episodes (what ``v2sf-eval submit`` scores), or ``training``, every valid start in the fish's training segment,
    none sharing a frame with a benchmark episode."""

    @classmethod
    def from_keywords(cls, where: str, keywords: Mapping[str, object]) -> EnvArguments:
        """The arguments in ``keywords``; an unknown name is a ``TypeError`` naming the closest valid one."""
        names = [field.name for field in fields(cls)]
        for name in keywords:
            if name not in names:
                raise TypeError(f"{where} got an unknown keyword argument {name!r}; {did_you_mean(name, names)}"
                                f"(arguments: {', '.join(names)})")
        return cls(**keywords)
