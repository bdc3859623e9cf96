"""``v2sf-data``: recordings, behaviour extraction and the dataset."""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from v2sf_data import contracts
from v2sf_data.argparsing import add_command, did_you_mean, make_parser, positive_float, positive_int, run
from v2sf_data.executors import add_executor_arguments, executor_from_arguments

if TYPE_CHECKING:
    from v2sf_data.synth import SynthSettings


def _contracts(args: argparse.Namespace) -> None:
    facts = {
        "control_rate_hz": contracts.CONTROL_RATE_HZ,
        "control_dt_s": contracts.CONTROL_DT_S,
        "n_stations": contracts.N_STATIONS,
        "stations": contracts.STATIONS.tolist(),
        "species": list(contracts.SPECIES),
        "fish_id_example": contracts.make_fish_id(contracts.SPECIES[0], 2),
        "tank_frame": "right-handed, metres; x along the tank, y across, z up; image y flipped",
        "curvature": "kappa*BL, dimensionless, positive counter-clockwise seen from above",
    }
    print(json.dumps(facts, indent=2))


def _species(text: str) -> str:
    if text in contracts.SPECIES:
        return text
    raise argparse.ArgumentTypeError(f"unknown species {text!r} ({did_you_mean(text, contracts.SPECIES)}"
                                     f"choose from {', '.join(contracts.SPECIES)})")


