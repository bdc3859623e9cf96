"""Publishing a dataset folder on the Hugging Face hub (``v2sf-data push``).

A push is one commit of every file of a finished dataset folder except the build's own
hidden files (``.build/``, partial and lock files): the card, ``data/*.parquet`` and
``videos/``. :func:`push_operations` lists exactly what would be committed, so a push can
be checked without a network (``--dry-run``).
"""

from __future__ import annotations

import os
from pathlib import Path

from huggingface_hub import CommitOperationAdd, HfApi

from v2sf_data.build import is_built


def push_operations(folder: str | os.PathLike) -> list[CommitOperationAdd]:
    """The commit operations of a push of ``folder``: one upload per file, sorted by path in the repo."""
    folder = Path(folder)
    if not is_built(folder):
        raise ValueError(f"{folder}: not a finished dataset folder (no README.md card); run 'v2sf-data build' first")
    files = sorted(path for path in folder.rglob("*") if path.is_file()  # hidden: .build/, partial and lock files
                   and not any(part.startswith(".") for part in path.relative_to(folder).parts))
    return [CommitOperationAdd(path_in_repo=path.relative_to(folder).as_posix(), path_or_fileobj=str(path))
            for path in files]


def push(folder: str | os.PathLike, repo_id: str, private: bool = False, message: str | None = None,
         api: HfApi | None = None) -> str:
    """Create the dataset repo ``repo_id`` if needed and commit ``folder`` to it; returns the commit URL."""
    operations = push_operations(folder)
    api = api or HfApi()
    api.create_repo(repo_id, repo_type="dataset", private=private, exist_ok=True)
    info = api.create_commit(repo_id, operations=operations, repo_type="dataset",
                             commit_message=message or f"Upload {len(operations)} files with v2sf-data push")
    return info.commit_url
