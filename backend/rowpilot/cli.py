"""The ``rowpilot`` command line. Errors print one ``error:`` line and exit non-zero."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import select
import signal
import socket
import sqlite3
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rowpilot import __version__
from rowpilot.field import FieldError, FieldSettings, build_field
from rowpilot.field.choice import FieldChoiceError
from rowpilot.field.derive import DeriveOptions
from rowpilot.field.errors import Where
from rowpilot.field.io import FORMATS, format_of, load_field, read_definition, save_field
from rowpilot.field.model import Field, FieldDefinition
from rowpilot.planning import plan_passes
from rowpilot.planning.summary import summarize, summary_lines
from rowpilot.sensors.camera import CameraParams
from rowpilot.survey import LABEL_MEANING, LABELS, FixQuality, SurveyError, SurveyPoint, SurveyStore

if TYPE_CHECKING:
    import numpy as np

    from rowpilot.route_check import RouteFit

EXIT_ERROR = 1
FEATURE_HELP = "which field of several in a GeoJSON or KML file: its number (from 1) or name"
#: Exit status when standard output is closed early (``| head``): a shell's for SIGPIPE.
EXIT_PIPE = 128 + signal.SIGPIPE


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


def _store(args: argparse.Namespace) -> SurveyStore:
    return SurveyStore(Path(args.surveys))


def _survey_new(args: argparse.Namespace) -> int:
    settings = FieldSettings(working_width_m=args.working_width, first_turn=args.first_turn)
    _store(args).create(args.name, settings)
    print(f"created survey {args.name}; first point: P1 ({LABEL_MEANING['P1']})")
    return 0


def _survey_capture(args: argparse.Namespace) -> int:
    store = _store(args)
    survey = store.load(args.name)
    point = SurveyPoint(
        args.lat, args.lon, FixQuality(args.fix), args.samples, datetime.now(UTC).isoformat()
    )
    survey = survey.capture(args.label, point, force=args.force)
    store.save(survey)
    nxt = survey.next_label()
    tail = f"next: {nxt} ({LABEL_MEANING[nxt]})" if nxt else "survey complete"
    print(f"captured {args.label} at {args.lat:.9f}, {args.lon:.9f} ({args.fix}); {tail}")
    return 0


def _survey_remove(args: argparse.Namespace) -> int:
    store = _store(args)
    store.save(store.load(args.name).remove(args.label))
    print(f"removed {args.label} from survey {args.name}")
    return 0


def _survey_show(args: argparse.Namespace) -> int:
    survey = _store(args).load(args.name)
    print(f"survey: {survey.name}")
    for label in LABELS:
        p = survey.points.get(label)
        if p is None:
            print(f"  {label:<3} -            ({LABEL_MEANING[label]})")
        else:
            print(
                f"  {label:<3} {p.lat:.9f} {p.lon:.9f}  {p.fix.value}, {p.samples} samples, "
                f"σ {p.std_m * 100:.1f} cm"
            )
    missing = survey.missing()
    print("missing: " + (", ".join(missing) if missing else "none"))
    return 0


def _survey_list(args: argparse.Namespace) -> int:
    for name, broken in _store(args).listing():
        print(name if broken is None else f"{name}  (broken: {broken})")
    return 0


def _survey_delete(args: argparse.Namespace) -> int:
    _store(args).delete(args.name)
    print(f"deleted survey {args.name}")
    return 0


def _survey_to_field(args: argparse.Namespace) -> int:
    survey = _store(args).load(args.name)
    defn = survey.to_definition()
    dst = Path(args.out) if args.out else Path(args.fields) / survey.name
    field = save_field(defn, dst, overwrite=args.force)
    plan = plan_passes(field)
    print(
        f"wrote field {dst}: {len(plan.passes)} passes, working width {field.working_width_m:.3f} m"
    )
    return 0


def _resolve_field(name: str) -> Path:
    path = Path(name)
    if not path.exists() and (Path("fields") / name).exists():
        return Path("fields") / name
    return path


def _simulate(args: argparse.Namespace) -> int:
    # Imported here: the simulator is heavier than the field tools.
    from rowpilot.sensors.row_camera import RowCameraParams, vision_available
    from rowpilot.sim.report import build_report, report_lines
    from rowpilot.sim.simulation import SimConfig, Simulation, default_gnss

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
    if not args.camera_rate > 0.0:
        print("error: --camera-rate must be positive", file=sys.stderr)
        return EXIT_ERROR
    config = SimConfig(
        mission=args.mission,
        vision=args.vision,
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
        + (f", mission {args.mission} ({args.vision} vision)" if args.mission != "gps" else "")
        + (f", {args.slope_deg:g}° side slope" if args.slope_deg else "")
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


def _camera(args: argparse.Namespace) -> CameraParams:
    """The camera of ``--camera FILE``, else the paper's (§2.2)."""
    from rowpilot.vision.camera_config import load_camera

    return load_camera(Path(args.camera)) if args.camera else CameraParams()


