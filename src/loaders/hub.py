"""The dataset on the Hugging Face hub: pull (all, only the tables, or some species' videos) and cache.

Downloads go through ``huggingface_hub.snapshot_download`` into its usual cache
(``HF_HUB_CACHE``), so a second pull of the same files is free and works offline. With
``HF_HUB_OFFLINE=1`` or no network, what is cached is used; if that is not enough the
error says what is cached and what is missing.

The public release holds raw videos, not tables: ``pull(species=..., fish=...)`` (and
``source="hub"``, the whole release) fetches only the selected raw videos and builds them,
once, into ``$V2SF_HOME/release/`` (:func:`v2sf_data.build.build_release`; a file lock
lets concurrent callers share one build, a killed build resumes).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

from filelock import FileLock
from huggingface_hub import scan_cache_dir, snapshot_download
from huggingface_hub.errors import (CacheNotFound, HFValidationError, LocalEntryNotFoundError, RepositoryNotFoundError,
                                    RevisionNotFoundError)

from v2sf_data.contracts import SPECIES, parse_fish_id
from v2sf_data.release import RAW_VIDEO_DIR, RELEASE_CACHE_DIR, RELEASE_REPO_ID, SIZES_FILE, VIEWS, release_video_name
from v2sf_data.schema import CARD_FILE, DATA_DIR, VIDEO_DIR

DEFAULT_REPO_ID = RELEASE_REPO_ID
"""The public release of the 120 real fish (``source="hub"``)."""
TABLE_PATTERNS: tuple[str, ...] = (CARD_FILE, f"{DATA_DIR}/*.parquet")
"""What a pull always fetches: the card and every config's table."""
RAW_RELEASE_VIDEOS = RAW_VIDEO_DIR
"""Where the public release keeps its raw videos, one folder per species:
``pull(patterns=raw_video_patterns(["brown_trout"]))``."""


class HubError(ValueError):
    """A pull that cannot be served; the message says what is cached and what to do."""


def video_patterns(species: Sequence[str] | None = None) -> list[str]:
    """Allow patterns for the videos of ``species`` (all species when None)."""
    return [f"{VIDEO_DIR}/{name}/**" for name in species] if species else [f"{VIDEO_DIR}/**"]


def raw_video_patterns(species: Sequence[str] | None = None) -> list[str]:
    """Allow patterns for the public release's raw videos of ``species`` (all when None)."""
    return [f"{RAW_RELEASE_VIDEOS}/{name}/**" for name in species] if species else [f"{RAW_RELEASE_VIDEOS}/**"]


def _cached_files(repo_id: str, cache_dir: str | os.PathLike | None) -> list[str]:
    try:
        cache = scan_cache_dir(cache_dir)
    except CacheNotFound:
        return []
    files = {str(file.file_path.relative_to(revision.snapshot_path))
             for repo in cache.repos if repo.repo_id == repo_id and repo.repo_type == "dataset"
             for revision in repo.revisions for file in revision.files}
    return sorted(files)


def _not_available(repo_id: str, patterns: list[str], cache_dir: str | os.PathLike | None, why: str) -> HubError:
    cached = _cached_files(repo_id, cache_dir)
    shown = ", ".join(cached[:8]) + (f" and {len(cached) - 8} more" if len(cached) > 8 else "")
    return HubError(
        f"{repo_id}: {why}. Cached: {shown or 'nothing'}. Wanted: {', '.join(patterns)}. "
        "Connect once (unset HF_HUB_OFFLINE) to download them, or pass a local dataset folder as the source.")


def pull(repo_id: str = DEFAULT_REPO_ID, revision: str | None = None, videos: bool | Sequence[str] = False,
         patterns: Sequence[str] = (), cache_dir: str | os.PathLike | None = None,
         species: Sequence[str] | None = None, fish: Sequence[str] | None = None) -> Path:
    """Download (or find in the cache) the dataset ``repo_id``; returns its local snapshot folder.

    Always the card and the tables; ``videos=True`` adds every video of a built dataset, a
    list of species names only theirs; ``patterns`` adds any other files (allow patterns,
    e.g. :func:`raw_video_patterns` for the public release's raw videos).
    With ``species`` or ``fish`` (ids like ``catfish_002``), ``repo_id`` is a release of raw
    videos: only those fish are fetched and built (:func:`pull_release`); returns the built
    dataset folder.
    """
    if species or fish:
        return pull_release(species, fish, repo_id, revision, cache_dir)
    wanted = list(TABLE_PATTERNS)
    if videos:
        wanted += video_patterns(None if videos is True else list(videos))
    patterns = wanted + list(patterns)
    folder = _snapshot(repo_id, revision, patterns, cache_dir)
    if not (folder / CARD_FILE).is_file():
        raise _not_available(repo_id, patterns, cache_dir, f"the snapshot has no {CARD_FILE}")
    missing = [pattern for pattern in patterns[len(TABLE_PATTERNS):] if not any(folder.glob(pattern))]
    if missing:  # offline, the cached snapshot is returned whatever it holds
        raise _not_available(repo_id, patterns, cache_dir, f"no files match {', '.join(missing)} in the snapshot")
    return folder


