"""The embedded default dataset: the mini synthetic set, made and built once into the user cache.

``embedded_dataset()`` returns the folder of the built default dataset under
``V2SF_HOME`` (default: the platform's user cache folder, e.g. ``~/.cache/video2swimfish``),
making it on first use: synthesise the recordings (``MINI_SET``), then ``build_dataset``,
with progress bars. A file lock lets concurrent first calls from several processes share
one build: the first builds, the others wait and reuse it. A killed build resumes (both
stages skip what is finished); nothing half-written ever looks finished. A dataset whose
card records other code (:mod:`v2sf_data.manifest`: the toolkit's or a stage's version
changed) is made again, once, under the same lock; the recordings are reused unless the
generator changed (their folder is named by its version).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import platformdirs
from filelock import FileLock, Timeout

from v2sf_data.build import build_dataset, is_built
from v2sf_data.contracts import SPECIES
from v2sf_data.manifest import changed_stages, recorded_manifest
from v2sf_data.synth import MINI_SET, SynthSettings, synthesize_set
from v2sf_data.synth.generate import GENERATOR_VERSION

EMBEDDED_DIR = "embedded"
"""Under ``V2SF_HOME``: one folder per synthetic set (its recordings and dataset)."""
DATASET_DIR = "dataset"
RECORDINGS_DIR = "recordings"
LOCK_FILE = ".lock"
HOME_ENV = "V2SF_HOME"
"""Environment variable naming the folder where video2swimfish keeps its data (caches, results)."""


def v2sf_home() -> Path:
    """``$V2SF_HOME``, or the platform's user cache folder for video2swimfish."""
    return Path(os.environ.get(HOME_ENV) or platformdirs.user_cache_dir("video2swimfish", appauthor=False))


def embedded_root(settings: SynthSettings = MINI_SET, home: str | os.PathLike | None = None,
                  species: tuple[str, ...] = SPECIES) -> Path:
    """The folder holding the recordings and the dataset of one synthetic set (named by what makes it)."""
    name = f"synth-{GENERATOR_VERSION}-{settings.fish_per_species}x{settings.seconds:g}s-scale{settings.scale:.4g}-seed{settings.seed}"
    if tuple(species) != SPECIES:
        name += "-" + "-".join(species)
    return Path(home or v2sf_home()) / EMBEDDED_DIR / name


def embedded_dataset(settings: SynthSettings = MINI_SET, home: str | os.PathLike | None = None,
                     species: tuple[str, ...] = SPECIES, workers: int | None = None, progress: bool = True) -> Path:
    """The built dataset folder of ``settings`` (default: the mini set of every species), made on first use."""
    root = embedded_root(settings, home, species)
    dataset = root / DATASET_DIR
    if is_built(dataset) and not changed_stages(recorded_manifest(dataset)):
        return dataset
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the data folder {root}: {exc.strerror or exc}; "
                         f"set {HOME_ENV} to a writable folder") from None
    lock = FileLock(str(root / LOCK_FILE))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        print(f"another process is building the default dataset in {root}; waiting for it", file=sys.stderr)
        lock.acquire()
    try:
        changed = changed_stages(recorded_manifest(dataset)) if is_built(dataset) else []
        if changed:  # built by other code: made again, once (the lock holder rebuilds, the others find it current)
            print(f"the default dataset in {root} was made by other code ({', '.join(changed)} changed); "
                  "making it again", file=sys.stderr)
            shutil.rmtree(dataset)
        if not is_built(dataset):
            if progress:
                print(f"making the default dataset (once) in {root}", file=sys.stderr)
            recordings = synthesize_set(root / RECORDINGS_DIR, settings, species, workers=workers, progress=progress)
            build_dataset(recordings, dataset, workers=workers, progress=progress)
    finally:
        lock.release()
    return dataset
