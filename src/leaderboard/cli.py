"""``v2sf-leaderboard``: tables and pages from a folder of results."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from leaderboard.reference import paper_tables, reference_markdown
from leaderboard.site import FORMATS, build
from v2sf_data.argparsing import add_command, make_parser, run


def _reference(args: argparse.Namespace) -> None:
    print(json.dumps(paper_tables(), indent=2) if args.format == "json" else reference_markdown(), end="")


def _build(args: argparse.Namespace) -> None:
    if not args.results.is_dir():
        raise ValueError(f"{args.results}: no such results folder; pass the folder 'v2sf-eval submit --results' wrote into")
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"{args.out}: exists and is not a folder; pass a folder for the site")
    formats = tuple(dict.fromkeys(args.format)) if args.format else FORMATS
    collection, written = build(args.results, args.out, formats, args.physics)
    print(f"{len(collection.submissions)} submission(s) shown, {len(collection.rejected)} file(s) rejected, "
          f"{len(collection.superseded)} superseded; wrote {len(written)} file(s) under {args.out} ({', '.join(formats)})")
    for rejected in collection.rejected:
        print(f"rejected {rejected.file}: {'; '.join(rejected.reasons)}")


def build_parser() -> argparse.ArgumentParser:
    parser, commands = make_parser("v2sf-leaderboard", "Leaderboard tables, plots and pages from evaluation results.")
    reference = add_command(commands, "reference", _reference, "Print the published paper's tables (reference rows, never ranked).")
    reference.add_argument("--format", choices=("md", "json"), default="md", help="output format (default: md)")
    command = add_command(commands, "build", _build,
                        "Build the leaderboard from a folder of result files: tables per task with bootstrap confidence intervals, "
                        "per-species and per-fish breakdowns, figures, and a static site (index.html, one page per submission).")
    command.epilog = ("example: v2sf-leaderboard build results/ --out site/  (then open site/index.html; "
                      "files that fail validation are listed as rejected, with the reason)")
    command.add_argument("results", type=Path, metavar="RESULTS_DIR", help="folder of result JSON files (one per submission run)")
    command.add_argument("--out", type=Path, required=True, metavar="SITE_DIR", help="folder to write into (created if missing)")
    command.add_argument("--physics", metavar="'NAME VERSION'",
                         help="the hydrodynamics to rank, e.g. 'panel 1.0' (default: that of most results; results "
                              "of other physics are listed as rejected, never ranked with these)")
    command.add_argument("--format", action="append", choices=FORMATS, metavar="FORMAT",
                       help="md, html, csv or json; repeat for several (default: all four). html = index.html, "
                            "submissions/*.html and plots/*.svg; md = leaderboard.md; csv = leaderboard.csv; json = leaderboard.json")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