def _fish_id(text: str) -> str:
    try:
        contracts.parse_fish_id(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _crf(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 51:
        raise argparse.ArgumentTypeError(f"--crf must be a number in 0-51 (x264's range), got {text!r}")
    return value


def _video_scale(text: str) -> float:
    value = positive_float(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"--video-scale must be in (0, 1], got {text}")
    return value


def _synth(args: argparse.Namespace) -> None:
    from v2sf_data.synth import MINI_SET, SynthSettings, is_complete, recording_dir, synthesize_set  # heavy: cv2, av

    for flag, value in (("--encoding", args.encoding), ("--crf", args.crf)):
        if value is not None and args.layout != "release":
            raise ValueError(f"{flag} chooses the release layout's single-keyframe encoding; add --layout release or drop it")
    chosen = {"fish_per_species": args.fish_per_species, "seconds": args.seconds, "scale": args.scale, "seed": args.seed}
    chosen = {key: value for key, value in chosen.items() if value is not None}
    if args.mini and (chosen or args.species):
        flags = [f"--{key.replace('_', '-')}" for key in chosen] + (["--species"] if args.species else [])
        raise ValueError(f"--mini makes the fixed default set; drop {', '.join(flags)}")
    settings = MINI_SET if args.mini else SynthSettings(**chosen)
    _check_writable(args.out)
    species = tuple(args.species or contracts.SPECIES)
    requests = settings.requests(species)
    if args.layout == "release":
        _synth_release(args, settings, species)
        return
    done = sum(is_complete(recording_dir(args.out, request)) for request in requests)
    print(f"{len(requests)} recordings under {args.out}: {done} already there, making {len(requests) - done} "
          f"({settings.seconds:g} s each at scale {settings.scale:.3g}, seed {settings.seed})")
    with executor_from_arguments(args) as executor:
        synthesize_set(args.out, settings, species, args.workers, executor=executor)


RELEASE_ENCODINGS = ("ultrafast", "camera")
"""The names of :data:`v2sf_data.video.SINGLE_KEYFRAME_ENCODINGS` (not imported here: it loads PyAV)."""
DEFAULT_RELEASE_ENCODING = RELEASE_ENCODINGS[0]


def _synth_release(args: argparse.Namespace, settings: SynthSettings, species: tuple[str, ...]) -> None:
    """``synth --layout release``: the public release's names and encoding (one keyframe per video)."""
    from v2sf_data.synth.release import is_release_fish_complete, synthesize_release
    from v2sf_data.video import SINGLE_KEYFRAME_ENCODINGS

    encoder = SINGLE_KEYFRAME_ENCODINGS[args.encoding or DEFAULT_RELEASE_ENCODING]
    settings = replace(settings, encoder=encoder if args.crf is None else replace(encoder, crf=args.crf))
    requests = settings.requests(species)
    done = sum(is_release_fish_complete(args.out, request) for request in requests)
    print(f"{len(requests)} fish in the release layout under {args.out}: {done} already there, making "
          f"{len(requests) - done} ({settings.seconds:g} s each at scale {settings.scale:.3g}, one keyframe, "
          f"{args.encoding or DEFAULT_RELEASE_ENCODING} encoding at crf {settings.encoder.crf:g}, seed {settings.seed})")
    with executor_from_arguments(args) as executor:
        synthesize_release(args.out, settings, species, args.workers, executor=executor)


def _folders_with(paths: list[Path], marker: str, hint: str) -> list[Path]:
    """The folders among ``paths`` that hold ``marker``, or else those below them that do
    (half-written ``.partial`` folders skipped); ``hint`` says what to pass instead."""
    found = []
    for path in paths:
        if (path / marker).is_file():
            found.append(path)
        elif path.is_dir():
            below = sorted(file.parent for file in path.glob(f"**/{marker}") if ".partial" not in str(file))
            if not below:
                raise ValueError(f"{path}: no {marker} in it or below it; {hint}")
            found += below
        else:
            raise ValueError(f"{path}: no such folder")
    return list(dict.fromkeys(found))


def _recordings(paths: list[Path]) -> list[Path]:
    """Recording folders named directly, or found under recordings roots (``<species>/<fish_id>/``)."""
    return _folders_with(paths, "recording.json", "pass a recording folder or a recordings root")


def _without_description(paths: list[Path]) -> list[str]:
    """A line for each folder among or below ``paths`` that holds a recording's videos but no ``recording.json``."""
    from v2sf_data.recording import FRONT_VIDEO, RECORDING_FILE, TOP_VIDEO

    folders = {video.parent for path in paths if path.is_dir() for name in (TOP_VIDEO, FRONT_VIDEO)
               for video in [path / name, *path.glob(f"**/{name}")] if video.is_file() and ".partial" not in str(video)}
    return [f"{folder}: videos but no {RECORDING_FILE} (write it, e.g. from 'v2sf-data synth'); left out"
            for folder in sorted(folders) if not (folder / RECORDING_FILE).is_file()]


def _summary_line(summary) -> str:
    frequency = "n/a" if summary.dominant_freq_hz is None else f"{summary.dominant_freq_hz:.2f} Hz"
    tail_beat = "n/a" if summary.tailbeat_freq_hz is None else f"{summary.tailbeat_freq_hz:.2f} Hz"
    speed = "n/a" if summary.swim_speed_bl_s is None else f"{summary.swim_speed_bl_s:.2f} BL/s"
    text = (f"{summary.fish_id}: BL {summary.body_length_m * 100:.2f} cm ({summary.size_source}), "
            f"{summary.n_clean}/{summary.n_frames} frames clean, tail beat {tail_beat} "
            f"(dominant frequency {frequency}), speed {speed}")
    return "\n".join([text] + [f"  warning: {warning}" for warning in summary.warnings])


def _extract(args: argparse.Namespace) -> int:
    from v2sf_data.behavior.extract import extract_recording, extract_recordings, is_extracted, save_extraction
    from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE
    from v2sf_data.recording import RecordingInfo

    recordings = _recordings(args.recordings)
    _check_writable(args.out)
    if len(recordings) == 1:
        info = RecordingInfo.load(recordings[0])
        with tqdm(total=2 * info.n_frames, unit="frame", desc=f"extract {info.fish_id}") as bar:
            extraction = extract_recording(recordings[0], on_frame=bar.update)
        save_extraction(extraction, args.out)
        print(_summary_line(extraction.summary))
        print(f"wrote {args.out / BEHAVIOR_FILE} and {args.out / SUMMARY_FILE}")
        return 0
    names = [recording.name for recording in recordings]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(f"several recordings are named {', '.join(twice)}; each fish's output folder is its "
                         "recording's name: extract them into different --out folders")
    targets = {recording: args.out / recording.name for recording in recordings}
    todo = {recording: out for recording, out in targets.items() if args.force or not is_extracted(out)}
    print(f"{len(recordings)} recordings: {len(recordings) - len(todo)} already extracted under {args.out}, "
          f"extracting {len(todo)}")
    with executor_from_arguments(args) as executor:
        failures = extract_recordings(todo, args.workers, on_done=lambda summary: tqdm.write(_summary_line(summary)),
                                      executor=executor)
    for failure in failures:
        print(f"v2sf-data extract: error: {failure}", file=sys.stderr)
    return 1 if failures else 0


FIELD_OF_VIEW_M = (1e-3, 1e3)
"""Widths of view a top video's ``--px-per-m`` may imply (m): from a millimetre to a kilometre."""


def _extract_video(args: argparse.Namespace) -> int:
    from v2sf_data.behavior.extract import extract_top_video, save_extraction
    from v2sf_data.video import video_info

    info = video_info(args.video)
    total = info.n_frames
    field_m = max(info.width, info.height) / args.px_per_m
    if not FIELD_OF_VIEW_M[0] <= field_m <= FIELD_OF_VIEW_M[1]:
        raise ValueError(f"--px-per-m {args.px_per_m:g}: the {max(info.width, info.height)} px wide frame of "
                         f"{args.video} would span {field_m:.3g} m; give the image scale at the fish in pixels per "
                         f"metre (between {FIELD_OF_VIEW_M[0]:g} and {FIELD_OF_VIEW_M[1]:g} m of view)")
    _check_writable(args.out)
    with tqdm(total=total, unit="frame", desc=f"extract {args.video.name}") as bar:
        extraction = extract_top_video(args.video, args.px_per_m, args.species, args.fish_id or args.video.stem,
                                       on_frame=bar.update)
    save_extraction(extraction, args.out)
    print(_summary_line(extraction.summary))
    return 0


def _blm(args: argparse.Namespace) -> int:
    from v2sf_data.behavior.table import SUMMARY_FILE
    from v2sf_data.blm import PAPER_BLM, fit_extracted

    if args.modes > contracts.N_STATIONS:
        raise ValueError(f"--modes must be in 1..{contracts.N_STATIONS}, got {args.modes}")
    folders = _folders_with(args.folders, SUMMARY_FILE, "run 'v2sf-data extract' first")
    for folder, blm in fit_extracted(folders, replace(PAPER_BLM, n_modes=args.modes)).items():
        print(f"{folder}: {blm.n_modes} modes explain {blm.explained_variance_ratio.sum():.2%} "
              f"({blm.basis_source} basis, {blm.n_clean} clean frames)")
    return 0


def _build(args: argparse.Namespace) -> int:
    from v2sf_data.build import DEFAULT_BUILD, build_dataset, build_release
    from v2sf_data.release import is_release_root

    preset = replace(DEFAULT_BUILD, video_scale=args.video_scale)
    if len(args.recordings) == 1 and is_release_root(args.recordings[0]):
        with executor_from_arguments(args) as executor:
            report = build_release(args.recordings[0], args.out, args.species, args.fish, args.workers, preset,
                                   args.license, executor=executor)
    else:
        if args.species or args.fish:
            raise ValueError(f"--species and --fish select fish of a release root (a folder with data/raw_videos/); "
                             f"{' '.join(map(str, args.recordings))} is not one")
        missing = _without_description(args.recordings)
        described = [path for path in args.recordings if not _without_description([path]) or
                     (path / "recording.json").is_file() or any(path.glob("**/recording.json"))]
        if not described:
            raise ValueError("no recording to build from:\n  " + "\n  ".join(missing))
        recordings = _recordings(described)
        with executor_from_arguments(args) as executor:
            report = build_dataset(recordings, args.out, workers=args.workers, license=args.license, preset=preset,
                                   keep_going=True, problems=missing, executor=executor)
    episodes = ", ".join(f"{count} {task}" for task, count in report.episodes.items())
    print(f"{args.out}: {report.n_fish} fish ({report.extracted} extracted now, the rest cached), episodes: {episodes}")
    print(f"load it with datasets.load_dataset({str(args.out)!r}, 'fish') or loaders.load('fish', source={str(args.out)!r})")
    for line in report.problems:
        print(f"v2sf-data build: left out: {line}", file=sys.stderr)
    if report.problems:
        print(f"v2sf-data build: {len(report.problems)} input(s) left out (listed above and in the card); "
              "every other fish was built", file=sys.stderr)
    return 1 if report.problems else 0


def _push(args: argparse.Namespace) -> int:
    from v2sf_data.hub import push, push_operations

    if args.dry_run:
        operations = push_operations(args.dataset)
        for operation in operations:
            print(operation.path_in_repo)
        size = sum(Path(operation.path_or_fileobj).stat().st_size for operation in operations)
        print(f"would commit {len(operations)} files ({size / 1e6:.1f} MB) to the dataset repo {args.repo_id}")
        return 0
    print(push(args.dataset, args.repo_id, private=args.private, message=args.message))
    return 0


# -- v2sf-data cache ------------------------------------------------------------------
def _cache(args: argparse.Namespace) -> int:
    from v2sf_data.cache import cached_sets, clear
    from v2sf_data.embedded import v2sf_home
    from v2sf_data.manifest import build_manifest

    entries = cached_sets()
    manifest = build_manifest()
    print(f"{v2sf_home()}: {len(entries)} cached set(s); this code: video2swimfish {manifest['toolkit_version']}, "
          + ", ".join(f"{stage} {version}" for stage, version in manifest["stages"].items()))
    for entry in entries:
        print(f"  {entry.describe()}")
    if args.clear is None:
        return 0
    chosen = entries if args.clear == "all" else [entry for entry in entries if not entry.current]
    removed, kept = clear(chosen)
    print(f"cleared {len(removed)} set(s), {sum(entry.size_bytes for entry in removed) / 1e6:.1f} MB")
    for reason in kept:
        print(f"  kept {reason}")
    return 1 if kept else 0


def _add_cache_command(commands: argparse._SubParsersAction) -> None:
    cache = add_command(commands, "cache", _cache,
                        "Show the cached data under $V2SF_HOME (embedded sets and release builds: size, current or "
                        "stale) and clear it.")
    cache.add_argument("--clear", choices=("stale", "all"), default=None,
                       help="remove the stale sets (made by other code) or all of them; results are never removed")
# -- end of v2sf-data cache -------------------------------------------------------------


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write to {out}: {exc.strerror or exc}") from None


PLUGIN_GROUP = "video2swimfish.data_commands"
"""Entry points ``register(subcommands)`` that add commands to v2sf-data."""


def build_parser() -> argparse.ArgumentParser:
    parser, commands = make_parser("v2sf-data", "Recordings, behaviour extraction and the video2swimfish dataset.")
    add_command(commands, "contracts", _contracts, "Print the data contracts (time base, stations, frames) as JSON.")
    synth = add_command(commands, "synth", _synth,
                        "Make synthetic two-camera recordings with exact ground truth in the raw layout OUT/<species>/<fish_id>/.")
    synth.add_argument("out", type=Path, metavar="OUT", help="recordings root folder (created if missing)")
    synth.add_argument("--mini", action="store_true",
                       help="the embedded default set: all 6 species x 2 fish, 20 s, scale 1/3, seed 0")
    synth.add_argument("--species", type=_species, nargs="+", metavar="S", help=f"species to make (default: all: {' '.join(contracts.SPECIES)})")
    synth.add_argument("--fish-per-species", type=positive_int, metavar="N", help="fish per species (default: 1)")
    synth.add_argument("--seconds", type=positive_float, metavar="T", help="recording length in seconds (default: 20)")
    synth.add_argument("--scale", type=positive_float, metavar="F", help="image scale of the 2736x1824 cameras (default: 1/3)")
    synth.add_argument("--seed", type=int, metavar="K", help="random seed (default: 0); same seed, same bytes")
    synth.add_argument("--workers", type=positive_int, metavar="W", help="parallel processes (default: all cores)")
    add_executor_arguments(synth)
    synth.add_argument("--layout", choices=("recordings", "release"), default="recordings",
                       help="recordings: OUT/<species>/<fish_id>/ (default); release: the public release's "
                       "OUT/data/raw_videos/<species>/top<NNN>.mp4 + front<NNN>.mp4, one keyframe per video "
                       "(--scale 1: full 2736x1824 resolution), truth in OUT/synthetic_truth/")
    synth.add_argument("--encoding", choices=RELEASE_ENCODINGS, default=None,
                       help=f"--layout release only: H.264 {RELEASE_ENCODINGS[0]} (the fastest to decode: CAVLC, no "
                       f"deblocking; default, at about the release's bytes a frame) or {RELEASE_ENCODINGS[1]} "
                       "(High profile with CABAC and deblocking, as cameras write it); synth prints the crf it uses")
    synth.add_argument("--crf", type=_crf, default=None, metavar="Q",
                       help="--layout release only: x264's constant rate factor instead of the encoding's own (lower: "
                       "more bytes; at full resolution ultrafast writes about 10 KB a frame at 20, 16 at 18.5, 35 at 17.5)")

    extract = add_command(commands, "extract", _extract,
                          "Extract the fish's 30 Hz behaviour (path, heading, speed, curvature, quality) and body length "
                          "from recordings: writes behavior.parquet and summary.json.")
    extract.add_argument("recordings", type=Path, nargs="+", metavar="RECORDING_DIR",
                         help="a recording folder (with recording.json), or a recordings root holding many")
    extract.add_argument("--out", type=Path, required=True, metavar="OUT_DIR",
                         help="output folder; with several recordings, one subfolder per fish id")
    extract.add_argument("--workers", type=positive_int, metavar="W", help="parallel processes for many recordings (default: all cores)")
    add_executor_arguments(extract)
    extract.add_argument("--force", action="store_true", help="extract again recordings whose outputs exist")

    video = add_command(commands, "extract-video", _extract_video,
                        "Extract behaviour from a bare top-view video of known scale (body length then from that view).")
    video.add_argument("video", type=Path, metavar="TOP.mp4")
    video.add_argument("--px-per-m", type=positive_float, required=True, metavar="P", help="image scale at the fish (pixels per metre)")
    video.add_argument("--species", type=_species, required=True, metavar="S", help=f"species ({', '.join(contracts.SPECIES)})")
    video.add_argument("--fish-id", metavar="ID", help="id written into summary.json (default: the video's file name)")
    video.add_argument("--out", type=Path, required=True, metavar="OUT_DIR")

    blm = add_command(commands, "blm", _blm,
                      "Fit each extracted fish's Biological Locomotion Manifold: writes blm.npz and blm.json beside its behaviour.")
    blm.add_argument("folders", type=Path, nargs="+", metavar="OUT_DIR",
                     help="an extraction folder (summary.json), or a folder of them (fish of one species pool their basis)")
    blm.add_argument("--modes", type=positive_int, default=4, metavar="K", help="modes of the manifold, 1-20 (default: 4)")

    build = add_command(commands, "build", _build,
                        "Build a Hugging Face dataset folder from recordings or a release root: extraction, BLM, episodes, "
                        "tables, videos and card (resumes a killed build).")
    build.add_argument("recordings", type=Path, nargs="+", metavar="RECORDINGS_DIR",
                       help="a recordings root (<species>/<fish_id>/recording.json), recording folders, or a release "
                       "root (data/raw_videos/<species>/top<NNN>.mp4 + front<NNN>.mp4)")
    build.add_argument("out", type=Path, metavar="OUT_DATASET", help="the dataset folder to write (new, or a build to finish)")
    build.add_argument("--workers", type=positive_int, metavar="W", help="parallel extractions (default: all cores)")
    add_executor_arguments(build)
    build.add_argument("--license", metavar="ID", help="licence id for the card (default: cc-by-4.0 for synthetic "
                       "recordings, cc-by-nc-4.0 for a release root, 'unknown' otherwise)")
    build.add_argument("--species", type=_species, nargs="+", metavar="S", help="release root only: these species")
    build.add_argument("--fish", type=_fish_id, nargs="+", metavar="ID", help="release root only: these fish (catfish_002 ...)")
    build.add_argument("--video-scale", type=_video_scale, default=1.0, metavar="F",
                       help="size of the dataset's videos relative to the raw ones, in (0, 1] (default 1; below 1 "
                       "every video is re-encoded)")

    push = add_command(commands, "push", _push, "Upload a built dataset folder to the Hugging Face hub as one commit.")
    push.add_argument("dataset", type=Path, metavar="OUT_DATASET")
    push.add_argument("repo_id", metavar="REPO_ID", help="dataset repo on the hub, owner/name (created if missing)")
    push.add_argument("--private", action="store_true", help="create the repo private")
    push.add_argument("--message", metavar="TEXT", help="commit message")
    push.add_argument("--dry-run", action="store_true", help="list the files that would be committed, upload nothing")
    _add_cache_command(commands)
    for plugin in entry_points(group=PLUGIN_GROUP):  # commands of packages that build on v2sf_data (assets)
        plugin.load()(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