RELEASE_HOME = RELEASE_CACHE_DIR
"""``$V2SF_HOME/release/<repo>/<commit>/<selection>/dataset``: datasets built from the release."""


def release_patterns(species: Sequence[str] | None = None, fish: Sequence[str] | None = None) -> list[str]:
    """Allow patterns for the release's card and the raw videos of ``fish`` ids, else of ``species``,
    else all (each species' :data:`~v2sf_data.release.SIZES_FILE` with them)."""
    patterns = [CARD_FILE]
    if fish:
        for fish_id in fish:
            name, number = parse_fish_id(fish_id)
            patterns += [f"{RAW_VIDEO_DIR}/{name}/{release_video_name(view, number)}" for view in VIEWS]
        names = sorted({parse_fish_id(fish_id)[0] for fish_id in fish})
    else:
        names = list(species or ())
        patterns += [f"{RAW_VIDEO_DIR}/{name}/*.mp4" for name in names] if names else [f"{RAW_VIDEO_DIR}/**"]
    return patterns + [f"{RAW_VIDEO_DIR}/{name}/{SIZES_FILE}" for name in names]


def _selection_name(species: Sequence[str] | None, fish: Sequence[str] | None) -> str:
    """A folder name for one selection of fish (``all``, ``catfish+bluegill``, or a hash of many ids)."""
    if fish:
        ids = sorted(set(fish))
        return ("fish-" + "+".join(ids)) if len(ids) <= 4 else "fish-" + hashlib.sha1(",".join(ids).encode()).hexdigest()[:12]
    return "+".join(sorted(set(species))) if species else "all"


def pull_release(species: Sequence[str] | None = None, fish: Sequence[str] | None = None,
                 repo_id: str = DEFAULT_REPO_ID, revision: str | None = None,
                 cache_dir: str | os.PathLike | None = None, home: str | os.PathLike | None = None,
                 workers: int | None = None, progress: bool = True) -> Path:
    """Fetch the selected fish's raw videos of the release ``repo_id`` and build them once into
    ``home`` (default ``$V2SF_HOME``); returns the built dataset folder.

    Offline, the cache serves; when it lacks a selected fish the :class:`HubError` lists what
    is cached and what is missing. Bad input in the release (an unpaired view, ...) is left out
    of the dataset and named in its card; see :func:`v2sf_data.build.build_release`.
    """
    from v2sf_data.build import build_release, is_built  # heavy (extraction): only when building
    from v2sf_data.embedded import v2sf_home

    for name in species or ():
        if name not in SPECIES:
            raise ValueError(f"unknown species {name!r}; the release has {', '.join(SPECIES)}")
    patterns = release_patterns(species, fish)
    snapshot = _release_snapshot(repo_id, revision, patterns, cache_dir, fish)
    root = Path(home or v2sf_home()) / RELEASE_HOME / repo_id.replace("/", "--") / snapshot.name / \
        _selection_name(species, fish)
    dataset = root / "dataset"
    if is_built(dataset):
        return dataset
    root.mkdir(parents=True, exist_ok=True)
    with FileLock(str(root / ".lock")):  # concurrent callers wait for one build and reuse it
        if not is_built(dataset):
            build_release(snapshot, dataset, species, fish, workers=workers, progress=progress)
    return dataset


def _snapshot(repo_id: str, revision: str | None, patterns: list[str], cache_dir: str | os.PathLike | None) -> Path:
    """``snapshot_download`` of ``patterns``, each way it can fail turned into one :class:`HubError`."""
    try:
        return Path(snapshot_download(repo_id, repo_type="dataset", revision=revision, allow_patterns=patterns,
                                      cache_dir=cache_dir))
    except LocalEntryNotFoundError:
        offline = os.environ.get("HF_HUB_OFFLINE", "").lower() in {"1", "true", "yes", "on"}
        raise _not_available(repo_id, patterns, cache_dir, "offline (HF_HUB_OFFLINE is set)" if offline
                             else "the hub cannot be reached and the files are not cached") from None
    except RepositoryNotFoundError:
        raise HubError(f"{repo_id}: no such dataset on the hub (or it is private: log in with `hf auth login`)") from None
    except RevisionNotFoundError:
        raise HubError(f"{repo_id}: no revision {revision!r}") from None
    except HFValidationError as exc:
        raise HubError(f"{repo_id!r} is not a hub repo id of the form owner/name ({exc})") from None


def _release_snapshot(repo_id: str, revision: str | None, patterns: list[str], cache_dir: str | os.PathLike | None,
                      fish: Sequence[str] | None) -> Path:
    """The snapshot folder holding ``patterns``; :class:`HubError` naming what is cached and missing."""
    folder = _snapshot(repo_id, revision, patterns, cache_dir)
    videos = [pattern for pattern in patterns if pattern.startswith(RAW_VIDEO_DIR) and not pattern.endswith(SIZES_FILE)]
    missing = [pattern for pattern in videos if not any(folder.glob(pattern))]
    if missing:  # offline, the cached snapshot is returned whatever it holds
        raise _not_available(repo_id, patterns, cache_dir, f"missing {', '.join(missing)}")
    return folder
