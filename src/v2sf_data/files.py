"""Writing files so that an interruption never leaves one that looks finished.

Everything is written to a hidden ``.<name>.partial`` beside its target and renamed into
place when complete (``os.replace`` is atomic on one file system).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def partial_path(path: str | os.PathLike) -> Path:
    """The temporary name ``.<name>.partial`` a file is written under before it is renamed to ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}.partial")


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (as UTF-8) to ``path`` through its partial name and a rename."""
    partial = partial_path(path)
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, path)


def write_parquet_atomic(path: str | os.PathLike, table: pa.Table) -> None:
    """Write a pyarrow ``table`` as Parquet at ``path`` through its partial name and a rename."""
    partial = partial_path(path)
    pq.write_table(table, partial)
    os.replace(partial, path)


def copy_file_atomic(source: str | os.PathLike, path: str | os.PathLike) -> None:
    """Copy the file ``source`` to ``path`` through its partial name and a rename."""
    partial = partial_path(path)
    shutil.copyfile(source, partial)
    os.replace(partial, path)


def save_npz_atomic(path: str | os.PathLike, arrays: Mapping[str, object]) -> None:
    """Write ``arrays`` as a compressed ``.npz`` at ``path`` through its partial name and a rename."""
    partial = partial_path(path)
    with open(partial, "wb") as file:
        np.savez_compressed(file, **{name: np.asarray(value) for name, value in arrays.items()})
    os.replace(partial, path)


def load_npz(path: str | os.PathLike, names: Iterable[str], kind: str) -> dict[str, np.ndarray]:
    """The arrays ``names`` of the ``.npz`` at ``path``; ``ValueError`` naming the ``kind`` of file if any is missing."""
    names = list(names)
    with np.load(path) as archive:
        missing = [name for name in names if name not in archive]
        if missing:
            raise ValueError(f"{path}: not a {kind} file, missing {missing}")
        return {name: archive[name] for name in names}
