"""``inertia_box``: MuJoCo's native fluid model (``opt.density`` = 1000).

Per-axis quadratic drag on each body's equivalent inertia box: the normal term of the
panel model at each body's centre. The fast option, without caps or guards.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numba
import numpy as np

from v2sf_sim.hydrodynamics import library
from v2sf_sim.physics import WATER_DENSITY, FishModel

if library.LIBRARY is not None:
    from v2sf_sim.hydrodynamics.library import STEP

    @numba.njit(nogil=True)
    def _native_steps(model, datas, active, steps):  # pragma: no cover - compiled
        for _ in range(steps):
            for e in range(datas.shape[0]):
                if active[e]:
                    STEP(model, datas[e])


class InertiaBoxHydrodynamics:
    """MuJoCo's native inertia-box fluid model (``opt.density``) on one fish."""

    name = "inertia_box"
    version = f"mujoco-{mujoco.__version__}"

    def __init__(self, fish: FishModel, density: float = WATER_DENSITY) -> None:
        fish.model.opt.density = density
        self._model = fish.model

    def physics_step(self, data: mujoco.MjData) -> int:
        mujoco.mj_step(self._model, data)
        return 0

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """``steps`` physics steps of the ``active`` ones of ``data``, in one compiled call when MuJoCo's
        library is at hand. No guard: returns zeros."""
        active = library.active_mask(active, len(data))
        if not library.compiled():
            return library.python_steps(self, data, steps, active)
        _native_steps(self._model._address, library.addresses(data), active, steps)
        return np.zeros(len(data), np.int64)