def _read_image(name: str) -> np.ndarray | None:
    """A BGR image from a file, or None when it cannot be decoded (OSError if unreadable)."""
    import cv2
    import numpy as np

    data = np.frombuffer(Path(name).read_bytes(), dtype=np.uint8)
    return cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None


def _vision_detect(args: argparse.Namespace) -> int:
    from rowpilot.vision.detect import DetectorParams, RowDetector

    camera = _camera(args)
    detector = RowDetector(camera, DetectorParams(row_spacing_m=args.row_spacing))
    status = 0
    for name in args.images:
        try:
            image = _read_image(name)
        except OSError as exc:
            print(f"error: {name}: {exc.strerror or exc}", file=sys.stderr)
            status = EXIT_ERROR
            continue
        if image is None:
            print(f"error: {name}: not an image file OpenCV can read", file=sys.stderr)
            status = EXIT_ERROR
            continue
        h, w = image.shape[:2]
        if (w, h) != (camera.width_px, camera.height_px):
            print(
                f"error: {name}: the image is {w}×{h} px, the camera's are "
                f"{camera.width_px}×{camera.height_px} (see --camera)",
                file=sys.stderr,
            )
            status = EXIT_ERROR
            continue
        det = detector(image)
        if args.json:
            found = det.rows_found
            record = {
                "file": name,
                "rows_found": found,
                "offset_m": round(det.offset_m, 5) if found else None,
                "heading_rad": round(det.heading_rad, 5) if found else None,
                "ms": round(det.ms, 3),
                "confidence": round(det.confidence, 3),
            }
            print(json.dumps(record), flush=True)
        elif det.rows_found:
            side = "right" if det.offset_m >= 0 else "left"
            print(
                f"{name}: rows, offset {det.offset_m:+.3f} m (row to the {side}), heading "
                f"{det.heading_rad:+.4f} rad, confidence {det.confidence:.2f}, {det.ms:.1f} ms",
                flush=True,
            )
        else:
            print(f"{name}: no rows (confidence {det.confidence:.2f}), {det.ms:.1f} ms", flush=True)
    return status


