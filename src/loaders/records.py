"""Typed per-fish records: a row of the ``fish`` config with its BLM as arrays."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from v2sf_data.blm import BLM


def _optional(value: object) -> float | None:
    """A nullable float column (null, or NaN in the numpy format) as a float or None."""
    return None if value is None or not np.isfinite(float(value)) else float(value)


@dataclass(frozen=True)
class FishRecord:
    """One fish of the dataset. Paths are absolute (resolved against the dataset root)."""

    fish_id: str
    species: str
    body_length_m: float
    size_source: str
    fps: float
    """Frame rate of the videos (Hz)."""
    n_frames: int
    """30 Hz frames in the ``frames`` config."""
    n_clean: int
    top_video: Path
    front_video: Path
    blm: BLM
    """The fish's own manifold: ``blm.encode`` / ``decode`` / ``step``."""
    dominant_freq_hz: float | None
    swim_speed_bl_s: float | None
    in_trajectory_following: bool
    in_free_swimming: bool

    @classmethod
    def from_row(cls, row: Mapping[str, object]) -> FishRecord:
        """From a row of the ``fish`` config as ``loaders.load`` gives it (video paths resolved)."""
        def vector(name: str) -> np.ndarray:
            return np.asarray(row[name], dtype=float)

        return cls(
            fish_id=str(row["fish_id"]), species=str(row["species"]), body_length_m=float(row["body_length_m"]),
            size_source=str(row["size_source"]), fps=float(row["fps"]), n_frames=int(row["n_frames"]),
            n_clean=int(row["n_clean"]), top_video=Path(row["top_video"]["path"]),
            front_video=Path(row["front_video"]["path"]),
            blm=BLM(mean=vector("blm_mean"), components=vector("blm_components"),
                    explained_variance_ratio=vector("blm_explained_variance"), a_max=vector("blm_a_max"),
                    delta_a_max=vector("blm_delta_a_max"), basis_source=str(row["basis_source"]),
                    n_clean=int(row["n_clean"])),
            dominant_freq_hz=_optional(row["dominant_freq_hz"]), swim_speed_bl_s=_optional(row["swim_speed_bl_s"]),
            in_trajectory_following=bool(row["in_trajectory_following"]),
            in_free_swimming=bool(row["in_free_swimming"]),
        )
