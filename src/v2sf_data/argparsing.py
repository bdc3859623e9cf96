"""The command-line conventions shared by the ``v2sf-*`` tools.

Each tool builds a :class:`CommandParser` with subcommands and hands it to :func:`run`:
bad arguments end with exit code 2 and one line on stderr, errors in the data a
command reads end with exit code 1 and one line naming the problem. Anything else that
goes wrong also ends in one line (exit code 1), and ``--debug`` shows its traceback.
"""

from __future__ import annotations

import argparse
import difflib
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from importlib.metadata import PackageNotFoundError, version

Handler = Callable[[argparse.Namespace], int | None]

USAGE_ERROR = 2
DATA_ERROR = 1


def did_you_mean(name: object, choices: Iterable[str]) -> str:
    """``"did you mean 'x'? "`` with the choice closest to ``name``, or ``""`` when none is close: the hint every
    unknown-name error gives before its list of choices."""
    close = difflib.get_close_matches(str(name), list(choices), n=1)
    return f"did you mean {close[0]!r}? " if close else ""

class CommandParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line that points to ``--help``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def make_parser(prog: str, description: str) -> tuple[CommandParser, argparse._SubParsersAction]:
    """A top-level parser with ``--version`` and a required subcommand."""
    parser = CommandParser(prog=prog, description=description)
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error (default: one line)")
    subcommands = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND", required=True)
    return parser, subcommands


def add_command(subcommands: argparse._SubParsersAction, name: str, handler: Handler, help: str) -> CommandParser:
    """Register subcommand ``name``; its ``--help`` shows ``help`` as the description."""
    command = subcommands.add_parser(name, help=help, description=help)
    command.set_defaults(handler=handler)
    return command


def run(parser: CommandParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv``, call the chosen subcommand's handler and return the exit code."""
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (ValueError, OSError) as exc:
        if getattr(args, "debug", False):
            raise
        print(f"{parser.prog} {args.command}: error: {exc}", file=sys.stderr)
        return DATA_ERROR
    except Exception as exc:  # noqa: BLE001 - one line, the traceback only when asked
        if getattr(args, "debug", False):
            raise
        print(f"{parser.prog} {args.command}: error: {type(exc).__name__}: {_one_line(exc)} "
              f"(run '{parser.prog} --debug {args.command} ...' for the traceback)", file=sys.stderr)
        return DATA_ERROR


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:2000]


def positive_float(text: str) -> float:
    """Argument type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """Argument type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def package_version() -> str:
    """The installed version of the ``video2swimfish`` distribution."""
    try:
        return version("video2swimfish")
    except PackageNotFoundError:  # running from a source tree that was never installed
        return "0+unknown"
