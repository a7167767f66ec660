"""The server's composition root: builds its parts from the settings, and asks
``rowpilot.compose`` (the one place that chooses the robot) for the robot they name:
``--can sim`` (default), ``virtual:NAME``, ``direct`` or a real bus, ``--gnss URL``,
``--gnss-sim-port`` (the simulator's NMEA served over TCP; ``--gnss`` at that port closes the loop
over TCP), ``--camera-device``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from rowpilot.api import reads
from rowpilot.api.auth import load_or_create_token
from rowpilot.api.hub import TelemetryHub
from rowpilot.api.settings import ServerSettings
from rowpilot.api.viewer import Viewer3D
from rowpilot.api.worker import WorkerProcess
from rowpilot.behaviours.stop_on_emergency import EmergencyParams
from rowpilot.compose import RobotChoice, SimWorld, robot_factory
from rowpilot.field import Field, build_field
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.io import read_definition
from rowpilot.field.model import FieldDefinition
from rowpilot.geometry import Pose
from rowpilot.live import ControlLoop
from rowpilot.runs.store import ConflictError, RunStore, RunWriter
from rowpilot.sensors.camera import CameraParams
from rowpilot.sim.nmea_receiver import NmeaTcpServer
from rowpilot.survey import SurveyStore
from rowpilot.vehicle.params import VehicleParams

log = logging.getLogger("rowpilot")


@dataclass
class System:
    """Everything the routers use."""

    settings: ServerSettings
    token: str
    store: RunStore
    writer: RunWriter
    hub: TelemetryHub
    loop: ControlLoop
    surveys: SurveyStore
    fields: dict[int, Field] = field(default_factory=dict)
    default_field_id: int = 0
    viewer: Viewer3D | None = None
    nmea_server: NmeaTcpServer | None = None
    robot_description: str = ""
    worker: WorkerProcess = field(default_factory=WorkerProcess)

    def field(self, field_id: int) -> Field | None:
        """A stored field, checked and projected (cached)."""
        cached = self.fields.get(field_id)
        if cached is not None:
            return cached
        row = self.store.get_field(field_id)
        if row is None:
            return None
        built = build_field(parse_geojson(row["geojson"], f"field {field_id}"))
        self.fields[field_id] = built
        return built

    def add_field(self, defn: FieldDefinition) -> tuple[int, Field]:
        """Check and store a field definition.

        Raises:
            FieldError: the definition is invalid.
            ConflictError: a stored field already has its name (names pick fields in the
                console and the CLI, so they stay unique).
        """
        built = build_field(defn)
        field_id = self.add_checked(built.definition.name, to_geojson(built.definition))
        self.fields[field_id] = built
        return field_id, built

    def add_checked(self, name: str, geojson: str, version_of: int | None = None) -> int:
        """Store a field already checked (``build_field``; ``name`` as checked) as its GeoJSON;
        it is built here when first used. ``version_of``: the field it is an edit of.

        Raises:
            ConflictError: a stored field already has its name.
        """
        same = [f["id"] for f in self.store.list_fields() if f["name"] == name]
        if same:
            raise ConflictError(
                f"a field named {name!r} exists already (id {same[0]}): give the new one "
                "another name, or delete the old one first"
            )
        return self.store.add_field(name, geojson, checked=True, version_of=version_of)

    def start(self) -> None:
        """Start the control loop, and the worker process for field imports."""
        self.loop.start()
        for _ in range(self.worker.workers):
            self.worker.warm(reads.warm_up)

    def close(self) -> None:
        """Stop the loop, flush and close the store, stop the 3D view."""
        self.loop.stop()
        self.worker.close()
        if self.nmea_server is not None:
            self.nmea_server.close()
        self.writer.close()
        self.store.close()
        if self.viewer is not None:
            self.viewer.stop()


def _initial_field(settings: ServerSettings) -> FieldDefinition:
    path = Path(settings.field)
    if not path.exists():
        path = settings.fields_dir / settings.field
    return read_definition(path)


def check_robot_settings(settings: ServerSettings) -> None:
    """Refuse combinations that name no robot.

    Raises:
        ValueError: with the reason.
    """
    can = settings.can
    if not settings.embedded_simulator:
        from rowpilot.hw.robot import parse_can

        parse_can(can)
        if settings.gnss_url is None:
            raise ValueError(f"the real robot on {can} needs --gnss URL (its GNSS receiver)")
        if settings.gnss_sim_port is not None:
            raise ValueError(
                "--gnss-sim-port serves the embedded simulator's GNSS: not with a real bus"
            )
    elif can == "direct" and settings.gnss_url is not None:
        raise ValueError("--gnss URL needs the hardware robot's adapters: use --can sim")
    if settings.gnss_url is not None:
        from rowpilot.hw.streams import parse_gnss_url

        parse_gnss_url(settings.gnss_url)
    for name in ("gnss_timeout_s", "gnss_position_timeout_s"):
        if not getattr(settings, name) > 0.0:
            raise ValueError(f"--{name.replace('_', '-')} must be positive")


def _reads_own_port(url: str, server: NmeaTcpServer | None) -> bool:
    """Whether a GNSS URL is the embedded simulator's own NMEA port (closed loop over TCP)."""
    if server is None:
        return False
    u = urlsplit(url)
    local = u.hostname in ("127.0.0.1", "localhost", server.address[0])
    return u.scheme == "tcp" and local and u.port == server.address[1]


