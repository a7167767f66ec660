"""The ``rowpilot simulate`` command: drive a field autonomously in the simulator."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from rowpilot.cli.field import (
    _bad_speed,
    _definition,
    _field_choice,
    _field_options,
    _resolve_field,
)
from rowpilot.cli.gnss import _gnss_timeouts, _steer_on
from rowpilot.cli.status import EXIT_ERROR
from rowpilot.cli.vision import _camera
from rowpilot.field import build_field
from rowpilot.field.choice import FieldChoiceError
from rowpilot.gnss_policy import policy_from
from rowpilot.headless.interrupts import parse_interrupt


def _simulate(args: argparse.Namespace) -> int:
    # Imported here: the simulator is heavier than the field tools.
    from rowpilot.headless.report import build_report, report_lines
    from rowpilot.headless.simulation import SimConfig, Simulation
    from rowpilot.sensors.gnss_sim import default_gnss
    from rowpilot.sensors.row_camera import RowCameraParams
    from rowpilot.vision.detectors import vision_available

    try:
        field = build_field(_definition(args, _resolve_field(args.field)))
    except FieldChoiceError as exc:
        return _field_choice(exc)
    gnss = default_gnss(
        rate_hz=args.gnss_rate,
        sigma_rtk_fixed_m=args.rtk_sigma,
        heading_sigma_deg=args.heading_sigma,
        noise_correlation_s=args.rtk_correlation,
        correlated_fraction=args.rtk_correlated_fraction,
    )
    if args.mission != "gps" and args.vision == "real" and not vision_available():
        print(
            "error: the real row detector is not installed; use --vision geometric",
            file=sys.stderr,
        )
        return EXIT_ERROR
    if _bad_speed(args):
        return EXIT_ERROR
    try:
        interrupts = tuple(parse_interrupt(text) for text in args.interrupt)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    s = field.settings
    policy = policy_from(args.gnss_degraded or s.gnss_degraded, s.gnss_slow_mps, s.gnss_fixed_s)
    if not args.camera_rate > 0.0:
        print("error: --camera-rate must be positive", file=sys.stderr)
        return EXIT_ERROR
    config = SimConfig(
        mission=args.mission,
        vision=args.vision,
        row_frame=args.row_frame,
        row_camera=RowCameraParams(rate_hz=args.camera_rate),
        seed=args.seed,
        speed_mps=args.speed if args.speed is not None else field.settings.speed_mps,
        first_turn=args.first_turn,
        passes=args.passes,
        gnss=gnss,
        generator=args.generator,
        roll_deg=args.roll,
        slope_deg=args.slope_deg,
        roll_compensation=not args.no_roll_compensation,
        gnss_nmea=args.gnss_nmea,
        can=args.can,
        gnss_timeout_s=args.gnss_timeout_s,
        gnss_position_timeout_s=args.gnss_position_timeout_s,
        gnss_policy=policy,
        interrupts=interrupts,
        steer_on=args.steer_on,
    )
    if not (args.gnss_timeout_s > 0.0 and args.gnss_position_timeout_s > 0.0):
        print("error: the GNSS timeouts must be positive", file=sys.stderr)
        return EXIT_ERROR
    sim = Simulation(field, config, camera=_camera(args))
    # The route check the server makes before a run: refuse a route that does not fit.
    from rowpilot.route_check import check_route

    fit = check_route(sim.mission, sim.vehicle, config.generator, config.speed_mps)
    if not fit.fits:
        if not args.allow_misfit:
            print(
                f"error: route does not fit: {fit.shortfall()} (--allow-misfit drives it all "
                "the same)",
                file=sys.stderr,
            )
            return EXIT_ERROR
        print(
            f"warning: route does not fit, driven all the same (--allow-misfit): {fit.shortfall()}",
            file=sys.stderr,
        )
    result = sim.run()
    report = build_report(result)
    report["field"] = field.name
    report["route"] = {
        "fits": fit.fits,
        "line": fit.route_line(),
        "allow_misfit": args.allow_misfit,
    }
    print(
        f"field: {field.name}, speed {config.speed_mps:.2f} m/s, seed {config.seed}, "
        f"{args.generator} headland paths"
        + (
            f", mission {args.mission} ({args.vision} vision, rows placed in the "
            f"{sim.navigator.follow_row.frame} frame)"
            if args.mission != "gps"
            else ""
        )
        + (f", {args.slope_deg:g}° side slope" if args.slope_deg else "")
        + (", steering on each fix" if args.steer_on == "gnss" else "")
        + (", no roll compensation" if args.no_roll_compensation else "")
        + (", GNSS through NMEA" if args.gnss_nmea else "")
        + (", wheel modules on a virtual CAN bus" if args.can else "")
    )
    print("\n".join(report_lines(report)))
    if args.report:
        Path(args.report).write_text(
            json.dumps(_json_ready(report), indent=2, allow_nan=False, default=_nan_none) + "\n"
        )
    if args.rows_geojson:
        from rowpilot.runs.export import group_mapped_rows, mapped_rows_collection

        rows = []
        for m in result.mapped_rows:
            geo = field.frame.point_to_wgs84(m.point.x, m.point.y)
            rows.append(
                {"t": m.point.t_s, "x": m.point.x, "y": m.point.y, "lat": geo.lat, "lon": geo.lon}
            )
        lines = group_mapped_rows(rows, [m.pass_index for m in result.mapped_rows])
        Path(args.rows_geojson).write_text(
            json.dumps(mapped_rows_collection(lines), allow_nan=False) + "\n"
        )
    return 0


def _nan_none(value: object) -> object:
    raise TypeError(f"not JSON serialisable: {value!r}")


def _json_ready(value: Any) -> Any:
    """A report with NaN and infinities as null (JSON has neither; a figure over no samples is
    NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``simulate`` command."""
    p = sub.add_parser("simulate", help="drive a field autonomously in the simulator")
    p.add_argument("field", help="a field folder or file, or the name of one under fields/")
    p.add_argument("--first-turn", choices=("left", "right"), help="operator's first turn")
    p.add_argument("--speed", type=float, help="speed setpoint in m/s (default: the field's)")
    _field_options(p)
    p.add_argument("--passes", type=int, help="passes to drive (default: all)")
    p.add_argument(
        "--allow-misfit",
        action="store_true",
        help="drive a route that does not fit the robot (the route check, as field check "
        "prints it) all the same, with a warning; StopOutsideField still stops it",
    )
    p.add_argument(
        "--interrupt",
        action="append",
        default=[],
        metavar="T:KIND",
        help="interrupt the run at simulated time T and resume as the operator would; KIND: "
        "estop, rtk-float, rtk-loss, link, crash (repeatable)",
    )
    p.add_argument(
        "--gnss-degraded",
        choices=("hold", "slow", "drive"),
        help="what the robot does with a fix below RTK fixed (default: the field's, else hold)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--report", help="write the figures as JSON to this file")
    p.add_argument(
        "--generator",
        choices=("auto", "paper", "smooth"),
        default="auto",
        help="headland turn type: auto (default: per turn, the quickest that fits), the "
        "paper's B-spline, or the smooth continuous-curvature turn",
    )
    p.add_argument(
        "--gnss-rate",
        type=float,
        choices=(10.0, 20.0),
        default=10.0,
        help="GNSS output rate in Hz (default 10)",
    )
    p.add_argument("--rtk-sigma", type=float, default=0.015, help="RTK position σ in m")
    p.add_argument("--heading-sigma", type=float, default=0.3, help="heading σ in degrees")
    p.add_argument(
        "--rtk-correlation",
        type=float,
        default=5.0,
        help="time constant (s) of the correlated part of the RTK noise; 0: white",
    )
    p.add_argument(
        "--rtk-correlated-fraction",
        type=float,
        default=0.6,
        help="share of the RTK noise variance that is correlated (default 0.6)",
    )
    p.add_argument("--roll", type=float, default=0.0, help="constant roll of the robot in degrees")
    p.add_argument(
        "--slope-deg",
        type=float,
        default=0.0,
        help="the field's side slope in degrees, falling to the right of the first pass",
    )
    p.add_argument(
        "--no-roll-compensation",
        action="store_true",
        help="use the antenna positions as measured, uncorrected for roll (the paper's robot)",
    )
    _steer_on(p)
    p.add_argument(
        "--gnss-nmea",
        action="store_true",
        help="navigation reads the simulated receiver through NMEA 0183 bytes",
    )
    p.add_argument(
        "--can",
        action="store_true",
        help="the simulated wheel modules, hitch, lamps and IMU on a virtual CAN bus",
    )
    _gnss_timeouts(p)
    p.add_argument(
        "--mission",
        choices=("gps", "map-rows", "follow-rows"),
        default="gps",
        help="gps (default): path following by RTK-GPS; map-rows: the same while mapping the "
        "crop rows by camera (the paper's mission); follow-rows: the hoe follows the rows by "
        "camera, GPS for the headland turns",
    )
    p.add_argument(
        "--vision",
        choices=("real", "geometric"),
        default="real",
        help="with the camera: render and detect (default), or the geometric stand-in (fast)",
    )
    p.add_argument(
        "--row-frame",
        choices=("field", "robot"),
        help="where FollowRow places the rows and the hoe: field (by the GNSS, the paper's "
        "mapping) or robot (by the wheels' odometry); default: robot for follow-rows, field "
        "for map-rows",
    )
    p.add_argument(
        "--camera-rate", type=float, default=5.0, help="row camera images per second (default 5)"
    )
    p.add_argument("--camera", help="the camera's camera.toml (default: the paper's camera)")
    p.add_argument(
        "--rows-geojson",
        metavar="FILE",
        help="write the mapped crop rows as GeoJSON (as GET /api/runs/{id}/export.rows.geojson)",
    )
    p.set_defaults(func=_simulate)
