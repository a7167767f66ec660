"""The ``rowpilot gnss`` commands (read: an NMEA 0183 log), and the GNSS timeout options
``simulate`` and ``serve`` share."""

from __future__ import annotations

import argparse
import json
import sys

#: Exit status of ``rowpilot gnss read`` when the log cannot be read.
EXIT_UNREADABLE = 2


def _gnss_read(args: argparse.Namespace) -> int:
    from collections.abc import Iterator
    from typing import BinaryIO

    from rowpilot.hw.nmea import summarize_nmea

    def chunks(f: BinaryIO) -> Iterator[bytes]:
        while block := f.read(1 << 16):
            yield block

    try:
        with open(args.file, "rb") as f:
            summary = summarize_nmea(chunks(f))
    except OSError as exc:
        print(f"error: {args.file}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_UNREADABLE
    if args.json:
        print(json.dumps(summary.to_json()))
    else:
        print(f"file: {args.file}")
        print("\n".join(summary.lines()))
    return 0


def _gnss_timeouts(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--gnss-timeout-s",
        type=float,
        default=5.0,
        metavar="S",
        help="in autonomous mode a fix below RTK fixed this long stops the robot (default 5)",
    )
    p.add_argument(
        "--gnss-position-timeout-s",
        type=float,
        default=1.0,
        metavar="S",
        help="in autonomous mode no GNSS position this long stops the robot (default 1)",
    )


def _steer_on(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--steer-on",
        choices=("fused", "gnss"),
        default="fused",
        help="what path following steers on: fused (default: the fixes fused with the wheels' "
        "odometry) or gnss (each fix as it comes, the paper's)",
    )


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``gnss`` group: ``gnss read``."""
    gnss = sub.add_parser("gnss", help="GNSS receiver tools (NMEA 0183)").add_subparsers(
        dest="gnss_command", required=True
    )
    p = gnss.add_parser("read", help="summarise an NMEA log: sentences, checksums, fixes, times")
    p.add_argument("file", help="an NMEA 0183 log (as the receiver sent it)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_gnss_read)
