"""The dataset on the Hugging Face hub: pull (all, only the tables, or some species' videos) and cache.

Downloads go through ``huggingface_hub.snapshot_download`` into its usual cache
(``HF_HUB_CACHE``), so a second pull of the same files is free and works offline. With
``HF_HUB_OFFLINE=1`` or no network, what is cached is used; if that is not enough the
error says what is cached and what is missing.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from huggingface_hub import scan_cache_dir, snapshot_download
from huggingface_hub.errors import (CacheNotFound, HFValidationError, LocalEntryNotFoundError, RepositoryNotFoundError,
                                    RevisionNotFoundError)

from v2sf_data.schema import CARD_FILE, DATA_DIR, VIDEO_DIR

DEFAULT_REPO_ID = "video2swimfish/video2swimfish-dataset"
"""The public release of the 120 real fish (``source="hub"``)."""
TABLE_PATTERNS: tuple[str, ...] = (CARD_FILE, f"{DATA_DIR}/*.parquet")
"""What a pull always fetches: the card and every config's table."""
RAW_RELEASE_VIDEOS = "data/raw_videos"
"""Where the public release keeps its raw videos, one folder per species (the file names
inside are not known here): ``pull(patterns=raw_video_patterns(["brown_trout"]))``."""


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
         patterns: Sequence[str] = (), cache_dir: str | os.PathLike | None = None) -> Path:
    """Download (or find in the cache) the dataset ``repo_id``; returns its local snapshot folder.

    Always the card and the tables; ``videos=True`` adds every video of a built dataset, a
    list of species names only theirs; ``patterns`` adds any other files (allow patterns,
    e.g. :func:`raw_video_patterns` for the public release's raw videos).
    """
    wanted = list(TABLE_PATTERNS)
    if videos:
        wanted += video_patterns(None if videos is True else list(videos))
    patterns = wanted + list(patterns)
    try:
        folder = Path(snapshot_download(repo_id, repo_type="dataset", revision=revision, allow_patterns=patterns,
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
    if not (folder / CARD_FILE).is_file():
        raise _not_available(repo_id, patterns, cache_dir, f"the snapshot has no {CARD_FILE}")
    missing = [pattern for pattern in patterns[len(TABLE_PATTERNS):] if not any(folder.glob(pattern))]
    if missing:  # offline, the cached snapshot is returned whatever it holds
        raise _not_available(repo_id, patterns, cache_dir, f"no files match {', '.join(missing)} in the snapshot")
    return folder
