"""The dataset's configs and their columns: declared once, used by the build, the card and the loaders.

A dataset folder (``v2sf-data build``) holds one Parquet table per config under ``data/``
and the videos beside them under ``videos/``, referenced by relative path:

==========  ========================================================  =======================
config      one row per                                               file
==========  ========================================================  =======================
``fish``    individual: size, locomotion, BLM, videos, benchmark use  ``data/fish.parquet``
``frames``  30 Hz frame per fish: path, heading, curvature, BLM       ``data/frames.parquet``
``windows`` benchmark episode: the fixed, seeded 5 s starts per task  ``data/windows.parquet``
``assets``  individual's simulation asset (skeleton, MJCF, ...)       ``data/assets.parquet``
==========  ========================================================  =======================

Every column is a :class:`Column` with its ``datasets`` feature, unit and meaning; the
``datasets.Features`` of a config, the Parquet schema (with the features in its metadata,
so plain ``datasets.load_dataset`` reads them) and the dataset card's column tables all come
from here. Fixed-length vectors are ``List(Value("float32"), length=n)``, the BLM basis a
fixed list of them (``(k, 20)`` arrays in the numpy format; ``Array2D`` would break
``to_pandas()`` tables under pandas 3), videos ``Video(decode=False)`` (decode with PyAV,
see :mod:`loaders`).

>>> [column.name for column in WINDOWS.columns][:4]
['fish_id', 'task', 'episode', 'start_frame']
>>> fish_config(4).features["blm_components"]
List(List(Value('float32'), length=20), length=4)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from datasets import ClassLabel, Features, List, Value, Video

from v2sf_data.behavior.quality import Quality
from v2sf_data.contracts import N_STATIONS, TASKS

DATA_DIR = "data"
VIDEO_DIR = "videos"
ASSET_DIR = "assets"
"""Per-fish simulation assets: ``assets/<species>/<fish_id>/{skeleton.json, mesh.glb, mesh.stl, fish.xml}``."""
CARD_FILE = "README.md"
BUILD_DIR = ".build"
"""The build's per-fish cache (extraction, BLM) inside a dataset folder; not part of the dataset, never pushed."""
SCHEMA_VERSION = "1.1"
"""Version of the dataset layout and columns; bumped on any change a reader would notice."""

FISH, FRAMES, WINDOWS_CONFIG, ASSETS_CONFIG = "fish", "frames", "windows", "assets"
CONFIG_NAMES: tuple[str, ...] = (FISH, FRAMES, WINDOWS_CONFIG, ASSETS_CONFIG)

QUALITY_NAMES = [code.name.lower() for code in sorted(Quality)]
assert [int(code) for code in sorted(Quality)] == list(range(len(Quality))), "ClassLabel needs codes 0..n-1"


@dataclass(frozen=True)
class Column:
    name: str
    feature: object
    """A ``datasets`` feature (``Value``, ``List``, ``ClassLabel``, ``Video``)."""
    unit: str
    meaning: str


@dataclass(frozen=True)
class Config:
    name: str
    description: str
    """One line: what a row is."""
    columns: tuple[Column, ...]

    @property
    def features(self) -> Features:
        return Features({column.name: column.feature for column in self.columns})

    @property
    def arrow_schema(self) -> pa.Schema:
        """The Parquet schema, with the ``datasets`` features in its metadata."""
        return self.features.arrow_schema

    @property
    def path(self) -> str:
        """Where the table lives, relative to the dataset root."""
        return f"{DATA_DIR}/{self.name}.parquet"

    def to_arrow(self, columns: dict[str, object]) -> pa.Table:
        """The table of ``columns`` (one array or list per column, rows first: vectors ``(N, n)``,
        the BLM basis ``(N, k, 20)``, videos as relative path strings) in this config's schema."""
        missing = [column.name for column in self.columns if column.name not in columns]
        if missing:
            raise ValueError(f"{self.name} table: missing columns {missing}")
        schema = self.arrow_schema
        arrays = [_arrow_column(column.feature, columns[column.name], schema.field(column.name).type)
                  for column in self.columns]
        return pa.Table.from_arrays(arrays, schema=schema)


def _arrow_column(feature: object, values: object, kind: pa.DataType) -> pa.Array:
    if isinstance(feature, Video):
        return pa.array([{"bytes": None, "path": path} for path in values], type=kind)
    if isinstance(feature, List) and feature.length >= 0:
        return _fixed_lists(feature, np.asarray(values))
    if isinstance(feature, ClassLabel):
        return pa.array(np.asarray(values, dtype=np.int64), type=kind)
    return pa.array(values, type=kind, from_pandas=False)


