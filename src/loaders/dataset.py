"""``load(config, source)``: a config of the dataset as a typed ``datasets.Dataset``.

``source`` is a local dataset folder (``v2sf-data build``), a hub repo id (``owner/name``,
or ``"hub"`` for the public release), or None for the embedded default (the mini
synthetic set, built once into ``V2SF_HOME``). Video columns come back with absolute
paths, ready for :func:`loaders.open_video`.

How a folder is read: the configs and their files come from the card's YAML (``configs``)
when it lists them, else from ``data/<config>.parquet``, and are read by absolute path
with the ``parquet`` builder (features from each file's own metadata); the ``video2swimfish`` block of
the card says which layout version built it. A folder without that block (a dataset not
made by ``v2sf-data build``, such as the real release if its layout differs) is read the
same way with a warning; a config it lacks is an error listing those it has.
"""

from __future__ import annotations


import os
import re
import warnings
from pathlib import Path

import datasets
import pyarrow.parquet as pq

from loaders.hub import DEFAULT_REPO_ID, RAW_RELEASE_VIDEOS, HubError, pull, pull_release
from loaders.records import FishRecord
from v2sf_data.argparsing import did_you_mean
from v2sf_data.card import CARD_KEY, card_metadata
from v2sf_data.contracts import TASKS
from v2sf_data.schema import ASSETS, BUILD_DIR, CARD_FILE, CONFIG_NAMES, DATA_DIR, FISH, PATH, SCHEMA_VERSION

HUB = "hub"
"""``source="hub"``: the public release :data:`loaders.hub.DEFAULT_REPO_ID`."""
_REPO_ID = re.compile(r"^[\w.-]+/[\w.-]+$")
KNOWN_CONFIGS = {ASSETS.name: ASSETS}
"""Configs whose string path columns are resolved (their layout does not depend on the BLM modes)."""


def dataset_root(source: str | os.PathLike | None = None) -> Path:
    """The local folder of ``source`` (pulling the tables from the hub, or building the embedded default)."""
    if source is None:
        from v2sf_data.embedded import embedded_dataset  # heavy (synthesis, extraction): only when needed

        return embedded_dataset()
    if str(source) == HUB:  # the release's raw videos, built once (all 120 fish; pull(species=...) for fewer)
        return pull_release(repo_id=DEFAULT_REPO_ID)
    path = Path(source).expanduser()
    if path.exists():
        return _check_folder(path)
    if _REPO_ID.match(str(source)) and not str(source).startswith((".", "/", "~")):
        try:
            return pull(str(source))
        except HubError as exc:
            raise HubError(f"no dataset folder {source} here; as a hub repo id: {exc}") from None
    raise ValueError(f"{source}: no such dataset folder, and not a hub repo id of the form owner/name")


def _check_folder(path: Path) -> Path:
    if not path.is_dir():
        raise ValueError(f"{path}: not a folder; pass a dataset folder made by 'v2sf-data build'")
    if not (path / CARD_FILE).is_file():
        if (path / BUILD_DIR).is_dir():
            raise ValueError(f"{path}: the build of this dataset did not finish (no {CARD_FILE}); "
                             "run 'v2sf-data build' again to complete it")
        raise ValueError(f"{path}: no {CARD_FILE}; not a dataset folder (make one with 'v2sf-data build')")
    return path


def _config_files(root: Path) -> dict[str, list[str]]:
    """Each config's data files (relative to ``root``): as the card lists them, else the default
    layout's ``data/<config>.parquet``."""
    metadata = card_metadata((root / CARD_FILE).read_text())
    facts = metadata.get(CARD_KEY)
    if facts is None:
        warnings.warn(f"{root}: the card has no '{CARD_KEY}' block, so this dataset was not made by "
                      "'v2sf-data build'; reading it as one, columns may differ", stacklevel=3)
    elif str(facts.get("schema_version", "")).split(".")[0] != SCHEMA_VERSION.split(".")[0]:
        raise ValueError(f"{root}: dataset layout version {facts.get('schema_version')!r}, this video2swimfish "
                         f"reads version {SCHEMA_VERSION}; update video2swimfish or rebuild the dataset")
    listed = {}
    for config in metadata.get("configs") or []:
        paths = [entry["path"] for entry in config.get("data_files", []) if isinstance(entry, dict)]
        listed[config["config_name"]] = [path for entry in paths for path in ([entry] if isinstance(entry, str) else entry)]
    if listed:
        return listed
    return {name: [f"{DATA_DIR}/{name}.parquet"] for name in CONFIG_NAMES
            if (root / DATA_DIR / f"{name}.parquet").is_file()}


