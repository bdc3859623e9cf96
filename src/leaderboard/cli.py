"""``v2sf-leaderboard``: tables and pages from a folder of results."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from leaderboard.reference import paper_tables, reference_markdown
from leaderboard.site import FORMATS, build
from v2sf_data.argparsing import add_command, make_parser, positive_int, run
from v2sf_eval.results.schema import SHA256_PATTERN


def _reference(args: argparse.Namespace) -> None:
    print(json.dumps(paper_tables(), indent=2) if args.format == "json" else reference_markdown(), end="")


def _build(args: argparse.Namespace) -> None:
    if not args.results.is_dir():
        raise ValueError(f"{args.results}: no such results folder; pass the folder 'v2sf-eval submit --results' wrote into")
    if args.verify is not None and not args.verify.is_dir():
        raise ValueError(f"{args.verify}: no such folder of policy files; pass the folder holding the submitted files")
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"{args.out}: exists and is not a folder; pass a folder for the site")
    formats = tuple(dict.fromkeys(args.format)) if args.format else FORMATS
    collection, written = build(args.results, args.out, formats, args.physics, dataset=args.dataset, verify=args.verify,
                                source=args.source, verify_fish=args.verify_fish)
    verified = sum(s.verified for s in collection.submissions)
    print(f"{len(collection.submissions)} submission(s) shown ({verified} verified), {len(collection.rejected)} file(s) "
          f"rejected, {len(collection.superseded)} superseded; wrote {len(written)} file(s) under {args.out} "
          f"({', '.join(formats)})")
    if args.verify is not None:
        for submission in collection.submissions:
            print(f"{submission.file}: {submission.verification}")
    for rejected in collection.rejected:
        print(f"rejected {rejected.file}: {'; '.join(rejected.reasons)}")


def _sha256(text: str) -> str:
    if not SHA256_PATTERN.match(text):
        raise argparse.ArgumentTypeError(f"must be 64 lowercase hex digits (a dataset sha256), got {text!r:.80}")
    return text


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
    command.add_argument("--dataset", metavar="SHA256", type=_sha256,
                         help="the dataset (sha256 of its tables) to rank (default: the one verified against, else "
                              "the one most policies were evaluated on; a tie ranks none)")
    command.add_argument("--verify", type=Path, metavar="POLICY_DIR",
                         help="re-run a random sample of each result's episodes from its policy file in POLICY_DIR "
                              "(matched by sha256) and reject results whose records differ; every entry shows "
                              "whether it was verified")
    command.add_argument("--source", help="with --verify: the dataset folder or hub id the results were evaluated on "
                                          "(default: the embedded synthetic set)")
    command.add_argument("--verify-fish", type=positive_int, default=1, metavar="N",
                         help="with --verify: fish per task re-run, every episode of each (default: 1)")
    command.add_argument("--format", action="append", choices=FORMATS, metavar="FORMAT",
                       help="md, html, csv or json; repeat for several (default: all four). html = index.html, "
                            "submissions/*.html and plots/*.svg; md = leaderboard.md; csv = leaderboard.csv; json = leaderboard.json")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
