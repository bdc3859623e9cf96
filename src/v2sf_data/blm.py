"""The Biological Locomotion Manifold (BLM): a fish's own PCA of its midline curvature.

A BLM is a low-dimensional basis of one fish's kappa*BL at the 20 stations, fitted to its
clean 30 Hz frames, plus the bounds of its own motion in that basis:

- ``a = (kappa - mean) @ components.T`` encodes frames ``(T, 20)`` into coefficients
  ``(T, k)``; ``mean + a @ components`` decodes them (exact for ``k = 20``, the
  orthogonal projection onto the manifold otherwise);
- ``a_max`` = P99 of ``|a|`` over the fish's clean frames; ``delta_a_max`` = P99 of
  ``|a_{t+1} - a_t|`` over consecutive clean frames at the 30 Hz control step;
- the control update is ``a_{t+1} = clip(a_t + a_hat * delta_a_max, -a_max, a_max)``,
  ``a_hat`` in ``[-1, 1]^k`` (:meth:`BLM.step`).

Components are unit rows, ordered by explained variance, each signed so that its
largest-magnitude loading is positive. Fish with fewer than ``min_clean_frames`` clean
frames take a species-pooled basis (``basis_source = "species_pooled"``) and their own
bounds in it.

>>> rng = np.random.default_rng(0)
>>> kappa = rng.normal(size=(500, 3)) @ rng.normal(size=(3, 20))   # rank-3 curvature
>>> blm = fit_blm(kappa, np.ones(500, bool), n_modes=3)
>>> bool(np.allclose(blm.decode(blm.encode(kappa)), kappa))
True
>>> blm.basis_source, round(float(blm.explained_variance_ratio.sum()), 6)
('own', 1.0)
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary
from v2sf_data.contracts import N_STATIONS
from v2sf_data.files import load_npz, save_npz_atomic, write_text_atomic

BLM_VERSION = "1"
"""Bump when a change to the BLM fit changes what it writes (:mod:`v2sf_data.manifest`)."""

OWN_BASIS = "own"
POOLED_BASIS = "species_pooled"


@dataclass(frozen=True)
class BLMPreset:
    """How a BLM is fitted (the paper's choices)."""

    n_modes: int = 4
    bound_percentile: float = 99.0
    """Percentile of |a| and |a_{t+1} - a_t| that bounds the motion."""
    min_clean_frames: int = 100
    """Fewer clean frames than this and the fish takes its species' pooled basis."""


PAPER_BLM = BLMPreset()


@dataclass(frozen=True)
class BLM:
    """One fish's manifold. Shapes: k modes, S = 20 stations."""

    mean: np.ndarray
    """(S,) mean kappa*BL of the frames the basis was fitted to."""
    components: np.ndarray
    """(k, S) orthonormal rows, by decreasing explained variance."""
    explained_variance_ratio: np.ndarray
    """(k,) fraction of the curvature variance each mode explains."""
    a_max: np.ndarray
    """(k,) P99 |a| over the fish's own clean frames."""
    delta_a_max: np.ndarray
    """(k,) P99 |a_{t+1} - a_t| over its consecutive clean frames (one 30 Hz step)."""
    basis_source: str
    """``own`` or ``species_pooled``."""
    n_clean: int
    """Clean frames of the fish behind the bounds."""

    @property
    def n_modes(self) -> int:
        return len(self.components)

    def encode(self, kappa: np.ndarray) -> np.ndarray:
        """Coefficients ``(T, k)`` of curvature frames ``(T, S)``."""
        return (_curvature("kappa", kappa) - self.mean) @ self.components.T

    def decode(self, coefficients: np.ndarray) -> np.ndarray:
        """Curvature frames ``(T, S)`` of coefficients ``(T, k)``."""
        coefficients = np.asarray(coefficients, dtype=float)
        if coefficients.shape[-1] != self.n_modes:
            raise ValueError(f"coefficients must have {self.n_modes} columns, got shape {coefficients.shape}")
        return self.mean + coefficients @ self.components

    def step(self, a: np.ndarray, a_hat: np.ndarray) -> np.ndarray:
        """The BLM control update ``clip(a + clip(a_hat, -1, 1) * delta_a_max, -a_max, a_max)``."""
        return np.clip(np.asarray(a, float) + np.clip(a_hat, -1.0, 1.0) * self.delta_a_max, -self.a_max, self.a_max)

    def save(self, path: str | os.PathLike, coefficients: np.ndarray | None = None) -> None:
        """Write ``blm.npz`` through a temporary name and a rename; ``coefficients (T, k)`` (the fish's
        frames encoded, NaN where not clean) are stored beside the model when given."""
        arrays = {field.name: getattr(self, field.name) for field in fields(self)}
        if coefficients is not None:
            arrays["coefficients"] = coefficients
        save_npz_atomic(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> BLM:
        values = load_npz(path, [field.name for field in fields(cls)], "BLM")
        return cls(**{**values, "basis_source": str(values["basis_source"]), "n_clean": int(values["n_clean"])})


def fit_basis(kappa: np.ndarray, n_modes: int = PAPER_BLM.n_modes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PCA of curvature frames ``(T, S)``: ``(mean (S,), components (k, S), explained variance ratio (k,))``."""
    kappa = _curvature("kappa", kappa)
    if not 1 <= n_modes <= kappa.shape[1]:
        raise ValueError(f"n_modes must be in 1..{kappa.shape[1]}, got {n_modes}")
    if len(kappa) < 2:
        raise ValueError(f"a basis needs at least 2 frames, got {len(kappa)}")
    mean = kappa.mean(axis=0)
    _, singular, rows = np.linalg.svd(kappa - mean, full_matrices=False)
    variance = singular**2
    total = variance.sum()
    components = rows[:n_modes]
    largest = np.argmax(np.abs(components), axis=1)
    components = components * np.sign(components[np.arange(n_modes), largest])[:, None]
    ratio = variance[:n_modes] / total if total > 0 else np.zeros(n_modes)
    return mean, components, ratio


def fit_blm(kappa: np.ndarray, clean: np.ndarray, n_modes: int = PAPER_BLM.n_modes,
            pooled: BLM | None = None, preset: BLMPreset = PAPER_BLM) -> BLM:
    """Fit a fish's BLM to its 30 Hz curvature ``(T, S)`` and clean-frame mask ``(T,)``.

    Frames that are not clean may hold NaN. With fewer than ``preset.min_clean_frames``
    clean frames, ``pooled`` (its species' basis, see :func:`fit_pooled_basis`) is used
    instead and only the bounds are the fish's own; without one that is an error.
    """
    kappa, clean = _clean_frames(kappa, clean)
    n_clean = int(clean.sum())
    if n_clean >= preset.min_clean_frames:
        mean, components, ratio = fit_basis(kappa[clean], n_modes)
        source = OWN_BASIS
    elif pooled is not None:
        mean, components, ratio, source = pooled.mean, pooled.components, pooled.explained_variance_ratio, POOLED_BASIS
    else:
        raise ValueError(
            f"only {n_clean} clean frames (< {preset.min_clean_frames}): pass the species-pooled basis as pooled="
        )
    a_max, delta_a_max = _bounds((kappa - mean) @ components.T, clean, preset.bound_percentile)
    return BLM(mean, components, ratio, a_max, delta_a_max, source, n_clean)


def fit_pooled_basis(fish: list[tuple[np.ndarray, np.ndarray]], n_modes: int = PAPER_BLM.n_modes,
                     preset: BLMPreset = PAPER_BLM) -> BLM:
    """The species-pooled basis from every fish's ``(kappa (T, S), clean (T,))``.

    Its bounds are the largest of the fish's own bounds in the pooled basis.
    """
    if not fish:
        raise ValueError("fit_pooled_basis needs at least one fish")
    fish = [_clean_frames(kappa, clean) for kappa, clean in fish]
    mean, components, ratio = fit_basis(np.concatenate([kappa[clean] for kappa, clean in fish]), n_modes)
    bounds = [_bounds((kappa - mean) @ components.T, clean, preset.bound_percentile) for kappa, clean in fish]
    a_max, delta_a_max = (np.max(values, axis=0) for values in zip(*bounds))
    return BLM(mean, components, ratio, a_max, delta_a_max, POOLED_BASIS, int(sum(clean.sum() for _, clean in fish)))


def _bounds(coefficients: np.ndarray, clean: np.ndarray, percentile: float) -> tuple[np.ndarray, np.ndarray]:
    """``(a_max, delta_a_max)``: percentiles of |a| over clean frames and of |a_{t+1} - a_t| over consecutive clean pairs."""
    consecutive = clean[1:] & clean[:-1]
    if not consecutive.any():
        raise ValueError("no two consecutive clean frames; the step bound delta_a_max is undefined")
    a_max = np.percentile(np.abs(coefficients[clean]), percentile, axis=0)
    delta_a_max = np.percentile(np.abs(np.diff(coefficients, axis=0)[consecutive]), percentile, axis=0)
    return a_max, delta_a_max


def _clean_frames(kappa: np.ndarray, clean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    kappa = np.asarray(kappa, dtype=float)
    clean = np.asarray(clean, dtype=bool)
    if kappa.ndim != 2 or kappa.shape[1] != N_STATIONS:
        raise ValueError(f"kappa must have shape (T, {N_STATIONS}), got {kappa.shape}")
    if clean.shape != (len(kappa),):
        raise ValueError(f"clean must have one flag per frame, shape ({len(kappa)},), got {clean.shape}")
    if not np.isfinite(kappa[clean]).all():
        raise ValueError("kappa has NaN or infinite values in frames marked clean")
    return kappa, clean


def reconstruction_rmse(blm: BLM, kappa: np.ndarray) -> float:
    """Root-mean-square kappa*BL error of projecting frames ``(T, S)`` onto the manifold and back."""
    kappa = _curvature("kappa", kappa)
    return float(np.sqrt(np.mean((blm.decode(blm.encode(kappa)) - kappa) ** 2)))


def held_out_rmse(kappa: np.ndarray, clean: np.ndarray, n_modes: int = PAPER_BLM.n_modes,
                  held_out: float = 0.2) -> float:
    """Reconstruction RMSE on the last ``held_out`` fraction of the clean frames, for a basis fitted to the rest.

    A block split in time, not a random one: neighbouring 30 Hz frames are nearly equal,
    so a random split would leak.
    """
    frames = _curvature("kappa", np.asarray(kappa, dtype=float)[np.asarray(clean, dtype=bool)])
    split = int(round(len(frames) * (1 - held_out)))
    if not 0 < held_out < 1 or split < 2 or split >= len(frames):
        raise ValueError(f"cannot hold out {held_out} of {len(frames)} clean frames")
    mean, components, ratio = fit_basis(frames[:split], n_modes)
    basis = BLM(mean, components, ratio, np.zeros(n_modes), np.zeros(n_modes), OWN_BASIS, split)
    return reconstruction_rmse(basis, frames[split:])


def _curvature(name: str, kappa: np.ndarray) -> np.ndarray:
    array = np.asarray(kappa, dtype=float)
    if array.ndim != 2 or array.shape[1] != N_STATIONS:
        raise ValueError(f"{name} must have shape (T, {N_STATIONS}), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} contains NaN or infinite values; pass clean frames (NaN rows are not clean)")
    return array


# --- files: the BLM of extracted fish ------------------------------------------------

BLM_FILE = "blm.npz"
BLM_SUMMARY_FILE = "blm.json"


def load_coefficients(path: str | os.PathLike) -> np.ndarray:
    """The per-frame coefficients ``(T, k)`` stored in a ``blm.npz`` (NaN where the frame is not clean)."""
    return load_npz(path, ["coefficients"], "BLM with coefficients")["coefficients"]


def fit_extracted(folders: list[Path], preset: BLMPreset = PAPER_BLM) -> dict[Path, BLM]:
    """Fit and write the BLM of each extraction folder (``behavior.parquet`` + ``summary.json``).

    A fish with fewer than ``preset.min_clean_frames`` clean frames takes the pooled basis of
    the other fish of its species among ``folders``. Writes ``blm.npz`` (model and per-frame
    coefficients) and ``blm.json`` (summary with the held-out reconstruction error) into each.
    """
    fish = {}
    for folder in folders:
        summary = Summary.load(folder / SUMMARY_FILE)
        behavior = Behavior.load(folder / BEHAVIOR_FILE)
        fish[folder] = (summary, behavior)
    pooled: dict[str, BLM] = {}
    fitted = {}
    for folder, (summary, behavior) in fish.items():
        if behavior.clean.sum() < preset.min_clean_frames and summary.species not in pooled:
            donors = [(b.kappa_bl, b.clean) for s, b in fish.values()
                      if s.species == summary.species and b.clean.sum() >= preset.min_clean_frames]
            if not donors:
                raise ValueError(
                    f"{folder}: {summary.fish_id} has {int(behavior.clean.sum())} clean frames "
                    f"(< {preset.min_clean_frames}) and no other {summary.species} among the fitted folders "
                    "has enough for a pooled basis; fit it together with its species' other fish")
            pooled[summary.species] = fit_pooled_basis(donors, preset.n_modes, preset)
        try:
            blm = fit_blm(behavior.kappa_bl, behavior.clean, preset.n_modes, pooled.get(summary.species), preset)
        except ValueError as exc:
            raise ValueError(f"{folder}: {summary.fish_id}: {exc}") from None
        clean = behavior.clean
        coefficients = np.full((behavior.n_frames, blm.n_modes), np.nan)
        coefficients[clean] = blm.encode(behavior.kappa_bl[clean])
        report = {
            "fish_id": summary.fish_id, "species": summary.species, "n_modes": blm.n_modes,
            "basis_source": blm.basis_source, "n_clean": blm.n_clean,
            "explained_variance_ratio": blm.explained_variance_ratio.tolist(),
            "a_max": blm.a_max.tolist(), "delta_a_max": blm.delta_a_max.tolist(),
            "reconstruction_rmse": reconstruction_rmse(blm, behavior.kappa_bl[clean]),
            "held_out_rmse": held_out_rmse(behavior.kappa_bl, clean, blm.n_modes)
            if blm.basis_source == OWN_BASIS else None,
        }
        blm.save(folder / BLM_FILE, coefficients)
        write_text_atomic(folder / BLM_SUMMARY_FILE, json.dumps(report, indent=2, sort_keys=True) + "\n")  # last: marks done
        fitted[folder] = blm
    return fitted
