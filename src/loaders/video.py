"""Frames of the dataset's videos, by index or time (PyAV; ``datasets`` never decodes them)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from v2sf_data.video import VideoFile


def open_video(video: Mapping[str, object] | str | os.PathLike, luma: bool = False) -> VideoFile:
    """A random-access reader of ``video``: a ``top_video`` / ``front_video`` value of a
    ``loaders.load`` row (``{"path": ...}``) or a path. ``frame(i)``, ``frame_at(t_s)``, ``len``."""
    path = Path(video["path"]) if isinstance(video, Mapping) else Path(video)
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: video not found; if the dataset came from the hub, pull its videos "
            "(loaders.pull(videos=True) or videos=['<species>']), or check the dataset folder")
    return VideoFile(path, luma=luma)