def robot_choice(settings: ServerSettings, nmea_server: NmeaTcpServer | None) -> RobotChoice:
    """The robot the settings name."""
    url = settings.gnss_url
    return RobotChoice(
        can=settings.can,
        gnss_url=url,
        nmea_out=nmea_server.send if nmea_server is not None else None,
        echo=url is not None and _reads_own_port(url, nmea_server),
        camera_device=settings.camera_device,
        roll_compensation=settings.roll_compensation,
    )


def build_system(settings: ServerSettings) -> System:
    """Open the store, load the start field, build the loop on the robot the settings name.

    Raises:
        ValueError: settings that name no robot.
    """
    check_robot_settings(settings)
    token = settings.token or load_or_create_token(settings.resolved_token_path)
    settings.db_path.parent.mkdir(parents=True, exist_ok=True)
    store = RunStore(settings.db_path)
    interrupted = store.interrupt_active_runs()
    if interrupted:
        log.warning(
            "runs %s were left running by a previous server and are marked interrupted "
            "(POST /api/runs/{id}/resume carries on from their last sample)",
            interrupted,
        )
    writer = RunWriter(settings.db_path)
    hub = TelemetryHub()
    defn = _initial_field(settings)
    built = build_field(defn)
    defn = built.definition  # as checked: its name trimmed
    existing = [f for f in store.list_fields() if f["name"] == defn.name]
    field_id = existing[0]["id"] if existing else store.add_field(defn.name, to_geojson(defn))
    vehicle = VehicleParams()
    if settings.camera_file is not None:
        from rowpilot.vision.camera_config import load_camera

        camera = load_camera(settings.camera_file)  # raises a one-line error naming file/key
    else:
        camera = CameraParams(x_m=vehicle.camera_x_m, y_m=vehicle.camera_y_m)
    nmea_server = None
    if settings.gnss_sim_port is not None and settings.embedded_simulator:
        nmea_server = NmeaTcpServer("127.0.0.1", settings.gnss_sim_port).start()
    choice = robot_choice(settings, nmea_server)
    factory = robot_factory(choice, vehicle, camera, SimWorld(seed=settings.seed))
    description = choice.describe(nmea_server.url if nmea_server is not None else None)

    viewer = None
    publish = hub.publish
    if settings.viewer_port is not None:
        view = viewer = Viewer3D(built, settings.host, settings.viewer_port, vehicle, camera)

        def publish(frame: dict[str, Any]) -> None:
            hub.publish(frame)  # consoles first: the 3D view must not delay them
            view.update(frame)

    loop = ControlLoop(
        built,
        vehicle=vehicle,
        camera=camera,
        robot_factory=factory,
        publish=publish,
        store=store,
        writer=writer,
        seed=settings.seed,
        link_timeout_s=settings.link_timeout_s,
        emergency=EmergencyParams(
            gnss_timeout_s=settings.gnss_position_timeout_s,
            gnss_degraded_stop_s=settings.gnss_timeout_s,
        ),
        steer_on=settings.steer_on,
    )
    system = System(
        settings=settings,
        token=token,
        store=store,
        writer=writer,
        hub=hub,
        loop=loop,
        surveys=SurveyStore(settings.surveys_dir),
        default_field_id=field_id,
        viewer=viewer,
        nmea_server=nmea_server,
        robot_description=description,
    )
    system.fields[field_id] = built
    if interrupted and loop.robot.simulated:
        _put_back(system, interrupted[-1])
    return system


def _put_back(system: System, run_id: int) -> None:
    """The simulator's robot back where the last interrupted run left it (its last measured
    pose), when the run drove the field the robot stands on: after a restart it stands where
    it was, as a real robot would (a real one is where it is)."""
    run = system.store.get_run(run_id)
    if run is None or run["field_id"] is None or run["t_last"] is None:
        return
    field = system.field(run["field_id"])
    if field is None or field.frame != system.loop.robot.frame:
        return
    rows = system.store.samples(run_id, run["t_last"] - 30.0)
    last = next(
        (r for r in reversed(rows) if r["x"] is not None and r["heading"] is not None), None
    )
    if last is not None:
        system.loop.place_robot(Pose(float(last["x"]), float(last["y"]), float(last["heading"])))


__all__ = ["System", "build_system"]
