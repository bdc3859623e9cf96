"""The stages other packages add to ``v2sf-data build``, each filling one config of the schema.

``v2sf_data`` may not import the packages that build on it, so a stage is found through
the ``video2swimfish.build_stages`` entry point group (``v2sf_sim`` registers the
``assets`` stage in ``pyproject.toml``). A stage is an object with the schema
:class:`~v2sf_data.schema.Config` it fills and a per-fish ``row``; its rows must have
exactly that config's columns. :func:`registered_stages` loads every registered stage and
fails when one the benchmark needs (``STAGE_CONFIGS``) is missing, as it is for a source
tree put on ``PYTHONPATH`` without installing its entry points.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Protocol, runtime_checkable

from v2sf_data.schema import ASSETS_CONFIG, Config

STAGE_GROUP = "video2swimfish.build_stages"
STAGE_CONFIGS: tuple[str, ...] = (ASSETS_CONFIG,)
"""The configs of a complete benchmark dataset that stages of other packages fill."""


class StageError(ValueError):
    """A stage that is missing, malformed, or returned a row that does not fit its config."""


@runtime_checkable
class BuildStage(Protocol):
    """A per-fish stage of the build."""

    config: Config
    """The schema config its rows fill."""

    def row(self, extraction_dir: Path, dataset_root: Path, species: str, fish_id: str) -> Mapping[str, object]:
        """The fish's row of :attr:`config` (files it writes go under ``dataset_root``)."""


def registered_stages(required: Sequence[str] = STAGE_CONFIGS) -> tuple[BuildStage, ...]:
    """Every stage registered in ``video2swimfish.build_stages``; a ``StageError`` when one of ``required`` is not."""
    stages = []
    for entry in entry_points(group=STAGE_GROUP):
        stage = entry.load()
        if not isinstance(stage, BuildStage) or stage.config.name != entry.name:
            raise StageError(f"build stage {entry.name!r} ({entry.value}) is not a BuildStage filling the {entry.name!r} "
                             "config; fix the package that registers it")
        stages.append(stage)
    missing = [name for name in required if name not in {stage.config.name for stage in stages}]
    if missing:
        raise StageError(f"no build stage fills the {', '.join(missing)} config(s): the entry points of video2swimfish "
                         "are not installed (a source tree on PYTHONPATH has none); run `pip install -e .` in it, "
                         "or build with stages=() for a dataset without them")
    return tuple(stages)


def stage_columns(stage: BuildStage, rows: Sequence[Mapping[str, object]], fish_ids: Sequence[str]) -> dict[str, list]:
    """The config's table from one row per fish (``fish_ids`` name the rows in errors)."""
    names = [column.name for column in stage.config.columns]
    for fish_id, row in zip(fish_ids, rows):
        if set(row) != set(names):
            missing, extra = [n for n in names if n not in row], [n for n in row if n not in names]
            raise StageError(f"the {stage.config.name} stage's row of {fish_id} does not fit the schema "
                             f"(missing {missing}, unknown {extra}); fix the stage")
    return {name: [row[name] for row in rows] for name in names}
