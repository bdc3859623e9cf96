"""What video2swimfish keeps under ``V2SF_HOME`` as a cache, and clearing it (``v2sf-data cache``).

The caches are the embedded synthetic sets (``embedded/<set>/``: recordings, and the built
dataset with its extraction cache and simulation assets) and the datasets built from the public
release (``release/<repo>/<commit>/<selection>/``; the raw videos stay in the Hugging Face
cache, which ``hf cache`` manages). Each is current when its dataset's
card records the running code's build manifest (:mod:`v2sf_data.manifest`). Results
(``results/``) are not a cache and are never cleared here.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from filelock import FileLock, Timeout

from v2sf_data.build import is_built
from v2sf_data.embedded import DATASET_DIR, EMBEDDED_DIR, LOCK_FILE, v2sf_home
from v2sf_data.manifest import changed_stages, recorded_manifest
from v2sf_data.release import RELEASE_CACHE_DIR


@dataclass(frozen=True)
class CachedSet:
    """One embedded set under ``V2SF_HOME/embedded``, or one release build under ``V2SF_HOME/release``."""

    root: Path
    size_bytes: int
    built: bool
    changed: tuple[str, ...]
    """What differs from the running code (toolkit, stage names); empty when current."""
    name: str = ""
    """How it is shown (default: the folder's name): ``release/<repo>/<commit>/<selection>`` for a release build."""

    @property
    def current(self) -> bool:
        return self.built and not self.changed

    def describe(self) -> str:
        """One line: name, size, and whether it is current (and if not, why)."""
        state = ("current" if self.current else f"stale ({', '.join(self.changed)} changed)" if self.built
                 else "not built (unfinished or failed)")
        return f"{self.name or self.root.name}: {self.size_bytes / 1e6:.1f} MB, {state}"


def folder_bytes(folder: Path) -> int:
    """Bytes of the files under ``folder`` (links not followed)."""
    return sum(path.stat().st_size for path in folder.rglob("*") if path.is_file() and not path.is_symlink())


def cached_sets(home: str | os.PathLike | None = None) -> list[CachedSet]:
    """Every embedded set, then every release build, under ``home`` (default: ``V2SF_HOME``), by name."""
    home = Path(home or v2sf_home())
    roots = [(root, "") for root in sorted(path for path in (home / EMBEDDED_DIR).glob("*") if path.is_dir())]
    roots += [(root, root.relative_to(home).as_posix())  # <repo>/<commit>/<selection>
              for root in sorted(path for path in (home / RELEASE_CACHE_DIR).glob("*/*/*") if path.is_dir())]
    found = []
    for root, name in roots:
        dataset = root / DATASET_DIR
        built = is_built(dataset)
        changed = tuple(changed_stages(recorded_manifest(dataset))) if built else ()
        found.append(CachedSet(root, folder_bytes(root), built, changed, name))
    return found


def clear(entries: list[CachedSet]) -> tuple[list[CachedSet], list[str]]:
    """Remove ``entries`` (each under its lock); returns those removed and why others were kept."""
    removed, kept = [], []
    for entry in entries:
        lock = FileLock(str(entry.root / LOCK_FILE))
        try:
            lock.acquire(timeout=0)
        except Timeout:
            kept.append(f"{entry.name or entry.root.name}: in use by another process (building or reading); left as it is")
            continue
        try:
            for child in entry.root.iterdir():
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child)
                elif child.name != LOCK_FILE:
                    child.unlink()
        finally:
            lock.release()
        shutil.rmtree(entry.root, ignore_errors=True)
        if entry.name:  # a release build: its commit and repo folders go too once empty
            for parent in (entry.root.parent, entry.root.parent.parent):
                try:
                    parent.rmdir()
                except OSError:
                    break
        removed.append(entry)
    return removed, kept
