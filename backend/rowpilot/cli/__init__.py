"""The ``rowpilot`` command line. Errors print one ``error:`` line and exit non-zero."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from rowpilot import __version__
from rowpilot.cli import field, gnss, server, simulate, survey, vision
from rowpilot.cli.field import FEATURE_HELP, MIN_SPEED_MPS
from rowpilot.cli.gnss import EXIT_UNREADABLE
from rowpilot.cli.status import EXIT_ERROR, EXIT_PIPE, _stdout_closed
from rowpilot.field import FieldError
from rowpilot.survey import SurveyError

__all__ = [
    "EXIT_ERROR",
    "EXIT_PIPE",
    "EXIT_UNREADABLE",
    "FEATURE_HELP",
    "MIN_SPEED_MPS",
    "build_parser",
    "main",
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = argparse.ArgumentParser(prog="rowpilot", description=__doc__)
    parser.add_argument("--version", action="version", version=f"rowpilot {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    # In this order in --help.
    for group in (field, simulate, vision, server, gnss, survey):
        group.add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        status = func(args)
        sys.stdout.flush()  # here, so that a closed pipe is seen below and not at exit
        return status
    except BrokenPipeError as exc:
        if _stdout_closed():
            return EXIT_PIPE
        print(f"error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
    except (FieldError, SurveyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
    except OSError as exc:
        print(f"error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
    except Exception as exc:
        print(f"error: unexpected {type(exc).__name__}: {exc}", file=sys.stderr)
    return EXIT_ERROR
