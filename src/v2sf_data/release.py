"""The public release's layout, read as recordings: ``data/raw_videos/<species>/top<NNN>.mp4`` and ``front<NNN>.mp4``.

The release (``video2swimfish/video2swimfish-dataset``) has no manifest and no
``recording.json``: a fish is a top and a front video of one species folder sharing a
three-digit number (numbers are not contiguous, so the files are listed, never a range
looped over). :func:`scan_release` pairs them and names everything that does not fit;
:func:`stage_release` writes, for every pair, a recording folder the build reads like any
other (``recording.json`` with the calibration of :data:`RELEASE_CALIBRATION`, and links
to the raw videos, which are never copied), with each raw file's path, size and sha256.

>>> RELEASE_CALIBRATION.front("brook_trout")
ViewScale(px_per_inch=89.8, source='release table (30-inch front face)', flags=('front_scale_estimated',))
>>> release_video_name("top", 7)
'top007.mp4'
"""

from __future__ import annotations

import difflib
import hashlib
import json
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from v2sf_data.contracts import SPECIES, make_fish_id, parse_fish_id
from v2sf_data.recording import (FRONT_ROTATION, FRONT_VIDEO, INCH_M, PAPER_TANK, RECORDING_FILE, TOP_ROTATION, TOP_VIDEO,
                                 Camera, RecordingInfo, Tank)
from v2sf_data.video import VideoError, probe_decodable, video_info

RELEASE_REPO_ID = "video2swimfish/video2swimfish-dataset"
"""The public release of the 120 real fish on the Hugging Face hub (a dataset repo)."""
RELEASE_CACHE_DIR = "release"
"""Under ``V2SF_HOME``: ``<repo>/<commit>/<selection>/dataset``, the datasets built from the release
(:func:`loaders.hub.pull_release`; listed and cleared by ``v2sf-data cache``)."""
RAW_VIDEO_DIR = "data/raw_videos"
"""The raw videos of the release, one folder per species."""
USD_ASSET_DIR = "data/usd_assets"
USD_FILE = "K_final.usd"
SIZES_FILE = "fish_sizes.json"
"""The reference's per-species body lengths (``per_fish.<NNN>.length_m``), if a species folder holds one."""
VIEWS: tuple[str, ...] = ("top", "front")
_VIDEO_NAME = re.compile(r"^(top|front)(\d{3})\.mp4$")
RELEASE_KEY = "release"
"""``recording.json`` ``extra`` block of a recording staged from the release."""
CALIBRATION_KEY = "calibration"
"""``recording.json`` ``extra`` block saying where the scales came from (``source``, ``flags``)."""
RELEASE_SIZE_PX = (2736, 1824)
"""Width and height of the release's videos; the scales of :class:`ReleaseCalibration` are at this size."""
RESIZED = "resized_from_full_resolution"
FRONT_ESTIMATED = "front_scale_estimated"
SPECIES_UNKNOWN = "species_not_in_table"
SCALE_UNCERTAIN = "scale_uncertainty_18pct"


def release_video_name(view: str, number: int) -> str:
    """The release's file name of one view of fish ``number``: ``top007.mp4``."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; the release has {', '.join(VIEWS)}")
    return f"{view}{int(number):03d}.mp4"


def usd_asset_path(species: str, number: int) -> str:
    """The published Isaac asset of a fish, relative to the release root."""
    return f"{USD_ASSET_DIR}/{species}_fish{int(number):03d}/{USD_FILE}"


@dataclass(frozen=True)
class ViewScale:
    px_per_inch: float
    source: str
    flags: tuple[str, ...] = ()

    @property
    def px_per_m(self) -> float:
        return self.px_per_inch / INCH_M


@dataclass(frozen=True)
class ReleaseCalibration:
    """The release's image scales (px/inch at the fish), as its reference code states them."""

    top_px_per_inch: float = 104.0
    """Top view, measured across the tank."""
    front_px_per_inch: Mapping[str, float] = field(default_factory=lambda: {
        "catfish": 88.5, "lake_sturgeon": 88.5, "white_bass": 89.4, "bluegill": 87.8, "brown_trout": 89.0,
        "brook_trout": 89.8})
    """Front view per species, from the 30-inch front face."""
    estimated: tuple[str, ...] = ("brook_trout",)
    """Species whose front scale is an estimate (the wall's contrast was too low to measure)."""
    unknown_species_px_per_inch: float = 88.5
    relative_uncertainty: float = 0.18
    """Stated uncertainty of every scale (fraction)."""

    def top(self) -> ViewScale:
        return ViewScale(self.top_px_per_inch, "release table (across the tank)", (SCALE_UNCERTAIN,))

    def front(self, species: str) -> ViewScale:
        if species not in self.front_px_per_inch:
            return ViewScale(self.unknown_species_px_per_inch, "release default for unknown species",
                             (SPECIES_UNKNOWN, SCALE_UNCERTAIN))
        flags = (FRONT_ESTIMATED,) if species in self.estimated else ()
        return ViewScale(self.front_px_per_inch[species], "release table (30-inch front face)", flags)


RELEASE_CALIBRATION = ReleaseCalibration()