def _vision_render(args: argparse.Namespace) -> int:
    import csv

    import cv2

    from rowpilot.vision.crop import CropField, CropParams
    from rowpilot.vision.render import CameraRenderer, poses_along_first_pass

    field = load_field(_resolve_field(args.field))
    camera = _camera(args)
    crop = CropField.for_field(
        field, CropParams(row_spacing_m=field.settings.row_spacing_m), seed=args.seed
    )
    renderer = CameraRenderer(camera, crop, seed=args.seed)
    shots = poses_along_first_pass(field, camera, args.count, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "truth.csv").open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            ["file", "t_s", "x_m", "y_m", "pose_heading_rad", "offset_m", "heading_rad"]
        )
        for k, (t_s, pose) in enumerate(shots):
            name = f"frame_{k:04d}.png"
            if not cv2.imwrite(str(out / name), renderer.render(pose, t_s)):
                raise OSError(0, "cannot write the image", str(out / name))
            offset, heading = renderer.render_truth(pose)
            writer.writerow(
                [
                    name,
                    f"{t_s:.3f}",
                    f"{pose.x:.4f}",
                    f"{pose.y:.4f}",
                    f"{pose.heading:.6f}",
                    f"{offset:.5f}",
                    f"{heading:.6f}",
                ]
            )
    print(
        f"wrote {len(shots)} images and truth.csv to {out} (field {field.name}, seed {args.seed})"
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


def _unwritable_folder(path: Path) -> str | None:
    """Why files cannot be made beside ``path`` (its folder created if missing), or None."""
    folder = path.absolute().parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return f"{folder} is not a folder"
    except OSError as exc:
        return f"cannot create the folder {exc.filename or folder}: {exc.strerror}"
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        return f"cannot write in the folder {folder}: {exc.strerror}"
    return None


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from rowpilot.api.app import create_app
    from rowpilot.api.settings import ServerSettings
    from rowpilot.api.system import build_system

    # Refuse a taken port before anything starts (and before a URL is printed).
    with socket.socket(socket.AF_INET6 if ":" in args.host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((args.host, args.port))
        except OSError as exc:
            where = f"{args.host}:{args.port}"
            print(f"error: cannot listen on {where}: {exc.strerror}", file=sys.stderr)
            return EXIT_ERROR
    settings = ServerSettings(
        host=args.host,
        port=args.port,
        field=args.field,
        db_path=Path(args.db),
        token=args.token,
        fields_dir=Path(args.fields),
        surveys_dir=Path(args.surveys),
        allowed_origins=tuple(args.allow_origin or ()),
        allowed_hosts=tuple(args.allowed_host or ()),
        seed=args.seed,
        viewer_port=(args.port + 1 if args.viewer_port is None else args.viewer_port) or None,
        gnss_url=args.gnss,
        gnss_sim_port=args.gnss_sim_port,
        can=args.can,
        camera_device=args.camera_device,
        camera_file=Path(args.camera) if args.camera else None,
        gnss_timeout_s=args.gnss_timeout_s,
        gnss_position_timeout_s=args.gnss_position_timeout_s,
        roll_compensation=not args.no_roll_compensation,
    )
    if args.console:
        settings = replace(settings, console_dir=Path(args.console))
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    # SQLite says only "unable to open database file": name the path and the cause first.
    why = _unwritable_folder(settings.db_path)
    if why is not None:
        print(f"error: --db {settings.db_path}: {why}", file=sys.stderr)
        return EXIT_ERROR
    try:
        system = build_system(settings)
    except sqlite3.Error as exc:
        print(f"error: --db {settings.db_path}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as exc:  # python-can's and pyserial's errors: one line, no traceback
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    app = create_app(system)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning")
    server = uvicorn.Server(config)
    host = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
    where = "given with --token" if args.token else f"kept in {settings.resolved_token_path}"
    print(f"Rowpilot on http://{host}:{args.port}/  (API docs: http://{host}:{args.port}/docs)")
    if system.viewer is not None:
        print(f"3D view on http://{host}:{system.viewer.port}/")
    print(f"robot: {system.robot_description}")
    if system.nmea_server is not None:
        print(f"simulated GNSS NMEA on {system.nmea_server.url}")
    print(f"operator token: {system.token}  ({where})", flush=True)
    with contextlib.suppress(KeyboardInterrupt):  # uvicorn re-raises Ctrl-C after shutting down
        server.run()
    return 0


def _openapi(args: argparse.Namespace) -> int:
    # The schema without a running system: the routes are the same.
    from fastapi import FastAPI

    from rowpilot.api import errors
    from rowpilot.api.app import ROUTERS

    app = FastAPI(title="Rowpilot", version=__version__)
    for router in ROUTERS:
        app.include_router(router)
    errors.install(app)
    text = json.dumps(app.openapi(), indent=2) + "\n"
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = argparse.ArgumentParser(prog="rowpilot", description=__doc__)
    parser.add_argument("--version", action="version", version=f"rowpilot {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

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
        "--camera-rate", type=float, default=5.0, help="row camera images per second (default 5)"
    )
    p.add_argument("--camera", help="the camera's camera.toml (default: the paper's camera)")
    p.add_argument(
        "--rows-geojson",
        metavar="FILE",
        help="write the mapped crop rows as GeoJSON (as GET /api/runs/{id}/export.rows.geojson)",
    )
    p.set_defaults(func=_simulate)

    vision = sub.add_parser("vision", help="crop row detection in camera images").add_subparsers(
        dest="vision_command", required=True
    )
    p = vision.add_parser("detect", help="find the crop rows in image files (εδ_img, εθ_img)")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="image files from the row camera")
    p.add_argument("--camera", help="the camera's camera.toml (default: the paper's camera)")
    p.add_argument(
        "--row-spacing", type=float, default=0.5, help="distance between rows in m (default 0.5)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object per image")
    p.set_defaults(func=_vision_detect)
    p = vision.add_parser("render", help="render camera images along a field's first pass")
    p.add_argument("field", help="a field folder or file, or the name of one under fields/")
    p.add_argument("--out", required=True, help="folder for the PNG images and truth.csv")
    p.add_argument("--count", type=int, default=20, help="number of images (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the crop and the light (default 0)")
    p.add_argument("--camera", help="the camera's camera.toml (default: the paper's camera)")
    p.set_defaults(func=_vision_render)

    p = sub.add_parser(
        "serve", help="run the server on the embedded simulator or the real robot (CAN, NMEA)"
    )
    p.add_argument("--host", default="127.0.0.1", help="listen address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument(
        "--field",
        default="wageningen-2008",
        help="field the robot starts on: a name under fields/ or a path",
    )
    p.add_argument("--db", default="rowpilot.sqlite", help="run store (default rowpilot.sqlite)")
    p.add_argument("--token", help="operator token (default: generated and kept beside --db)")
    p.add_argument("--fields", default="fields", help="field folder root (default: fields)")
    p.add_argument("--surveys", default="surveys", help="survey folder (default: surveys)")
    p.add_argument(
        "--allow-origin",
        action="append",
        help="a browser origin allowed on the WebSocket besides the server's own",
    )
    p.add_argument(
        "--allowed-host",
        action="append",
        metavar="NAME",
        help="a Host name the server answers to besides the listen address, localhost and "
        "(with --host 0.0.0.0) this machine's addresses; '*': any (repeatable)",
    )
    p.add_argument("--seed", type=int, default=0, help="simulator seed (default 0)")
    p.add_argument("--console", help="the built console to serve at / (default: frontend/dist)")
    p.add_argument(
        "--viewer-port",
        type=int,
        help="port of the viser 3D view (default: --port + 1; 0: no 3D view)",
    )
    p.add_argument(
        "--gnss",
        metavar="URL",
        help="the GNSS receiver's NMEA: tcp://HOST:PORT, serial:///dev/ttyUSB0?baud=115200, "
        "udp://:PORT, file:///log.nmea (default: the embedded simulator's receiver)",
    )
    p.add_argument(
        "--gnss-sim-port",
        type=int,
        metavar="PORT",
        help="serve the embedded simulator's GNSS as NMEA on this loopback TCP port (0: any)",
    )
    p.add_argument(
        "--can",
        default="sim",
        metavar="BUS",
        help="INTERFACE:CHANNEL of the CAN bus (socketcan:can0: the real robot); sim "
        "(default): the embedded simulator on a virtual bus; virtual:NAME: the same on a "
        "named channel; direct: the embedded simulator without a bus",
    )
    p.add_argument(
        "--camera",
        metavar="FILE",
        help="the row camera's camera.toml (default: the paper's camera)",
    )
    p.add_argument(
        "--camera-device",
        metavar="DEVICE",
        help="the row camera: a V4L2 device (/dev/video0) or a video file (default: the "
        "embedded simulator's rendered camera)",
    )
    p.add_argument(
        "--no-roll-compensation",
        action="store_true",
        help="use the antenna positions as measured, uncorrected for roll",
    )
    _gnss_timeouts(p)
    p.set_defaults(func=_serve)

    p = sub.add_parser("openapi", help="print the server's OpenAPI schema (for generated clients)")
    p.add_argument("--out", help="write it to this file instead of standard output")
    p.set_defaults(func=_openapi)

    gnss = sub.add_parser("gnss", help="GNSS receiver tools (NMEA 0183)").add_subparsers(
        dest="gnss_command", required=True
    )
    p = gnss.add_parser("read", help="summarise an NMEA log: sentences, checksums, fixes, times")
    p.add_argument("file", help="an NMEA 0183 log (as the receiver sent it)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_gnss_read)

    survey = sub.add_parser("survey", help="surveys: captured P1..P8 and A..D").add_subparsers(
        dest="survey_command", required=True
    )
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--surveys", default="surveys", help="survey folder (default: surveys)")
    p = survey.add_parser("new", parents=[common], help="start a survey")
    p.add_argument("name")
    p.add_argument("--working-width", type=float, help="working width in m (default: A→B to C→D)")
    p.add_argument("--first-turn", choices=("left", "right"))
    p.set_defaults(func=_survey_new)
    p = survey.add_parser("capture", parents=[common], help="store a captured position")
    p.add_argument("name")
    p.add_argument("label", choices=LABELS)
    p.add_argument("lat", type=float)
    p.add_argument("lon", type=float)
    p.add_argument("--fix", default="rtk_fixed", choices=[f.value for f in FixQuality])
    p.add_argument("--samples", type=int, default=1, help="number of averaged samples")
    p.add_argument("--force", action="store_true", help="accept a fix worse than RTK fixed")
    p.set_defaults(func=_survey_capture)
    p = survey.add_parser("remove", parents=[common], help="delete a captured point")
    p.add_argument("name")
    p.add_argument("label", choices=LABELS)
    p.set_defaults(func=_survey_remove)
    p = survey.add_parser("delete", parents=[common], help="delete a survey (a broken one too)")
    p.add_argument("name")
    p.set_defaults(func=_survey_delete)
    p = survey.add_parser("show", parents=[common], help="list a survey's points")
    p.add_argument("name")
    p.set_defaults(func=_survey_show)
    p = survey.add_parser("list", parents=[common], help="list surveys")
    p.set_defaults(func=_survey_list)
    p = survey.add_parser("to-field", parents=[common], help="turn a complete survey into a field")
    p.add_argument("name")
    p.add_argument("--fields", default="fields", help="field folder root (default: fields)")
    p.add_argument("--out", help="destination (default: <fields>/<name>)")
    p.add_argument("--force", action="store_true", help="replace an existing field")
    p.set_defaults(func=_survey_to_field)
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


def _stdout_closed() -> bool:
    """Whether standard output's reader has gone (``| head``); if so, what is still buffered
    goes to /dev/null, so that Python's flush at exit does not complain either."""
    try:
        sys.stdout.flush()
        # Nothing was left to write: ask the pipe itself (no reader: POLLERR).
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        if not any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poll.poll(0)):
            return False
    except (BrokenPipeError, ValueError):
        pass
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return True