def video_path(species: str, fish_id: str, name: str) -> str:
    """Where a fish's video lives, relative to the dataset root (POSIX separators)."""
    return f"{VIDEO_DIR}/{species}/{fish_id}/{name}"


def asset_folder(species: str, fish_id: str) -> str:
    """Where a fish's asset files live, relative to the dataset root."""
    return f"{ASSET_DIR}/{species}/{fish_id}"


def _fixed_lists(feature: List, values: np.ndarray) -> pa.Array:
    """Rows ``(N, n)`` (or ``(N, k, n)`` for a list of lists) as nested fixed-size Arrow lists."""
    if isinstance(feature.feature, List):
        inner = _fixed_lists(feature.feature, values.reshape((-1,) + values.shape[2:]))
        return pa.FixedSizeListArray.from_arrays(inner, feature.length)
    return pa.FixedSizeListArray.from_arrays(pa.array(values.astype(feature.feature.dtype).ravel()), feature.length)


def _vector(length: int) -> List:
    return List(Value("float32"), length=length)


def _fish_id() -> Column:
    return Column("fish_id", Value("string"), "", "`<species>_<NNN>`, e.g. `catfish_002`")


def provenance_columns() -> tuple[Column, ...]:
    """The ``fish`` config's columns saying where a fish's numbers came from: scales and raw files."""
    return (
        Column("top_px_per_m", Value("float64"), "px/m", "top-view scale at the fish used by the extraction"),
        Column("front_px_per_m", Value("float64"), "px/m", "front-view scale at the fish used by the extraction"),
        Column("calibration_source", Value("string"), "", "where the scales came from (release table, recording.json, ...)"),
        Column("calibration_flags", List(Value("string")), "", "caveats of the scales, e.g. `front_scale_estimated`"),
        Column("raw_top_video", Value("string"), "", "the raw top video the rows came from (release: relative to its root)"),
        Column("raw_top_sha256", Value("string"), "", "sha256 of that raw file"),
        Column("raw_front_video", Value("string"), "", "the raw front video the rows came from"),
        Column("raw_front_sha256", Value("string"), "", "sha256 of that raw file"),
        Column("published_asset", Value("string"), "", "the release's own Isaac asset of the fish (`data/usd_assets/...`; null: none)"),
        Column("reference_body_length_m", Value("float64"), "m",
               "the reference release's own length (`fish_sizes.json`), a cross-check only (null: none)"),
    )


def fish_config(n_modes: int) -> Config:
    """The ``fish`` config of a dataset whose BLMs have ``n_modes`` modes."""
    return Config(FISH, "one row per individual fish", (
        _fish_id(),
        Column("species", Value("string"), "", "snake_case species name"),
        Column("body_length_m", Value("float64"), "m", "standard length (snout to caudal-fin base)"),
        Column("size_source", Value("string"), "", "`front_view`, `top_view` or `species_median`"),
        Column("fps", Value("float64"), "Hz", "frame rate of the videos"),
        Column("n_frames", Value("int32"), "frames", "30 Hz frames in the `frames` config"),
        Column("n_clean", Value("int32"), "frames", "clean 30 Hz frames"),
        Column("top_video", Video(decode=False), "", "top-view MP4, path relative to the dataset root"),
        Column("front_video", Video(decode=False), "", "front-view MP4, path relative to the dataset root"),
        Column("blm_mean", _vector(N_STATIONS), "kappa*BL", "BLM mean curvature at the 20 stations"),
        Column("blm_components", List(_vector(N_STATIONS), length=n_modes), "",
               "BLM basis: orthonormal rows by decreasing explained variance"),
        Column("blm_explained_variance", _vector(n_modes), "", "fraction of the curvature variance per mode"),
        Column("blm_a_max", _vector(n_modes), "", "P99 |a| over the fish's clean frames"),
        Column("blm_delta_a_max", _vector(n_modes), "per 30 Hz step", "P99 |a_{t+1} - a_t| over consecutive clean frames"),
        Column("basis_source", Value("string"), "", "`own` or `species_pooled` (fewer than 100 clean frames)"),
        Column("dominant_freq_hz", Value("float64"), "Hz", "tail-beat frequency of the clean curvature (null: none)"),
        Column("swim_speed_bl_s", Value("float64"), "BL/s", "median speed over consecutive clean frames (null: none)"),
        Column("in_trajectory_following", Value("bool"), "", "one of the benchmark's Task 1 fish (two per species)"),
        Column("in_free_swimming", Value("bool"), "", "one of the benchmark's Task 2 fish (one per species)"),
        *provenance_columns(),
    ))


