"""The ``rowpilot field`` commands (check, convert), and the field options ``simulate`` and
``vision render`` share."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from rowpilot.cli.status import EXIT_ERROR
from rowpilot.field import FieldError, build_field
from rowpilot.field.choice import FieldChoiceError
from rowpilot.field.derive import DeriveOptions
from rowpilot.field.errors import Where
from rowpilot.field.io import FORMATS, format_of, read_definition, save_field
from rowpilot.field.model import Field, FieldDefinition
from rowpilot.planning import plan_passes
from rowpilot.planning.summary import summarize, summary_lines

if TYPE_CHECKING:
    from rowpilot.route_check import RouteFit

FEATURE_HELP = "which field of several in a GeoJSON or KML file: its number (from 1) or name"


def _field_choice(exc: FieldChoiceError) -> int:
    """List the fields of a farm register and say how to pick one."""
    print(f"fields in {exc.where.file}:")
    print("\n".join(str(c) for c in exc.choices))
    print(f"error: {exc.where}: {exc.problem}: pick one with --feature N|NAME", file=sys.stderr)
    return EXIT_ERROR


def _derive_options(args: argparse.Namespace) -> DeriveOptions | None:
    """The headland derivation the command line asks for (``--headland-width``), if any."""
    width = getattr(args, "headland_width", None)
    bearing = getattr(args, "row_bearing", None)
    if width is None:
        if bearing is not None:
            raise FieldError(
                Where(getattr(args, "path", None) or getattr(args, "src", None) or args.field),
                "--row-bearing sets the rows of a derived field: give --headland-width M too",
            )
        return None
    from rowpilot.planning.route import turn_room

    return DeriveOptions(width, bearing, turn_room)


def _definition(args: argparse.Namespace, path: Path) -> FieldDefinition:
    """The field a command names, with the command line's derivation and boundary margin."""
    defn = read_definition(path, args.feature, _derive_options(args))
    if getattr(args, "boundary_margin", None) is not None:
        defn = defn.with_settings(boundary_margin_m=args.boundary_margin)
    return defn


def _route_fit(field: Field, args: argparse.Namespace) -> RouteFit:
    """The route check of a run on the field, as the command line asks for it."""
    from rowpilot.planning.mission import Mission
    from rowpilot.route_check import check_route

    mission = Mission.for_run(field, args.first_turn)
    return check_route(mission, None, args.generator, args.speed)


#: The slowest speed a run or a route check takes (m/s), as the API's.
MIN_SPEED_MPS = 0.01


def _bad_speed(args: argparse.Namespace) -> bool:
    """Say so, and True, when ``--speed`` is below ``MIN_SPEED_MPS`` (or not a number)."""
    if args.speed is None or (math.isfinite(args.speed) and args.speed >= MIN_SPEED_MPS):
        return False
    print(f"error: --speed must be at least {MIN_SPEED_MPS:g} m/s", file=sys.stderr)
    return True


def _field_check(args: argparse.Namespace) -> int:
    try:
        field = build_field(_definition(args, Path(args.path)))
    except FieldChoiceError as exc:
        return _field_choice(exc)
    if _bad_speed(args):
        return EXIT_ERROR
    plan = plan_passes(field, args.first_turn)
    s = summarize(field, plan)
    fit = _route_fit(field, args)
    if args.json:
        print(json.dumps({**s, "route": fit.to_json()}, indent=2))
    else:
        print(f"source: {args.path} ({format_of(Path(args.path))})")
        print("\n".join(summary_lines(s)))
        print("\n".join(fit.lines()))
    return 0 if fit.fits else EXIT_ERROR


def _field_convert(args: argparse.Namespace) -> int:
    src, dst = Path(args.src), Path(args.dst)
    try:
        defn = _definition(args, src)
    except FieldChoiceError as exc:
        return _field_choice(exc)
    save_field(defn, dst, overwrite=args.force)
    print(f"wrote {dst} ({format_of(dst) if dst.suffix else 'folder'}) from {src}")
    return 0


def _resolve_field(name: str) -> Path:
    path = Path(name)
    if not path.exists() and (Path("fields") / name).exists():
        return Path("fields") / name
    return path


def _field_options(p: argparse.ArgumentParser) -> None:
    """Picking a field of several in a file, and deriving headlands from a boundary alone."""
    p.add_argument("--feature", metavar="N|NAME", help=FEATURE_HELP)
    p.add_argument(
        "--headland-width",
        type=float,
        metavar="M",
        help="derive the headlands (and rows) from the field's boundary: the headland width in "
        "metres, square to the boundary (a farm export has a boundary only)",
    )
    p.add_argument(
        "--boundary-margin",
        type=float,
        metavar="M",
        help="how far the robot may reach beyond the field and headlands where no fence or "
        "ditch bounds them (the paper's remedy, §5): StopOutsideField works on the polygons "
        "grown by it (default: the field's boundary_margin_m, else 0)",
    )
    p.add_argument(
        "--row-bearing",
        type=float,
        metavar="DEG",
        help="with --headland-width: the rows' bearing, degrees clockwise from north (default: "
        "the file's guidance line, else the longest boundary edge)",
    )


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``field`` group: ``field check`` and ``field convert``."""
    field = sub.add_parser("field", help="check and convert field files").add_subparsers(
        dest="field_command", required=True
    )
    p = field.add_parser(
        "check",
        help="validate a field, print its summary and pass count, and check that the route "
        "fits the robot (exit 1 if not)",
    )
    p.add_argument("path", help="a field folder or a .geojson, .kml or TASKDATA.XML file")
    p.add_argument("--first-turn", choices=("left", "right"), help="override the first turn")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--generator",
        choices=("auto", "paper", "smooth"),
        default="auto",
        help="the headland turns the route check sweeps, as simulate --generator (default auto)",
    )
    p.add_argument(
        "--speed",
        type=float,
        help="the speed the route check generates the turns for, m/s (default: the field's)",
    )
    _field_options(p)
    p.set_defaults(func=_field_check)
    p = field.add_parser("convert", help=f"convert between formats ({', '.join(FORMATS)})")
    p.add_argument("src", help="source field folder or file")
    p.add_argument("dst", help="destination: a folder, or a .geojson, .kml or .xml file")
    p.add_argument("--force", action="store_true", help="replace an existing destination")
    _field_options(p)
    p.set_defaults(func=_field_convert)
