"""MuJoCo's own shared library, for stepping a batch from compiled code without the GIL.

The Python bindings load ``libmujoco``; its C functions (``mj_step1``, ``mj_step2``,
``mj_step``, ``mj_factorM``) are called here through ctypes from numba, with the
addresses of ``mjModel`` and ``mjData``. Where the library cannot be found the fluid
models fall back to :func:`python_steps`, one ``physics_step`` at a time (tested equal).
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numba.typed import List

if TYPE_CHECKING:
    from v2sf_sim.hydrodynamics import Hydrodynamics


def _mujoco_library() -> ctypes.CDLL | None:
    """MuJoCo's own shared library (the one the Python bindings load)."""
    folder = Path(mujoco.__file__).parent
    for candidate in sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib")):
        try:
            return ctypes.CDLL(str(candidate))
        except OSError:
            continue
    return None


LIBRARY = _mujoco_library()
"""``None`` where the library cannot be loaded: then :func:`python_steps` runs instead."""
if LIBRARY is not None:
    STEP1, STEP2, STEP, FACTOR_M = LIBRARY.mj_step1, LIBRARY.mj_step2, LIBRARY.mj_step, LIBRARY.mj_factorM
    for _function in (STEP1, STEP2, STEP, FACTOR_M):
        _function.argtypes, _function.restype = [ctypes.c_size_t, ctypes.c_size_t], None


def compiled() -> bool:
    """Whether the compiled batch path is available (looked up at call time, so tests can turn it off)."""
    return LIBRARY is not None


def addresses(data: Sequence[mujoco.MjData]) -> np.ndarray:
    """(n,) uint64 addresses of the ``mjData`` structs."""
    return np.array([d._address for d in data], dtype=np.uint64)


class BatchViews:
    """Views of the ``names`` arrays of every ``MjData`` of a batch slice, as typed lists for a compiled loop,
    with the slice's struct addresses; made once per slice (``MjData`` buffers never move)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self._cache: dict[tuple[int, ...], tuple] = {}

    def __call__(self, data: Sequence[mujoco.MjData]) -> tuple:
        key = tuple(id(item) for item in data)
        views = self._cache.get(key)
        if views is None:
            views = self._cache[key] = (addresses(data),) + tuple(
                List([getattr(item, name) for item in data]) for name in self.names)
        return views


def active_mask(active: np.ndarray | None, n: int) -> np.ndarray:
    """(n,) bool: ``active``, or all environments."""
    return np.ones(n, np.bool_) if active is None else np.ascontiguousarray(active, dtype=np.bool_)


def python_steps(model: Hydrodynamics, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray) -> np.ndarray:
    """The fallback of ``advance`` without MuJoCo's shared library: one ``physics_step`` at a time.
    Returns (n,) the physics steps at which each one's runaway guard bound."""
    guarded = np.zeros(len(data), np.int64)
    for _ in range(steps):
        for index, (item, on) in enumerate(zip(data, active)):
            if on:
                guarded[index] += model.physics_step(item)
    return guarded
