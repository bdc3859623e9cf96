"""Hydrodynamics: named, versioned fluid models that every method shares.

=============== ================================================================================
``reactive``    Lighthill's large-amplitude elongated-body theory on the asset's own
                cross-sections (added mass in the dynamics, the reactive force of every section,
                the momentum shed at the caudal fin's trailing edge) plus the resistive panels
                (:mod:`v2sf_sim.hydrodynamics.reactive`)
``panel``       (default) the paper's resistive panel model: quadratic normal and tangential drag on
                about 400 panels of the skin (:mod:`v2sf_sim.hydrodynamics.panel`)
``inertia_box`` MuJoCo's native fluid model (:mod:`v2sf_sim.hydrodynamics.inertia_box`)
=============== ================================================================================

Each is bound to one fish and advances a batch of its ``MjData`` by physics steps in one
compiled call that holds no GIL (MuJoCo's own C functions called from numba), with a
pure-Python fallback tested equal. ``docs/simulation.md`` measures them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import mujoco
import numpy as np

from v2sf_sim.physics import FishModel


class Hydrodynamics(Protocol):
    """A fluid model bound to one fish: advances ``MjData`` of its model by physics steps."""

    name: str
    version: str

    def physics_step(self, data: mujoco.MjData) -> int:
        """One physics step; 1 if the runaway guard bound in it, else 0."""

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """``steps`` physics steps of the ``active`` ones of ``data``; (n,) the steps at which each one's
        runaway guard bound."""


from v2sf_sim.hydrodynamics.inertia_box import InertiaBoxHydrodynamics  # noqa: E402
from v2sf_sim.hydrodynamics.panel import PAPER_PANELS, PanelHydrodynamics, PanelPreset, panels_from_mesh  # noqa: E402
from v2sf_sim.hydrodynamics.reactive import ReactiveHydrodynamics, ReactivePreset  # noqa: E402

HYDRODYNAMICS = {"reactive": ReactiveHydrodynamics, "panel": PanelHydrodynamics, "inertia_box": InertiaBoxHydrodynamics}
"""The fluid models by name."""
DEFAULT_HYDRODYNAMICS = "panel"

__all__ = ["DEFAULT_HYDRODYNAMICS", "HYDRODYNAMICS", "PAPER_PANELS", "Hydrodynamics", "InertiaBoxHydrodynamics",
           "PanelHydrodynamics", "PanelPreset", "ReactiveHydrodynamics", "ReactivePreset", "hydrodynamics_label",
           "make_hydrodynamics", "panels_from_mesh"]


def _model_named(name: str) -> type:
    if name not in HYDRODYNAMICS:
        raise ValueError(f"unknown hydrodynamics {name!r}; choose one of {sorted(HYDRODYNAMICS)}")
    return HYDRODYNAMICS[name]


def hydrodynamics_label(name: str) -> str:
    """``"<name> <version>"`` of the fluid model ``name`` (one of :data:`HYDRODYNAMICS`), e.g. ``"panel 1.0"``: how
    training runs and policy files record the physics they ran under."""
    return f"{name} {_model_named(name).version}"


def make_hydrodynamics(name: str, fish: FishModel) -> Hydrodynamics:
    """The fluid model ``name`` (one of :data:`HYDRODYNAMICS`) bound to ``fish``."""
    return _model_named(name)(fish)
