"""The build manifest: which code made a dataset, so caches are rebuilt when it changes.

A manifest is the toolkit's version and a version per build stage (``synth``,
``extraction``, ``blm``, ``episodes``, and those of stages other packages add, such as
``assets``: the ``video2swimfish.stage_versions`` entry points). Each stage's version is
a constant beside its code, bumped when a change alters what the stage writes. The dataset
card records the manifest it was built with (``video2swimfish.build_manifest``); the
embedded default is rebuilt when its card's manifest differs from the running code's.
"""

from __future__ import annotations

import os
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from v2sf_data.argparsing import package_version
from v2sf_data.behavior.extract import EXTRACTION_VERSION
from v2sf_data.blm import BLM_VERSION
from v2sf_data.episodes import EPISODES_VERSION
from v2sf_data.schema import CARD_FILE
from v2sf_data.synth.generate import GENERATOR_VERSION

MANIFEST_KEY = "build_manifest"
"""Its key in the card's ``video2swimfish`` YAML block."""
STAGE_VERSION_GROUP = "video2swimfish.stage_versions"
"""Entry points naming the version constant of a stage another package adds (``assets``)."""
TOOLKIT = "toolkit"


def build_manifest() -> dict[str, Any]:
    """The running code's manifest: ``{"toolkit_version": ..., "stages": {stage: version}}``."""
    stages = {"synth": GENERATOR_VERSION, "extraction": EXTRACTION_VERSION, "blm": BLM_VERSION,
              "episodes": EPISODES_VERSION}
    stages |= {entry.name: str(entry.load()) for entry in entry_points(group=STAGE_VERSION_GROUP)}
    return {"toolkit_version": package_version(), "stages": dict(sorted(stages.items()))}


def recorded_manifest(dataset: str | os.PathLike) -> dict[str, Any] | None:
    """The manifest in the card of the built ``dataset`` folder (None: no card, or built before manifests)."""
    from v2sf_data.card import CARD_KEY, card_metadata

    card = Path(dataset) / CARD_FILE
    if not card.is_file():
        return None
    manifest = (card_metadata(card.read_text(encoding="utf-8")).get(CARD_KEY) or {}).get(MANIFEST_KEY)
    return manifest if isinstance(manifest, dict) else None


def changed_stages(recorded: dict[str, Any] | None, current: dict[str, Any] | None = None) -> list[str]:
    """What differs between a ``recorded`` manifest and ``current`` (default: the running code's): stage names,
    and ``toolkit``; every stage when nothing was recorded."""
    current = current or build_manifest()
    if recorded is None:
        return [TOOLKIT, *current["stages"]]
    changed = [TOOLKIT] if recorded.get("toolkit_version") != current["toolkit_version"] else []
    stages = recorded.get("stages") or {}
    return changed + [stage for stage, version in current["stages"].items() if str(stages.get(stage)) != version]
