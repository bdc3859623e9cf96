"""The raw recording on disk: ``recordings/<species>/<fish_id>/{top.mp4, front.mp4, recording.json}``.

``recording.json`` is read and written only through :class:`RecordingInfo`; cameras are
described by :class:`Camera`, whose :meth:`Camera.project` maps tank-frame points to
pixels. Synthetic recordings add ``truth.npz`` beside the videos (see
:mod:`v2sf_data.synth.truth`).

>>> camera = Camera("top", 912, 608, px_per_m=1000.0, rotation=TOP_ROTATION, centre_m=(0.381, 0.1495, 0.0))
>>> camera.project(np.array([[0.381, 0.1495, 0.2], [0.391, 0.1495, 0.2]]))
array([[455.5, 303.5],
       [465.5, 303.5]])
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from v2sf_data.contracts import parse_fish_id
from v2sf_data.files import write_text_atomic

RECORDING_FILE = "recording.json"
TOP_VIDEO = "top.mp4"
FRONT_VIDEO = "front.mp4"
TRUTH_FILE = "truth.npz"
INCH_M = 0.0254

TOP_ROTATION = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
"""Top camera, world -> camera rows: image right = +x, image down = -y, looking down (-z)."""
FRONT_ROTATION = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
"""Front camera: image right = +x, image down = -z, looking through the front wall along +y."""


@dataclass(frozen=True)
class Tank:
    """The tank, in metres, in the tank frame: x in [0, length], y in [0, width], floor at z = 0."""

    length_m: float = 0.762
    width_m: float = 0.299
    height_m: float = 0.445
    water_depth_m: float = 0.42


PAPER_TANK = Tank()


@dataclass(frozen=True)
class Camera:
    """An orthographic (telecentric) camera: one scale for the whole view, as the paper uses.

    ``rotation`` rows are the camera axes (image right, image down, viewing direction) in
    the tank frame; ``centre_m`` is the tank-frame point imaged at the image centre;
    ``position_m`` is where the camera body is (documentation; orthographic projection
    does not depend on it).
    """

    name: str
    width: int
    height: int
    px_per_m: float
    rotation: tuple[tuple[float, float, float], ...]
    centre_m: tuple[float, float, float]
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    projection: str = "orthographic"

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(n, 2)`` (u right, v down; pixel centres at integers) of tank-frame points ``(n, 3)``."""
        axes = np.asarray(self.rotation)[:2]
        offset = np.asarray(points, dtype=float) - np.asarray(self.centre_m)
        return offset @ axes.T * self.px_per_m + [(self.width - 1) / 2, (self.height - 1) / 2]

    def unproject(self, pixels: np.ndarray, depth_m: float = 0.0) -> np.ndarray:
        """Tank-frame points ``(n, 3)`` of pixels ``(n, 2)`` on the plane ``depth_m`` along the view from ``centre_m``."""
        rotation = np.asarray(self.rotation)
        in_plane = (np.asarray(pixels, dtype=float) - [(self.width - 1) / 2, (self.height - 1) / 2]) / self.px_per_m
        return np.asarray(self.centre_m) + in_plane @ rotation[:2] + depth_m * rotation[2]


@dataclass(frozen=True)
class Generator:
    """Provenance of a synthetic recording."""

    name: str
    version: str
    seed: list[int]


@dataclass(frozen=True)
class RecordingInfo:
    """Everything ``recording.json`` holds about one recording."""

    species: str
    fish_id: str
    fps: float
    n_frames: int
    cameras: dict[str, Camera]
    tank: Tank = PAPER_TANK
    sync_offset_s: float = 0.0
    """Front-video time minus top-video time of the same instant (0: hardware-synchronised)."""
    truth: str | None = None
    """File name of the ground truth beside this file (synthetic recordings only)."""
    generator: Generator | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        species, _ = parse_fish_id(self.fish_id)
        if species != self.species:
            raise ValueError(f"fish id {self.fish_id!r} does not belong to species {self.species!r}")
        if not (self.fps > 0 and self.n_frames >= 0):
            raise ValueError(f"fps must be > 0 and n_frames >= 0, got {self.fps} and {self.n_frames}")
        missing = {"top", "front"} - set(self.cameras)
        if missing:
            raise ValueError(f"recording needs cameras 'top' and 'front', missing {sorted(missing)}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str, source: str = "recording.json") -> RecordingInfo:
        try:
            data = json.loads(text)
            cameras = {name: Camera(**_tuples(camera)) for name, camera in data.pop("cameras").items()}
            tank = Tank(**data.pop("tank"))
            generator = Generator(**data.pop("generator")) if data.get("generator") else data.pop("generator", None)
            return cls(cameras=cameras, tank=tank, generator=generator, **data)
        except (KeyError, TypeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{source}: not a valid recording description ({exc})") from None

    def save(self, directory: str | os.PathLike) -> Path:
        """Write ``recording.json`` into ``directory`` atomically; returns its path."""
        path = Path(directory) / RECORDING_FILE
        write_text_atomic(path, self.to_json())
        return path

    @classmethod
    def load(cls, directory: str | os.PathLike) -> RecordingInfo:
        path = Path(directory) / RECORDING_FILE
        if not path.is_file():
            raise ValueError(f"{directory}: no {RECORDING_FILE}; is this a recording folder <species>/<fish_id>/?")
        return cls.from_json(path.read_text(), source=str(path))


def _tuples(camera: dict[str, Any]) -> dict[str, Any]:
    return {
        key: tuple(tuple(row) for row in value) if key == "rotation" else tuple(value) if isinstance(value, list) else value
        for key, value in camera.items()
    }