def _resolve_paths(dataset: datasets.Dataset, root: Path, config: str) -> datasets.Dataset:
    """Video columns and the schema's path columns made absolute against the dataset root."""
    videos = [name for name, feature in dataset.features.items() if isinstance(feature, datasets.Video)]
    declared = KNOWN_CONFIGS.get(config)
    paths = [c.name for c in declared.columns if c.unit == PATH and c.name in dataset.column_names] if declared else []
    if not videos and not paths:
        return dataset

    def absolute(batch: dict[str, list]) -> dict[str, list]:
        resolved = {name: [{"bytes": value["bytes"], "path": str(root / value["path"])} if value and value["path"] else value
                           for value in batch[name]] for name in videos}
        resolved.update({name: [str(root / value) if value else value for value in batch[name]] for name in paths})
        return resolved

    return dataset.map(absolute, batched=True, desc="resolving file paths")


def load(config: str, source: str | os.PathLike | None = None, split: str = "train") -> datasets.Dataset:
    """The ``config`` table (``fish``, ``frames``, ``windows``, ``assets``) of ``source`` as a ``datasets.Dataset``."""
    root = dataset_root(source)
    files = _config_files(root)
    if config not in files:
        hint = "" if files else (
            " (no YAML configs and no data/<config>.parquet: a folder of raw files, such as the public release's "
            f"{RAW_RELEASE_VIDEOS}/<species>/; make tables from recordings with 'v2sf-data build')")
        raise ValueError(f"{root}: no config {config!r}; this dataset has {', '.join(sorted(files)) or 'none'}{hint}")
    for relative in files[config]:
        path = root / relative
        if not path.is_file():
            raise ValueError(f"{path}: the {config} table is missing; rebuild the dataset or pull it again")
        try:
            pq.read_metadata(path)
        except Exception as exc:  # pyarrow raises several kinds for a damaged file  # noqa: BLE001
            raise ValueError(f"{path}: not a readable Parquet file ({exc}); rebuild the dataset or pull it again") from None
    # The files by absolute path: `load_dataset(folder, config)` keys its cache on the folder's name and
    # the card's relative file names only, so two dataset folders of one name (every build's `dataset`)
    # would be served each other's rows. The features come from each Parquet file's own metadata.
    dataset = datasets.load_dataset("parquet", data_files={split: [str(root / f) for f in files[config]]}, split=split)
    return _resolve_paths(dataset, root, config)


def list_fish(species: str | None = None, source: str | os.PathLike | None = None, task: str | None = None) -> list[FishRecord]:
    """Every fish of ``source`` (of one ``species``, or in one task's benchmark set), as typed records."""
    rows = load(FISH, source).with_format("numpy")
    records = [FishRecord.from_row(row) for row in rows]
    if species is not None:
        known = sorted({record.species for record in records})
        if species not in known:
            raise ValueError(f"no fish of species {species!r}; the dataset has {', '.join(known)}")
        records = [record for record in records if record.species == species]
    if task is not None:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        records = [record for record in records if getattr(record, f"in_{task}")]
    return records


MAX_LISTED = 20
"""Fish ids an error lists at most."""


def fish_record(fish_id: str, source: str | os.PathLike | None = None) -> FishRecord:
    """The record of one fish."""
    records = list_fish(source=source)
    for record in records:
        if record.fish_id == fish_id:
            return record
    known = [record.fish_id for record in records]
    listed = ", ".join(known[:MAX_LISTED]) + (f", ... ({len(known)} in all)" if len(known) > MAX_LISTED else "")
    raise ValueError(f"no fish {fish_id!r} in the dataset; {did_you_mean(fish_id, known)}(fish: {listed})")
