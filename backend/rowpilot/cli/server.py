"""The server's commands: ``rowpilot serve`` runs it, ``rowpilot openapi`` prints its
schema."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import socket
import sqlite3
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from rowpilot import __version__
from rowpilot.cli.console_link import WILDCARDS, console_lines, http_url
from rowpilot.cli.gnss import _gnss_timeouts, _steer_on
from rowpilot.cli.status import EXIT_ERROR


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
        steer_on=args.steer_on,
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
    host = "127.0.0.1" if args.host in WILDCARDS else args.host
    where = "given with --token" if args.token else f"kept in {settings.resolved_token_path}"
    url = http_url(host, args.port)
    print(f"Rowpilot on {url}/  (API docs: {url}/docs)")
    if system.viewer is not None:
        print(f"3D view on {http_url(host, system.viewer.port)}/")
    print(f"robot: {system.robot_description}")
    if system.nmea_server is not None:
        print(f"simulated GNSS NMEA on {system.nmea_server.url}")
    print(f"operator token: {system.token}  ({where})")
    colour = sys.stdout.isatty() and os.environ.get("TERM") != "dumb"
    for line in console_lines(args.host, args.port, system.token, qr=not args.no_qr, colour=colour):
        print(line)
    sys.stdout.flush()  # before uvicorn starts: a reader waiting for the link gets it now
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


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``serve`` and ``openapi`` commands."""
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
    _steer_on(p)
    p.add_argument(
        "--no-qr",
        action="store_true",
        help="do not draw the console's log-in link as a QR code",
    )
    _gnss_timeouts(p)
    p.set_defaults(func=_serve)

    p = sub.add_parser("openapi", help="print the server's OpenAPI schema (for generated clients)")
    p.add_argument("--out", help="write it to this file instead of standard output")
    p.set_defaults(func=_openapi)
