"""Shared fixtures: a tiny synthetic set and its built dataset, made once per test session.

Every test runs offline and away from the user's caches: the Hugging Face caches and
``V2SF_HOME`` point into a temporary folder (set before ``datasets`` is imported).
"""

import os
import tempfile
from pathlib import Path

_SESSION_HOME = Path(tempfile.mkdtemp(prefix="v2sf-tests-"))
os.environ["HF_HOME"] = str(_SESSION_HOME / "hf")
os.environ["HF_DATASETS_CACHE"] = str(_SESSION_HOME / "hf" / "datasets")
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["V2SF_HOME"] = str(_SESSION_HOME / "v2sf")

import pytest  # noqa: E402

from v2sf_data.synth import SynthSettings, synthesize_set  # noqa: E402

TINY_SET = SynthSettings(fish_per_species=2, seconds=6.0, scale=0.25, seed=3)
"""Two species, two fish each, 6 s: enough for own BLMs (>= 100 clean frames) and Task 2 starts."""
TINY_SPECIES = ("bluegill", "catfish")


@pytest.fixture(scope="session")
def tiny_recordings(tmp_path_factory) -> list[Path]:
    return synthesize_set(tmp_path_factory.mktemp("tiny-recordings"), TINY_SET, TINY_SPECIES, progress=False)


@pytest.fixture(scope="session")
def tiny_dataset(tiny_recordings, tmp_path_factory) -> Path:
    from v2sf_data.build import build_dataset

    out = tmp_path_factory.mktemp("tiny") / "dataset"
    build_dataset(tiny_recordings, out, progress=False)
    return out