@dataclass(frozen=True)
class ReleaseFish:
    """One fish of the release: its two raw videos (absolute paths)."""

    species: str
    number: int
    top: Path
    front: Path

    @property
    def fish_id(self) -> str:
        return make_fish_id(self.species, self.number)


@dataclass(frozen=True)
class ReleaseScan:
    root: Path
    fish: list[ReleaseFish]
    problems: list[str]
    """One line per file or folder that is not a usable fish (what, where, what to do)."""


def is_release_root(path: str | os.PathLike) -> bool:
    """``path`` holds the release's ``data/raw_videos/`` folder."""
    return (Path(path) / RAW_VIDEO_DIR).is_dir()


def _suggest(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_selection(species: Sequence[str] | None, fish: Sequence[str] | None) -> None:
    for name in species or ():
        if name not in SPECIES:
            raise ValueError(f"--species {name!r} is not a release species{_suggest(name, SPECIES)}; "
                             f"choose from {', '.join(SPECIES)}")
    for fish_id in fish or ():
        parse_fish_id(fish_id)


def scan_release(root: str | os.PathLike, species: Sequence[str] | None = None,
                 fish: Sequence[str] | None = None) -> ReleaseScan:
    """Pair the raw videos under ``root/data/raw_videos/`` (only ``species`` / ``fish`` ids when given).

    Never raises for a bad file: an unknown species folder, a name not ``top<NNN>.mp4`` /
    ``front<NNN>.mp4``, a view without its partner and a selected fish that is absent each
    become one line of ``problems``; hidden files and :data:`SIZES_FILE` are ignored.
    """
    root = Path(root)
    _check_selection(species, fish)
    raw = root / RAW_VIDEO_DIR
    if not raw.is_dir():
        raise ValueError(f"{root}: no {RAW_VIDEO_DIR}/ folder; not a release root (expected "
                         f"{RAW_VIDEO_DIR}/<species>/top<NNN>.mp4 and front<NNN>.mp4)")
    wanted_species = set(species or SPECIES) | {parse_fish_id(f)[0] for f in fish or ()}
    problems, found = [], []
    for folder in sorted(p for p in raw.iterdir() if not p.name.startswith(".")):
        where = folder.relative_to(root).as_posix()
        if not folder.is_dir():
            problems.append(f"{where}: a file where a species folder belongs; move it into {RAW_VIDEO_DIR}/<species>/")
            continue
        if folder.name not in SPECIES:
            problems.append(f"{where}/: unknown species folder {folder.name!r}{_suggest(folder.name, SPECIES)}; "
                            f"its videos are skipped (species: {', '.join(SPECIES)})")
            continue
        if folder.name not in wanted_species:
            continue
        views: dict[int, dict[str, Path]] = {}
        for file in sorted(p for p in folder.iterdir() if not p.name.startswith(".") and p.name != SIZES_FILE):
            match = _VIDEO_NAME.match(file.name)
            if match is None or not file.is_file():
                problems.append(f"{file.relative_to(root).as_posix()}: name does not match top<NNN>.mp4 or "
                                "front<NNN>.mp4; skipped (rename it to pair it with its other view)")
                continue
            views.setdefault(int(match.group(2)), {})[match.group(1)] = file
        for number, pair in sorted(views.items()):
            if number == 0:
                problems.append(f"{pair[next(iter(pair))].relative_to(root).as_posix()}: fish number 000 is not a "
                                "valid fish id (numbers start at 001); skipped")
                continue
            fish_id = make_fish_id(folder.name, number)
            if fish and fish_id not in fish:
                continue
            if len(pair) < 2:
                (have,) = pair
                other = "front" if have == "top" else "top"
                problems.append(f"{pair[have].relative_to(root).as_posix()}: no {release_video_name(other, number)} "
                                f"beside it; fish {fish_id} skipped (a fish needs both views)")
                continue
            found.append(ReleaseFish(folder.name, number, pair["top"], pair["front"]))
    for fish_id in fish or ():
        if fish_id not in {f.fish_id for f in found} and not any(fish_id in line for line in problems):
            problems.append(f"{fish_id}: selected with --fish but not in {RAW_VIDEO_DIR}/ "
                            f"(no {release_video_name('top', parse_fish_id(fish_id)[1])} in its species folder)")
    return ReleaseScan(root, found, problems)


def sha256_file(path: str | os.PathLike, chunk_bytes: int = 1 << 22) -> str:
    """Hex sha256 of a file, read in ``chunk_bytes`` pieces (memory independent of its size)."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        while block := file.read(chunk_bytes):
            digest.update(block)
    return digest.hexdigest()


def _raw_facts(path: Path, root: Path, previous: Mapping | None) -> dict:
    """Path (relative to the release root), size, mtime and sha256 of a raw video; the hash of an
    earlier staging is reused while size and mtime are unchanged (a resumed build rehashes nothing)."""
    stat = path.stat()
    relative = path.relative_to(root).as_posix()
    if previous and previous.get("path") == relative and previous.get("size") == stat.st_size \
            and previous.get("mtime_ns") == stat.st_mtime_ns and previous.get("sha256"):
        return dict(previous)
    return {"path": relative, "size": stat.st_size, "mtime_ns": stat.st_mtime_ns, "sha256": sha256_file(path)}


def _reference_lengths(folder: Path) -> dict[int, float]:
    """``per_fish.<NNN>.length_m`` of the species' :data:`SIZES_FILE`, if there is one (else empty)."""
    path = folder / SIZES_FILE
    if not path.is_file():
        return {}
    try:
        per_fish = json.loads(path.read_text()).get("per_fish", {})
        return {int(number): float(entry["length_m"]) for number, entry in per_fish.items() if "length_m" in entry}
    except (ValueError, TypeError, KeyError, AttributeError):
        return {}


def release_cameras(width: int, height: int, species: str, tank: Tank = PAPER_TANK,
                    calibration: ReleaseCalibration = RELEASE_CALIBRATION) -> dict[str, Camera]:
    """The two views of a release video of ``width`` x ``height`` px: image centres over the tank's
    centre (top) and the front wall's centre (front), scales from ``calibration`` (multiplied by
    ``width / 2736`` for a video smaller than the release's, taken as a resized copy)."""
    resize = width / RELEASE_SIZE_PX[0]
    return {
        "top": Camera("top", width, height, calibration.top().px_per_m * resize, TOP_ROTATION,
                      (tank.length_m / 2, tank.width_m / 2, tank.water_depth_m)),
        "front": Camera("front", width, height, calibration.front(species).px_per_m * resize, FRONT_ROTATION,
                        (tank.length_m / 2, 0.0, tank.height_m / 2)),
    }


def stage_fish(fish: ReleaseFish, root: Path, folder: Path, calibration: ReleaseCalibration = RELEASE_CALIBRATION) -> Path:
    """Write the recording folder of one release fish into ``folder`` (``recording.json`` and links
    ``top.mp4`` / ``front.mp4`` to the raw files); returns it. Raises :class:`VideoError` naming a
    video that cannot be opened or decoded, ``ValueError`` for two views of different size or rate."""
    previous = {}
    if (folder / RECORDING_FILE).is_file():
        try:
            previous = RecordingInfo.load(folder).extra.get(RELEASE_KEY, {})
        except ValueError:
            previous = {}
    infos = {view: video_info(path) for view, path in (("top", fish.top), ("front", fish.front))}
    for view, path in (("top", fish.top), ("front", fish.front)):
        probe_decodable(path)
        if infos[view].n_frames < 3:
            raise VideoError(f"{path}: {infos[view].n_frames} frame(s); a fish needs at least 3")
    top, front = infos["top"], infos["front"]
    if (top.width, top.height) != (front.width, front.height) or abs(top.fps - front.fps) > 1e-3 * top.fps:
        raise ValueError(f"{fish.top} and {fish.front}: the views differ ({top.width}x{top.height} at {top.fps:g} fps "
                         f"vs {front.width}x{front.height} at {front.fps:g} fps); the cameras are synchronised twins")
    reference = _reference_lengths(fish.top.parent).get(fish.number)
    front_scale = calibration.front(fish.species)
    facts = {
        "top": {**_raw_facts(fish.top, root, previous.get("top")), "codec": top.codec, "n_keyframes": top.n_keyframes},
        "front": {**_raw_facts(fish.front, root, previous.get("front")), "codec": front.codec,
                  "n_keyframes": front.n_keyframes},
        "root": str(root.resolve()),
        "published_asset": usd_asset_path(fish.species, fish.number),
        "reference_body_length_m": reference,
    }
    info = RecordingInfo(
        species=fish.species, fish_id=fish.fish_id, fps=top.fps, n_frames=top.n_frames,
        cameras=release_cameras(top.width, top.height, fish.species, calibration=calibration),
        extra={RELEASE_KEY: facts, CALIBRATION_KEY: {
            "source": f"{front_scale.source}: front {front_scale.px_per_inch:g} px/inch, top "
                      f"{calibration.top_px_per_inch:g} px/inch (+-{calibration.relative_uncertainty:.0%})",
            "flags": sorted({*front_scale.flags, *calibration.top().flags,
                             *([RESIZED] if top.width != RELEASE_SIZE_PX[0] else [])})}},
    )
    folder.mkdir(parents=True, exist_ok=True)
    for name, target in ((TOP_VIDEO, fish.top), (FRONT_VIDEO, fish.front)):
        link = folder / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(target.resolve())
    info.save(folder)
    return folder


def stage_release(scan: ReleaseScan, work: str | os.PathLike,
                  calibration: ReleaseCalibration = RELEASE_CALIBRATION) -> tuple[list[Path], list[str]]:
    """Stage every fish of ``scan`` under ``work/<species>/<fish_id>/``; returns the recording folders
    and the problems (the scan's, then one per fish whose videos cannot be read)."""
    work = Path(work)
    folders, problems = [], list(scan.problems)
    for fish in scan.fish:
        try:
            folders.append(stage_fish(fish, scan.root, work / fish.species / fish.fish_id, calibration))
        except (VideoError, ValueError, OSError) as exc:
            problems.append(f"{fish.fish_id}: {exc}; skipped")
    return folders, problems
