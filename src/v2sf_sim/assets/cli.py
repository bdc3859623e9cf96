"""``v2sf-data assets``: the command, registered into ``v2sf-data`` through the
``video2swimfish.data_commands`` entry point (``v2sf_data`` never imports ``v2sf_sim``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from v2sf_data.argparsing import add_command, positive_float

EXTRACTION_DIR = "extraction"
"""Inside an asset folder made from a recording: that recording's extraction."""


def _scorer_of(extraction: Path) -> str | None:
    """The name of the scorer that chose the extraction's canonical frame (None without one)."""
    from v2sf_data.behavior.canonical import CANONICAL_FILE

    path = extraction / CANONICAL_FILE
    return json.loads(path.read_text()).get("scorer", "geometric") if path.is_file() else None


def _assets(args: argparse.Namespace) -> int:
    from v2sf_data.behavior.extract import extract_recording, is_extracted, save_extraction
    from v2sf_data.behavior.frame_scorers import GeometricScorer, OpenAIChatScorer
    from v2sf_data.behavior.profiles import PROFILES_FILE
    from v2sf_data.recording import RECORDING_FILE
    from v2sf_sim.assets.pipeline import make_asset

    source = args.source
    if (args.canonical_scorer is None) != (args.canonical_model is None):
        raise ValueError("--canonical-scorer URL and --canonical-model NAME go together: give both or neither")
    scorer = (OpenAIChatScorer(args.canonical_scorer, args.canonical_model, timeout_s=args.canonical_timeout)
              if args.canonical_scorer else GeometricScorer())
    if (source / PROFILES_FILE).is_file():
        if args.canonical_scorer:
            raise ValueError(f"{source} is an extraction: its canonical frame is chosen already; --canonical-scorer "
                             "needs the recording folder")
        extraction = source
    elif (source / RECORDING_FILE).is_file():
        extraction = args.out / EXTRACTION_DIR
        if not is_extracted(extraction) or _scorer_of(extraction) not in (scorer.name, None):
            save_extraction(extract_recording(source, scorer=scorer), extraction)
    else:
        raise ValueError(f"{source}: neither a recording folder ({RECORDING_FILE}) nor an extraction with {PROFILES_FILE}")
    report = make_asset(extraction, args.out)
    verdict = "passed" if report.passed else "FAILED: " + "; ".join(report.failures)
    print(f"{report.fish_id}: {report.n_bones} bones, stage 1 {verdict}{' (cached)' if report.cached else ''}; "
          f"wrote {report.folder / 'fish.xml'}")
    return 0 if report.passed else 1


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``assets`` to the ``v2sf-data`` subcommands."""
    command = add_command(commands, "assets", _assets,
                          "Make a fish's simulation asset (mesh, skeleton, MJCF) from its recording or extraction.")
    command.add_argument("source", type=Path, metavar="RECORDING_DIR",
                         help="a recording folder (extracted first), or an extraction folder with profiles.npz")
    command.add_argument("--out", type=Path, required=True, metavar="OUT_DIR",
                         help="asset folder: skeleton.json, mesh.glb, mesh.stl, fish.xml")
    command.add_argument("--canonical-scorer", metavar="URL", default=None,
                         help="let a VLM behind this OpenAI-compatible server (e.g. http://127.0.0.1:8000/v1) choose "
                              "the canonical frame among the geometric rule's best; API key from $OPENAI_API_KEY if set "
                              "(default: the geometric rule alone)")
    command.add_argument("--canonical-model", metavar="NAME", default=None,
                         help="the served model's name (with --canonical-scorer), e.g. Qwen/Qwen2.5-VL-7B-Instruct")
    command.add_argument("--canonical-timeout", metavar="S", type=positive_float, default=120.0,
                         help="seconds to wait for the scorer's reply (default: 120)")
