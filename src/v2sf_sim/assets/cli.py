"""``v2sf-data assets``: the command, registered into ``v2sf-data`` through the
``video2swimfish.data_commands`` entry point (``v2sf_data`` never imports ``v2sf_sim``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2sf_data.argparsing import add_command

EXTRACTION_DIR = "extraction"
"""Inside an asset folder made from a recording: that recording's extraction."""


def _assets(args: argparse.Namespace) -> int:
    from v2sf_data.behavior.extract import extract_recording, is_extracted, save_extraction
    from v2sf_data.behavior.profiles import PROFILES_FILE
    from v2sf_data.recording import RECORDING_FILE
    from v2sf_sim.assets.pipeline import make_asset

    source = args.source
    if (source / PROFILES_FILE).is_file():
        extraction = source
    elif (source / RECORDING_FILE).is_file():
        extraction = args.out / EXTRACTION_DIR
        if not is_extracted(extraction):
            save_extraction(extract_recording(source), extraction)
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
