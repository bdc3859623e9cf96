"""``v2sf-leaderboard``: tables and pages from a folder of results."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from leaderboard.reference import paper_tables, reference_markdown
from v2sf_data.argparsing import add_command, make_parser, run


def _reference(args: argparse.Namespace) -> None:
    print(json.dumps(paper_tables(), indent=2) if args.format == "json" else reference_markdown(), end="")


def build_parser() -> argparse.ArgumentParser:
    parser, commands = make_parser("v2sf-leaderboard", "Leaderboard tables, plots and pages from evaluation results.")
    reference = add_command(commands, "reference", _reference, "Print the published paper's tables (reference rows, never ranked).")
    reference.add_argument("--format", choices=("md", "json"), default="md", help="output format (default: md)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
