"""Per-frame quality codes: the one place that says which frames are clean.

Every consumer (BLM fitting, episode windows, summaries, the dataset's ``clean``
column) uses :func:`is_clean`; nothing else decides it.

>>> codes = classify(found=np.array([True, True, False]), degenerate=np.array([False, False, False]),
...                  length=np.array([1.0, 1.02, np.nan]), max_abs_kappa_bl=np.array([1.0, 5.0, np.nan]))
>>> [Quality(code).name for code in codes]
['OK', 'CURVATURE_LIMIT', 'NO_BLOB']
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Quality(IntEnum):
    """Why a frame is (not) clean. Stored as ``int8`` in the ``quality`` column."""

    OK = 0
    NO_BLOB = 1
    """No fish-sized dark region in the view (the fish is out of view, or the frame is empty)."""
    DEGENERATE = 2
    """A region was found but gives no usable midline: cut by the image border, too small, or
    its outline cannot be split into two sides."""
    LENGTH_OUTLIER = 3
    """The midline length is outside ``QualityPreset.length_range`` of the recording's median."""
    LENGTH_JUMP = 4
    """The midline length changed by more than ``QualityPreset.max_length_jump`` since the last
    measured frame (a merge with a bubble or a reflection, a fin taken for the body)."""
    CURVATURE_LIMIT = 5
    """Some station has |kappa*BL| above ``QualityPreset.max_abs_kappa_bl`` (beyond what a fish body does)."""


@dataclass(frozen=True)
class QualityPreset:
    length_range: tuple[float, float] = (0.85, 1.15)
    """Accepted midline length, relative to the recording's median midline length."""
    max_length_jump: float = 0.10
    """Accepted relative change of the midline length from one measured frame to the next."""
    max_abs_kappa_bl: float = 4.0


DEFAULT_QUALITY = QualityPreset()


def is_clean(quality: np.ndarray | int) -> np.ndarray | bool:
    """True where a frame's code is :attr:`Quality.OK`: the frames every analysis may use."""
    return np.asarray(quality) == Quality.OK


def classify(found: np.ndarray, degenerate: np.ndarray, length: np.ndarray, max_abs_kappa_bl: np.ndarray,
             preset: QualityPreset = DEFAULT_QUALITY) -> np.ndarray:
    """Quality code per frame ``(T,) int8`` from what the extractor measured.

    Parameters
    ----------
    found : (T,) bool
        A candidate region was found.
    degenerate : (T,) bool
        The region gave no usable midline.
    length : (T,) float
        Midline length (any unit; NaN where there is none).
    max_abs_kappa_bl : (T,) float
        Largest |kappa*BL| over the stations (NaN where there is none).

    The first failing test in the order of :class:`Quality` decides the code.
    """
    found, degenerate = np.asarray(found, bool), np.asarray(degenerate, bool)
    length, kappa = np.asarray(length, float), np.asarray(max_abs_kappa_bl, float)
    measured = found & ~degenerate & np.isfinite(length)
    codes = np.full(len(found), Quality.OK, np.int8)
    median = float(np.median(length[measured])) if measured.any() else np.nan
    previous = np.full(len(length), np.nan)
    indices = np.flatnonzero(measured)
    previous[indices[1:]] = length[indices[:-1]]
    with np.errstate(invalid="ignore"):
        outlier = (length < preset.length_range[0] * median) | (length > preset.length_range[1] * median)
        jump = np.abs(length / previous - 1) > preset.max_length_jump
        too_bent = ~(kappa <= preset.max_abs_kappa_bl)
    tests = [(~found, Quality.NO_BLOB), (~measured, Quality.DEGENERATE), (outlier, Quality.LENGTH_OUTLIER),
             (jump, Quality.LENGTH_JUMP), (too_bent, Quality.CURVATURE_LIMIT)]
    for failed, code in reversed(tests):
        codes[failed] = code
    return codes
