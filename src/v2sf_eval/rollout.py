"""One evaluated episode's roll-out next to the real fish it is compared with.

The runner keeps every episode's roll-out (``<task>-<fish_id>-<episode>.npz``) beside its
result file, so the metrics can be checked and the episode viewed in rerun without
simulating again. Frames: the episode frame, rooted at the reset pose (origin at the
body's centre of mass, +x along its heading); the real path is re-rooted the same way.
Lengths of paths in body lengths, bone poses in metres; time in seconds since the
episode started, on the 30 Hz control time base.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from v2sf_data.files import save_npz_atomic

ROLLOUT_VERSION = 1


@dataclass(frozen=True)
class Rollout:
    task: str
    fish_id: str
    species: str
    episode: int
    start_frame: int
    """First 30 Hz frame of the real window in the ``frames`` config; its time in the videos is ``start_frame / 30`` s."""
    body_length_m: float
    status: str
    """``ok``, ``failed`` or ``blowup`` (as in the result file)."""
    reason: str
    t_s: np.ndarray
    """(T,) time of each simulated step after the reset (s)."""
    sim_xy_bl: np.ndarray
    """(T, 2) simulated centre of mass (BL)."""
    sim_heading_rad: np.ndarray
    """(T,)"""
    sim_curvature: np.ndarray
    """(T, 20) kappa*BL of the simulated midline (the video's estimator)."""
    sim_phase_bl: np.ndarray
    """(T,) Task 1 phase: arc length of the nearest reference point (BL); zeros for Task 2."""
    bone_position_m: np.ndarray
    """(T, n_bones, 3) each bone's centre (m), head first."""
    bone_quaternion: np.ndarray
    """(T, n_bones, 4) each bone's orientation (w, x, y, z)."""
    real_xy_bl: np.ndarray
    """(R, 2) the real fish's path over the window (BL), re-rooted."""
    real_heading_rad: np.ndarray
    """(R,) its heading relative to its heading at the window's start."""
    real_curvature: np.ndarray
    """(R, 20) its extracted kappa*BL (NaN where not clean)."""
    top_video: str
    """Path of the fish's top-view MP4 (as the dataset resolved it when the episode ran)."""
    mesh: str
    """Path of the fish's skin (``mesh.glb``), canonical frame: body axis x, snout at +x."""
    bone_centres_m: np.ndarray
    """(n_bones, 3) each bone's centre in the mesh's canonical frame (to place the skin on the head bone)."""

    def save(self, path: str | os.PathLike) -> Path:
        arrays = {field.name: getattr(self, field.name) for field in fields(self)}
        scalars = {name: value for name, value in arrays.items() if not isinstance(value, np.ndarray)}
        arrays = {name: value for name, value in arrays.items() if isinstance(value, np.ndarray)}
        save_npz_atomic(path, {**arrays, "meta": np.array(json.dumps({**scalars, "version": ROLLOUT_VERSION}))})
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Rollout:
        with np.load(path, allow_pickle=False) as stored:
            meta = json.loads(str(stored["meta"]))
            if meta.pop("version", None) != ROLLOUT_VERSION:
                raise ValueError(f"{path}: not a version-{ROLLOUT_VERSION} roll-out; evaluate the policy again")
            arrays = {field.name: stored[field.name] for field in fields(cls) if field.name in stored.files}
        return cls(**meta, **arrays)

    @property
    def file_name(self) -> str:
        return rollout_file_name(self.task, self.fish_id, self.episode)


def rollout_file_name(task: str, fish_id: str, episode: int) -> str:
    return f"{task}-{fish_id}-{episode:02d}.npz"
