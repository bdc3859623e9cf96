"""The results store: a folder of result files, one per submission run, never overwritten.

File names are ``<policy sha256[:16]>-<content sha256[:16]>.json``: the policy hash
groups the runs of one policy, the content hash (of the whole canonical text) makes the
name unique, so two different results can never share a file and writing the same
result twice writes the same bytes under the same name.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import secrets
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from v2sf_eval.results.schema import migrate_result, validate_result

RESULT_SUFFIX = ".json"
MAX_RESULT_BYTES = 64 * 2**20
"""Largest result file read (a full benchmark's result is about 1 MB)."""
HASH_CHARS = 16
"""Hex digits of each hash in a result's file name."""
TIMING = "timing"


def to_json_value(value: Any) -> Any:
    """``value`` with NaN and infinities replaced by ``None`` and tuples by lists (JSON has neither)."""
    if isinstance(value, Mapping):
        return {str(key): to_json_value(item) for key, item in value.items()}
    if isinstance(value, np.ndarray):
        return to_json_value(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_json_value(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and callable(value.item):  # NumPy scalar
        return to_json_value(value.item())
    return value


def canonical_json(result: Mapping[str, Any]) -> str:
    """The one text form of a result: sorted keys, two-space indent, no NaN, final newline."""
    return json.dumps(result, indent=2, sort_keys=True, allow_nan=False, ensure_ascii=False) + "\n"


def content_digest(result: Mapping[str, Any], *, include_timing: bool = False) -> str:
    """sha256 of the canonical text of ``result``; without ``timing`` by default, so two
    runs of the same policy and seed have the same digest."""
    body = dict(result) if include_timing else {key: value for key, value in result.items() if key != TIMING}
    return hashlib.sha256(canonical_json(body).encode()).hexdigest()


def result_file_name(result: Mapping[str, Any]) -> str:
    """``<policy hash>-<content hash>.json`` for ``result`` (content hash over the whole file)."""
    policy = result["policy"]["sha256"][:HASH_CHARS]
    return f"{policy}-{content_digest(result, include_timing=True)[:HASH_CHARS]}{RESULT_SUFFIX}"


def result_path(store_dir: str | os.PathLike, result: Mapping[str, Any]) -> Path:
    """Where :func:`write_result` puts ``result`` in ``store_dir`` (nothing written).

    Raises
    ------
    ValueError
        If the result does not follow the schema (every reason listed).
    """
    result = migrate_result(to_json_value(result))
    problems = validate_result(result)
    if problems:
        raise ValueError(f"result does not follow the schema ({len(problems)} problem(s)): " + "; ".join(problems))
    return Path(store_dir) / result_file_name(result)


def write_result(store_dir: str | os.PathLike, result: Mapping[str, Any]) -> Path:
    """Validate ``result`` and write it into ``store_dir`` atomically, in the current layout (an
    older version is migrated first, ``schema.migrate_result``); return its path.

    The text goes to a unique hidden temporary file in the same folder, created with mode
    0666 less the umask like every other file the toolkit writes, and is renamed into place
    with ``os.replace``. The name is derived from the content, so an existing file
    of that name already holds these exact bytes and is left as it is.

    Raises
    ------
    ValueError
        If the result does not follow the schema (every reason listed).
    """
    path = result_path(store_dir, result)
    result = migrate_result(to_json_value(result))
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        return path
    temporary = path.parent / f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.partial"
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies (mkstemp: 0600)
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8") as file:
            file.write(canonical_json(result))
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def read_result(path: str | os.PathLike) -> dict[str, Any]:
    """The result stored at ``path`` in the current layout (an older version migrated,
    ``schema.migrate_result``; the file is left as it is); ``ValueError`` naming the file
    and every problem."""
    path = Path(path)
    result = read_result_json(path)
    problems = validate_result(result)
    if problems:
        raise ValueError(f"{path}: not a valid result: " + "; ".join(problems))
    return migrate_result(result)


def read_result_json(path: str | os.PathLike, max_bytes: int = MAX_RESULT_BYTES) -> Any:
    """The parsed JSON of the result file ``path``, unchecked; ``ValueError`` naming the file when it is missing,
    not a file, over ``max_bytes``, not UTF-8 or not JSON (nested too deeply included)."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such result file")
    if not path.is_file():
        raise ValueError(f"{path}: not a file (a result is a JSON file)")
    size = path.stat().st_size
    if size > max_bytes:
        raise ValueError(f"{path}: {size:,} bytes, over the limit of {max_bytes:,} for a result file")
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    except RecursionError:
        raise ValueError(f"{path}: not a result: its JSON is nested too deeply to read") from None


def list_results(store_dir: str | os.PathLike) -> list[Path]:
    """The result files in ``store_dir``, sorted by name (hidden temporary files skipped)."""
    store = Path(store_dir)
    if not store.is_dir():
        raise ValueError(f"{store}: no such results folder")
    return sorted(path for path in store.glob(f"*{RESULT_SUFFIX}") if not path.name.startswith("."))
