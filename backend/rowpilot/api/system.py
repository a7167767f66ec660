"""The composition root: builds the server's parts and chooses the robot (the embedded
simulator; a hardware adapter plugs in here). Nothing else decides that."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rowpilot.api.auth import load_or_create_token
from rowpilot.api.hub import TelemetryHub
from rowpilot.api.settings import ServerSettings
from rowpilot.api.viewer import Viewer3D
from rowpilot.field import Field, build_field
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.io import read_definition
from rowpilot.field.model import FieldDefinition
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.live import ControlLoop
from rowpilot.runs.store import ConflictError, RunStore, RunWriter
from rowpilot.sim.robot import Robot, SimRobot
from rowpilot.sim.simulation import default_gnss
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
        same = [f["id"] for f in self.store.list_fields() if f["name"] == defn.name]
        if same:
            raise ConflictError(
                f"a field named {defn.name!r} exists already (id {same[0]}): give the new one "
                "another name, or delete the old one first"
            )
        field_id = self.store.add_field(defn.name, to_geojson(defn))
        self.fields[field_id] = built
        return field_id, built

    def start(self) -> None:
        """Start the control loop."""
        self.loop.start()

    def close(self) -> None:
        """Stop the loop, flush and close the store, stop the 3D view."""
        self.loop.stop()
        self.writer.close()
        self.store.close()
        if self.viewer is not None:
            self.viewer.stop()


def _initial_field(settings: ServerSettings) -> FieldDefinition:
    path = Path(settings.field)
    if not path.exists():
        path = settings.fields_dir / settings.field
    return read_definition(path)


def build_system(settings: ServerSettings) -> System:
    """Open the store, load the start field, build the loop on the embedded simulator."""
    token = settings.token or load_or_create_token(settings.resolved_token_path)
    settings.db_path.parent.mkdir(parents=True, exist_ok=True)
    store = RunStore(settings.db_path)
    aborted = store.abort_active_runs()
    if aborted:
        log.warning(
            "runs %s were left running by a previous server and are marked aborted", aborted
        )
    writer = RunWriter(settings.db_path)
    hub = TelemetryHub()
    defn = _initial_field(settings)
    built = build_field(defn)
    existing = [f for f in store.list_fields() if f["name"] == defn.name]
    field_id = existing[0]["id"] if existing else store.add_field(defn.name, to_geojson(defn))
    vehicle = VehicleParams()

    def robot_factory(frame: FieldFrame, pose: Pose) -> Robot:
        # The one place that chooses the robot: the embedded simulator (a hardware adapter over
        # NMEA 0183 and CAN implements the same Robot protocol and is chosen here).
        return SimRobot(vehicle, frame, default_gnss(), pose, seed=settings.seed)

    viewer = None
    publish = hub.publish
    if settings.viewer_port is not None:
        view = viewer = Viewer3D(built, settings.host, settings.viewer_port, vehicle)

        def publish(frame: dict[str, Any]) -> None:
            hub.publish(frame)  # consoles first: the 3D view must not delay them
            view.update(frame)

    loop = ControlLoop(
        built,
        vehicle=vehicle,
        robot_factory=robot_factory,
        publish=publish,
        store=store,
        writer=writer,
        seed=settings.seed,
        link_timeout_s=settings.link_timeout_s,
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
    )
    system.fields[field_id] = built
    return system


__all__ = ["System", "build_system"]
