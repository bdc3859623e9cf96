"""Ground truth of a synthetic recording: ``truth.npz``, one row per video frame.

======================  ==============  =====================================================
key                     shape           meaning
======================  ==============  =====================================================
``t_s``                 (T,)            frame time (s), ``frame_to_time(frame, fps)``
``xi``                  (20,)           contract stations
``kappa_bl``            (T, 20)         kappa*BL at the stations
``xi_dense``            (101,)          dense stations
``kappa_bl_dense``      (T, 101)        kappa*BL at the dense stations
``midline_m``           (T, 101, 3)     midline points in the tank frame (m), equal arc steps
``centroid_m``          (T, 3)          top-view body-area centroid (m)
``heading_rad``         (T,)            swimming direction: mean tangent, tail to snout (unwrapped)
``depth_m``             (T,)            depth of the midline below the water surface (m)
``body_length_m``       ()              standard length (m)
``tail_beat_hz``        (T,)            instantaneous tail-beat frequency (Hz)
``speed_m_s``           (T,)            instantaneous planar centroid speed (m/s)
``behaviour``           (T,)            0 cruise, 1 turn, 2 glide, 3 burst
======================  ==============  =====================================================
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields

import numpy as np

from v2sf_data.files import load_npz, save_npz_atomic


@dataclass(frozen=True)
class Truth:
    t_s: np.ndarray
    xi: np.ndarray
    kappa_bl: np.ndarray
    xi_dense: np.ndarray
    kappa_bl_dense: np.ndarray
    midline_m: np.ndarray
    centroid_m: np.ndarray
    heading_rad: np.ndarray
    depth_m: np.ndarray
    body_length_m: float
    tail_beat_hz: np.ndarray
    speed_m_s: np.ndarray
    behaviour: np.ndarray

    @property
    def n_frames(self) -> int:
        return len(self.t_s)

    def save(self, path: str | os.PathLike) -> None:
        """Write as compressed ``.npz`` through a temporary name and a rename."""
        save_npz_atomic(path, {field.name: getattr(self, field.name) for field in fields(self)})

    @classmethod
    def load(cls, path: str | os.PathLike) -> Truth:
        values = load_npz(path, [field.name for field in fields(cls)], "truth")
        return cls(**{**values, "body_length_m": float(values["body_length_m"])})
