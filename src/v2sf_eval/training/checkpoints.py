"""Training checkpoints: nested state (module and optimiser state dicts, counters, RNG states) in one
safetensors file, written atomically, so a killed run resumes from its last checkpoint.

Tensors go into the safetensors table; everything else (numbers, strings, lists, dicts with
int or str keys) into its JSON metadata, with each tensor's place marked. Nothing is
unpickled on reading.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as dump_tensors

from v2sf_data.files import partial_path

CHECKPOINT_KEY = "video2swimfish.checkpoint"
_TENSOR, _DICT = "__tensor__", "__dict__"


def _flatten(value: Any, tensors: dict[str, torch.Tensor]) -> Any:
    if isinstance(value, torch.Tensor):
        name = str(len(tensors))
        tensors[name] = value.detach().cpu().contiguous()
        return {_TENSOR: name}
    if isinstance(value, dict):
        for key in value:
            if not isinstance(key, (str, int)) or isinstance(key, bool):
                raise TypeError(f"checkpoint dict keys must be str or int, got {key!r}")
        return {_DICT: [[key, _flatten(item, tensors)] for key, item in value.items()]}
    if isinstance(value, (list, tuple)):
        return [_flatten(item, tensors) for item in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot checkpoint a {type(value).__name__}; convert it to tensors, numbers or strings")


def _restore(value: Any, tensors: dict[str, torch.Tensor]) -> Any:
    if isinstance(value, dict) and _TENSOR in value:
        return tensors[value[_TENSOR]]
    if isinstance(value, dict) and _DICT in value:
        return {key: _restore(item, tensors) for key, item in value[_DICT]}
    if isinstance(value, list):
        return [_restore(item, tensors) for item in value]
    return value


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> Path:
    """Write ``state`` (nested dicts/lists of tensors and JSON values) to ``path`` through a partial file."""
    path = Path(path)
    tensors: dict[str, torch.Tensor] = {}
    layout = _flatten(state, tensors)
    data = dump_tensors(tensors, metadata={CHECKPOINT_KEY: json.dumps(layout)})
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = partial_path(path)
    partial.write_bytes(data)
    os.replace(partial, path)
    return path


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The state :func:`save_checkpoint` wrote to ``path``."""
    data = Path(path).read_bytes()
    try:
        header_size = int.from_bytes(data[:8], "little")
        metadata = json.loads(data[8:8 + header_size]).get("__metadata__", {})
        layout = json.loads(metadata[CHECKPOINT_KEY])
    except (ValueError, KeyError) as exc:
        raise ValueError(f"{path}: not a video2swimfish training checkpoint ({exc}); delete it to start over") from None
    return _restore(layout, load_tensors(data))
