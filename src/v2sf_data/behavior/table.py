"""What extraction writes: ``behavior.parquet`` (one row per 30 Hz frame) and ``summary.json``.

``behavior.parquet`` columns (schema :data:`BEHAVIOR_SCHEMA`, units in its field metadata):

=============  ========================  ===============================================
column         type                      meaning
=============  ========================  ===============================================
``frame``      int32                     30 Hz frame index, 0-based (``t = frame / 30``)
``t``          float64                   time since the first video frame (s)
``x``, ``y``   float64                   top-view body-area centroid, tank frame (m)
``heading``    float64                   mean tangent angle of the midline, tail to head,
                                         wrapped to [-pi, pi] (rad)
``speed``      float64                   planar centroid speed (m/s)
``curvature``  fixed_size_list<float32>  kappa*BL at the 20 contract stations
``quality``    int8                      :class:`~v2sf_data.behavior.quality.Quality` code
``clean``      bool                      ``is_clean(quality)``: the frames to analyse
=============  ========================  ===============================================

Values are NaN where the frame had no measurement; a frame with values may still be
unclean (its quality code says why).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from v2sf_data.behavior.quality import Quality, is_clean
from v2sf_data.contracts import CONTROL_RATE_HZ, N_STATIONS
from v2sf_data.files import write_parquet_atomic, write_text_atomic

BEHAVIOR_FILE = "behavior.parquet"
SUMMARY_FILE = "summary.json"


def _field(name: str, kind: pa.DataType, unit: str) -> pa.Field:
    return pa.field(name, kind, metadata={"unit": unit})


BEHAVIOR_SCHEMA = pa.schema([
    _field("frame", pa.int32(), "30 Hz frame index"),
    _field("t", pa.float64(), "s"),
    _field("x", pa.float64(), "m"),
    _field("y", pa.float64(), "m"),
    _field("heading", pa.float64(), "rad"),
    _field("speed", pa.float64(), "m/s"),
    _field("curvature", pa.list_(pa.float32(), N_STATIONS), "kappa*BL"),
    _field("quality", pa.int8(), "Quality code"),
    _field("clean", pa.bool_(), "is_clean(quality)"),
], metadata={"rate_hz": str(CONTROL_RATE_HZ)})


@dataclass(frozen=True)
class Behavior:
    """The 30 Hz behaviour of one fish (arrays of one row per frame)."""

    t_s: np.ndarray
    """(N,) s."""
    xy_m: np.ndarray
    """(N, 2) m."""
    heading_rad: np.ndarray
    """(N,) rad, wrapped."""
    speed_m_s: np.ndarray
    """(N,) m/s."""
    kappa_bl: np.ndarray
    """(N, 20) kappa*BL."""
    quality: np.ndarray
    """(N,) int8 Quality codes."""

    @property
    def clean(self) -> np.ndarray:
        return is_clean(self.quality)

    @property
    def n_frames(self) -> int:
        return len(self.t_s)

    def to_arrow(self) -> pa.Table:
        n = self.n_frames
        curvature = pa.FixedSizeListArray.from_arrays(pa.array(self.kappa_bl.astype(np.float32).ravel()), N_STATIONS)
        columns = [np.arange(n, dtype=np.int32), self.t_s, self.xy_m[:, 0], self.xy_m[:, 1], self.heading_rad,
                   self.speed_m_s, curvature, self.quality.astype(np.int8), self.clean]
        arrays = [column if isinstance(column, pa.Array) else pa.array(column, type=kind.type, from_pandas=False)
                  for column, kind in zip(columns, BEHAVIOR_SCHEMA)]
        return pa.Table.from_arrays(arrays, schema=BEHAVIOR_SCHEMA)

    def save(self, path: str | os.PathLike) -> None:
        write_parquet_atomic(path, self.to_arrow())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Behavior:
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowInvalid) as exc:
            raise ValueError(f"{path}: not a readable behaviour table ({exc})") from None
        missing = set(BEHAVIOR_SCHEMA.names) - set(table.column_names)
        if missing:
            raise ValueError(f"{path}: not a behaviour table, missing columns {sorted(missing)}")
        column = {name: table.column(name).to_numpy() for name in ("t", "x", "y", "heading", "speed", "quality")}
        curvature = np.asarray(table.column("curvature").combine_chunks().flatten(), dtype=float)
        return cls(column["t"], np.column_stack([column["x"], column["y"]]), column["heading"], column["speed"],
                   curvature.reshape(-1, N_STATIONS), column["quality"].astype(np.int8))


@dataclass(frozen=True)
class Summary:
    """``summary.json``: one fish's measured size and locomotion, and how they were measured."""

    fish_id: str
    species: str
    body_length_m: float
    size_source: str
    """``front_view`` | ``top_view`` | ``species_median`` (see docs/extraction.md)."""
    n_frames: int
    """30 Hz frames."""
    n_clean: int
    dominant_freq_hz: float
    """``locomotion.dominant_frequency`` of the clean curvature."""
    swim_speed_bl_s: float
    """``locomotion.swim_speed`` of the path over consecutive clean frames."""
    tailbeat_freq_hz: float | None = None
    """``locomotion.tail_beat_frequency`` of the clean curvature (never the turning rhythm);
    None where it could not be measured, or in a summary older than the field."""
    body_length_front_m: float | None = None
    body_length_top_m: float | None = None
    quality_counts: dict[str, int] = field(default_factory=dict)
    video: dict[str, object] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    extractor_version: str = ""

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True, allow_nan=False) + "\n"

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Summary:
        try:
            return cls(**json.loads(Path(path).read_text()))
        except (OSError, TypeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable extraction summary ({exc})") from None


def quality_counts(quality: np.ndarray) -> dict[str, int]:
    """Frames per quality code, by name (every code listed, zeros included)."""
    return {code.name.lower(): int(np.count_nonzero(quality == code)) for code in Quality}