def frames_config(n_modes: int) -> Config:
    """The ``frames`` config of a dataset whose BLMs have ``n_modes`` modes."""
    return Config(FRAMES, "one row per 30 Hz frame per fish", (
        _fish_id(),
        Column("frame", Value("int32"), "30 Hz frame", "0-based; `t = frame / 30`"),
        Column("t", Value("float64"), "s", "time since the first video frame"),
        Column("x", Value("float64"), "m", "body-area centroid, tank frame (NaN where not measured)"),
        Column("y", Value("float64"), "m", "body-area centroid, tank frame"),
        Column("heading", Value("float64"), "rad", "midline direction tail to head, wrapped to [-pi, pi]"),
        Column("speed", Value("float64"), "m/s", "planar centroid speed"),
        Column("curvature", _vector(N_STATIONS), "kappa*BL", "signed curvature at the 20 stations, + = counter-clockwise"),
        Column("blm_coefficients", _vector(n_modes), "", "the frame in the fish's own BLM (NaN where not clean)"),
        Column("quality", ClassLabel(names=QUALITY_NAMES), "", "why the frame is (not) clean"),
        Column("clean", Value("bool"), "", "quality == ok: the frames to analyse"),
    ))


WINDOWS = Config(WINDOWS_CONFIG, "one row per benchmark episode start", (
    _fish_id(),
    Column("task", ClassLabel(names=list(TASKS)), "", "`trajectory_following` (Task 1) or `free_swimming` (Task 2)"),
    Column("episode", Value("int32"), "", "0-based episode index within the fish and task"),
    Column("start_frame", Value("int32"), "30 Hz frame", "first frame of the window in the `frames` config"),
    Column("end_frame", Value("int32"), "30 Hz frame", "one past the last frame"),
    Column("start_t", Value("float64"), "s", "time of the first frame"),
    Column("clean_fraction", Value("float32"), "", "fraction of the window's frames that are clean"),
))


PATH = "path"
"""Unit of a string column holding a file path relative to the dataset root (readers resolve it)."""


def _optional_path(name: str, meaning: str) -> Column:
    return Column(name, Value("string"), PATH, f"{meaning}, relative to the dataset root (null: no asset)")


ASSETS = Config(ASSETS_CONFIG, "one row per fish: its simulation asset and its stage-1 verification", (
    _fish_id(),
    _optional_path("skeleton", "skeleton.json: bones (canonical frame, m), masses, template, stage-1 report"),
    _optional_path("mjcf", "fish.xml: the MuJoCo model"),
    _optional_path("mesh", "mesh.glb: the skin for viewers"),
    _optional_path("calibration", "calibration.json: Phi, kappa*BL at the 20 stations per rad of each yaw hinge"),
    Column("phi_condition", Value("float64"), "", "condition number of the measured Phi (null: no asset)"),
    Column("phi_source", Value("string"), "", "`measured`, or `analytic` where the measured Phi is degenerate"),
    _optional_path("cpg_params", "cpg.json: the travelling wave fitted to the fish's curvature, and its bounds"),
    Column("cpg_frequency_hz", Value("float64"), "Hz", "the fitted wave's frequency (null: no asset)"),
    Column("template", Value("string"), "", "body-plan template the skeleton started from"),
    Column("n_bones", Value("int32"), "", "bones after structural completion"),
    Column("mass_kg", Value("float64"), "kg", "the mass rule: 1000 kg/m^3 x pi/6 x L x H x T"),
    Column("coverage", Value("float32"), "", "fraction of BL the bone chain spans"),
    Column("silhouette_iou", Value("float32"), "", "affine IoU of the mesh's side view with the canonical frame (null: none)"),
    Column("stage1_passed", Value("bool"), "", "containment and alignment checks passed"),
    Column("failures", List(Value("string")), "", "why stage 1 failed, or why there is no asset"),
))


def dataset_configs(n_modes: int, with_assets: bool = False) -> dict[str, Config]:
    """The tabular configs the build writes (``assets`` when an asset stage is installed)."""
    configs = (fish_config(n_modes), frames_config(n_modes), WINDOWS) + ((ASSETS,) if with_assets else ())
    return {config.name: config for config in configs}
