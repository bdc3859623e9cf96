"""Synthetic fish in exactly the public release's layout (``v2sf-data synth --layout release``).

``OUT/data/raw_videos/<species>/top<NNN>.mp4`` and ``front<NNN>.mp4`` at 32 fps with a single
keyframe at t = 0, as the release's raw videos are, and a ``README.md`` at the root; the
ground truth of each fish lies outside the release layout, in
``OUT/synthetic_truth/<species>/<fish_id>/`` (``recording.json``, ``truth.npz`` and
``encoding.json``, the encoder settings its videos were made with), so allow patterns on ``data/``
never fetch it and the build never sees it. Scale 1 gives the release's full 2736 x 1824 resolution.
A fish already made with other encoder settings is refused, never kept as if it were the one asked for.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, replace
from pathlib import Path

from v2sf_data.contracts import SPECIES
from v2sf_data.executors import Executor
from v2sf_data.files import write_text_atomic
from v2sf_data.recording import FRONT_VIDEO, TOP_VIDEO
from v2sf_data.release import RAW_VIDEO_DIR, release_video_name
from v2sf_data.schema import CARD_FILE
from v2sf_data.synth.generate import SynthRequest, SynthSettings, is_complete, synthesize, synthesize_set

TRUTH_DIR = "synthetic_truth"
"""Where a release-shaped synthetic set keeps each fish's truth (not part of the release layout)."""
_VIEWS = (("top", TOP_VIDEO), ("front", FRONT_VIDEO))
ENCODING_FILE = "encoding.json"
"""In a fish's truth folder: the encoder settings its two videos were made with."""


def release_videos(out: Path, request: SynthRequest) -> dict[str, Path]:
    """The two raw video paths of one synthetic fish in the release layout."""
    folder = out / RAW_VIDEO_DIR / request.species
    return {view: folder / release_video_name(view, request.number) for view, _ in _VIEWS}


def truth_dir(out: Path, request: SynthRequest) -> Path:
    """The folder holding the fish's ``recording.json`` and ``truth.npz``."""
    return out / TRUTH_DIR / request.species / f"{request.species}_{request.number:03d}"


def _single_keyframe(request: SynthRequest) -> SynthRequest:
    """``request`` with its encoder's single keyframe (whatever its encoder says): how its videos are made."""
    return replace(request, encoder=replace(request.encoder, keyframe_interval_s=None))


def is_release_fish_complete(out: Path, request: SynthRequest) -> bool:
    """Whether the fish is made; ValueError when it was made with other encoder settings than ``request``'s."""
    folder = truth_dir(out, request)
    if not (is_complete(folder) and all(path.is_file() for path in release_videos(out, request).values())):
        return False
    record = folder / ENCODING_FILE
    recorded = json.loads(record.read_text()) if record.is_file() else None
    wanted = asdict(_single_keyframe(request).encoder)
    if recorded != wanted:
        made = "unrecorded encoder settings (an older synth)" if recorded is None else f"encoder settings {recorded}"
        raise ValueError(f"{folder.name} under {out} was made with {made}, not {wanted}; remove {folder} "
                         f"and its two videos in {release_videos(out, request)['top'].parent}, or write to another OUT")
    return True


def synthesize_release_fish(out: Path, request: SynthRequest) -> Path:
    """Make one fish (its encoder's, with a single keyframe whatever that says) and move its videos to their
    release names; returns its truth folder."""
    out = Path(out)
    made = _single_keyframe(request)
    folder = synthesize(out / TRUTH_DIR, made)
    if not (folder / ENCODING_FILE).is_file():
        write_text_atomic(folder / ENCODING_FILE, json.dumps(asdict(made.encoder)) + "\n")
    for (view, name), target in zip(_VIEWS, release_videos(out, request).values()):
        source = folder / name
        if source.is_file():  # a fish made but not yet moved (an interrupted run) is moved now
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, target)
    return folder


def _readme(settings: SynthSettings) -> str:
    return (
        "---\nlicense: cc-by-4.0\ntags:\n- synthetic\n- fish\n---\n\n"
        "# Synthetic fish in the layout of the video2swimfish release\n\n"
        f"Made by `v2sf-data synth --layout release` (seed {settings.seed}, {settings.seconds:g} s, scale "
        f"{settings.scale:.3g} of 2736 x 1824, 32 fps, one keyframe per video). No real animal is shown. "
        f"Raw videos: `{RAW_VIDEO_DIR}/<species>/top<NNN>.mp4`, `front<NNN>.mp4`; ground truth per fish: "
        f"`{TRUTH_DIR}/<species>/<fish_id>/truth.npz`.\n")


def synthesize_release(out: str | os.PathLike, settings: SynthSettings, species: tuple[str, ...] = SPECIES,
                       workers: int | None = None, progress: bool = True, executor: Executor | None = None) -> list[Path]:
    """Make a release-shaped synthetic set under ``out`` (finished fish kept); returns the truth folders."""
    out = Path(out)
    folders = synthesize_set(out, settings, species, workers, progress,
                             make=synthesize_release_fish, done=is_release_fish_complete, executor=executor)
    if not (out / CARD_FILE).is_file():
        write_text_atomic(out / CARD_FILE, _readme(settings))
    return [truth_dir(out, request) for request in settings.requests(tuple(species))] if folders else []
