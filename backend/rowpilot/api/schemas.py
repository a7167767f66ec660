"""Response models of the REST API: the OpenAPI schema (and the console's generated TypeScript
types) come from these.

Units follow the rest of the code: metres (``_m``), seconds (``t``, ``_s``), radians (``_rad``,
``heading``), degrees (``_deg``; ``lat``/``lon`` WGS 84), m/s (``_mps``). The field frame has x
east, y north, its origin at the field's minimum corner.

A response model drops every key it does not declare, so each model lists every key its route
returns. Except for the telemetry frame, every key is always sent (``null`` where a value is
unknown): :class:`ResponseModel` makes fields with a default required in the schema.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.json_schema import SkipJsonSchema

from rowpilot.events import EventKind
from rowpilot.field.model import TurnDirection
from rowpilot.runs.store import RunStatus
from rowpilot.sensors.fix import FixQuality
from rowpilot.supervisor import MissionKind

Point = tuple[float, float]
"""A field-frame point ``[x, y]`` (m)."""

SurveyLabel = Literal["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "A", "B", "C", "D"]
"""A survey point (``rowpilot.survey.LABELS``)."""

Mode = Literal["manual", "autonomous"]
"""Who drives: the joystick (manual) or the navigation system (autonomous)."""


class ResponseModel(BaseModel):
    """Base of the response models: every key is always sent, so all are required."""

    model_config = ConfigDict(json_schema_serialization_defaults_required=True)


# --- health --------------------------------------------------------------------------------


class Health(ResponseModel):
    """Whether the server and its control loop are alive."""

    status: Literal["ok", "degraded"] = Field(
        description="ok, or degraded: something needs the operator (see problems)"
    )
    problems: list[str] = Field(
        default_factory=list, description="what is wrong, in words (empty when ok)"
    )
    version: str = Field(description="the server's version")
    robot: Literal["simulator", "hardware"] = Field(
        description="the robot driven: the embedded simulator or a real robot (--can, --gnss)"
    )
    robot_description: str = Field(description="how the robot is connected, in words")
    control_rate_hz: float = Field(description="control loop rate (Hz)")
    t: float | None = Field(description="time of the latest telemetry frame (s); null before it")
    mode: Mode | None = Field(description="mode in the latest frame; null before it")
    estop: bool | None = Field(description="emergency stop engaged in the latest frame")
    telemetry_clients: int = Field(description="connected telemetry WebSocket clients")
    control_late_p99_ms: float | None = Field(
        default=None,
        description="how much longer than its period the control loop took from one tick's "
        "start to the next, over the last 30 s: p99 (ms)",
    )
    control_late_max_ms: float | None = Field(
        default=None, description="the same, the latest start (ms); null before 10 ticks"
    )


# --- telemetry -----------------------------------------------------------------------------


class GeoPoint(ResponseModel):
    """A WGS 84 position (degrees)."""

    lat: float
    lon: float


class TelemetryPose(ResponseModel):
    """The robot middle's pose from the GNSS, in the field frame and in WGS 84."""

    x: float = Field(description="field frame, east (m)")
    y: float = Field(description="field frame, north (m)")
    heading: float = Field(description="heading (rad), counter-clockwise from east")
    lat: float = Field(description="WGS 84 latitude (deg)")
    lon: float = Field(description="WGS 84 longitude (deg)")


class TruePose(ResponseModel):
    """The simulator's true pose of the robot middle, in the field frame."""

    x: float = Field(description="field frame, east (m)")
    y: float = Field(description="field frame, north (m)")
    heading: float = Field(description="heading (rad), counter-clockwise from east")


class WheelTelemetry(ResponseModel):
    """One wheel module: its latest measurement and the setpoints transmitted to it."""

    angle_rad: float | None = Field(description="measured wheel angle; null if it went silent")
    speed_mps: float | None = Field(description="measured wheel speed; null if it went silent")
    angle_setpoint_rad: float
    speed_setpoint_mps: float


class BehaviourState(ResponseModel):
    """A behaviour's state in the subsumption architecture."""

    released: bool = Field(description="its release conditions hold")
    suppressed: bool = Field(description="suppressed by another behaviour (or a stop)")


class Perception(ResponseModel):
    """The supervisor's perception flags (the paper's names)."""

    Autonomous: bool = Field(description="the robot is in autonomous mode")
    ActInMidField: bool = Field(description="the actuator (the hitch) is in the main field")
    RowsInViewOfCam: bool = Field(description="the camera sees crop rows")


class Lamps(ResponseModel):
    """The five lamps of the signal tower (white, red, green, yellow, blue), on or off."""

    headland_path_suppressed: bool = Field(description="white: FollowHeadlandPath suppressed")
    emergency: bool = Field(description="red: the remote's emergency button is pressed")
    gps_accurate: bool = Field(description="green: RTK fixed GNSS position")
    manual: bool = Field(description="yellow: manual mode")
    autonomous: bool = Field(description="blue: autonomous mode")


class Hitch(ResponseModel):
    """The three-point hitch."""

    height_m: float = Field(description="measured height")
    target_m: float = Field(description="height OperateHitch drives it to")


class RowLine(ResponseModel):
    """FollowRow's line m through the row positions near the hoe (field frame)."""

    x: float = Field(description="the hoe's foot on the line, east (m)")
    y: float = Field(description="the hoe's foot on the line, north (m)")
    heading: float = Field(description="the line's direction (rad), counter-clockwise from east")


class VisionTelemetry(ResponseModel):
    """The row camera and FollowRow (missions with the camera)."""

    images: int = Field(description="camera images FollowRow received in this run")
    images_added: int = Field(description="images whose row positions were added to C")
    points: int = Field(description="row positions in C")
    reg_points: int = Field(description="positions in C_reg (within 1.5 m of the hoe)")
    row_fitted: bool = Field(description="FollowRow has a line m (RowFitted)")
    line: RowLine | None = Field(description="the line m; null without one")
    row_lateral_error_m: float | None = Field(
        description="εδ, the hoe's lateral error to m (positive left); null without m"
    )
    row_heading_error_rad: float | None = Field(
        description="εθ, the hoe's heading error to m (positive left); null without m"
    )


class StoreHealth(BaseModel):
    """Whether the run store can write (a full disk makes it an alarm, not a log line)."""

    ok: bool
    reason: str | None = Field(default=None, description="why it cannot write; null when ok")


class TelemetryFrame(BaseModel):
    """A telemetry frame, as the WebSocket sends it at the control rate.

    ``GET /api/state`` answers ``{}`` until the control loop has ticked, and only the emergency
    stop's keys (``type``, ``estop``, ``emergency_sources``, ``speed_setpoint_mps``) if the stop
    was pressed before the first tick: every key is optional. A key that is there is not null
    unless its type says so.
    """

    type: Literal["telemetry"] | SkipJsonSchema[None] = None
    t: float | SkipJsonSchema[None] = Field(default=None, description="time of the tick (s)")
    mode: Mode | SkipJsonSchema[None] = None
    estop: bool | SkipJsonSchema[None] = Field(
        default=None, description="the emergency stop is engaged"
    )
    emergency_sources: dict[str, str] | SkipJsonSchema[None] = Field(
        default=None, description="active emergency sources: source -> reason"
    )
    paused: bool | SkipJsonSchema[None] = Field(default=None, description="the run is paused")
    run_id: int | None = Field(default=None, description="the run in progress, or null")
    run_status: Literal["running", "paused"] | None = Field(
        default=None, description="the run in progress: running or paused; null without a run"
    )
    pause_reason: str | None = Field(
        default=None,
        description="why the run is paused (the operator, an emergency stop, the "
        "store); it drives again only when the operator resumes it",
    )
    store: StoreHealth | SkipJsonSchema[None] = Field(
        default=None, description="whether the run store can write"
    )
    pass_: int | None = Field(
        default=None, alias="pass", description="the pass being driven (1-based), or null"
    )
    field_id: int | None = Field(default=None, description="the field of the run, or null")
    mission: MissionKind | None = Field(
        default=None, description="the run's mission (gps, map-rows, follow-rows), or null"
    )
    vision: VisionTelemetry | None = Field(
        default=None, description="the row camera and FollowRow; null without the camera"
    )
    pose: TelemetryPose | None = Field(default=None, description="null without a GNSS position")
    true_pose: TruePose | None = Field(
        default=None, description="the simulator's truth; null on hardware"
    )
    speed_setpoint_mps: float | SkipJsonSchema[None] = Field(
        default=None, description="transmitted speed setpoint of the robot middle"
    )
    speed_mps: float | SkipJsonSchema[None] = Field(
        default=None, description="speed of the robot middle"
    )
    lateral_error_m: float | SkipJsonSchema[None] = Field(
        default=None, description="lateral error of the transmitting behaviour (0 if none)"
    )
    heading_error_rad: float | SkipJsonSchema[None] = Field(
        default=None, description="heading error of the transmitting behaviour (0 if none)"
    )
    gps_quality: FixQuality | SkipJsonSchema[None] = Field(
        default=None, description="fix quality of the latest GNSS reading"
    )
    transmitted: str | None = Field(
        default=None, description="the behaviour whose setpoints were transmitted, or null"
    )
    behaviours: dict[str, BehaviourState] | SkipJsonSchema[None] = Field(
        default=None, description="every behaviour by name"
    )
    perception: Perception | SkipJsonSchema[None] = None
    lamps: Lamps | SkipJsonSchema[None] = None
    hitch: Hitch | SkipJsonSchema[None] = None
    wheels: list[WheelTelemetry] | SkipJsonSchema[None] = Field(
        default=None, description="front left, front right, rear left, rear right"
    )


# --- fields --------------------------------------------------------------------------------


class FieldListItem(ResponseModel):
    """A stored field."""

    id: int
    name: str
    created_at: float = Field(description="when it was stored (s since the epoch)")
    version: int = Field(description="1 for a field as imported; an edit stores the next one")
    lineage: int = Field(description="the id of the field's first version")


class FieldCreated(ResponseModel):
    """A field just stored (from an upload or a survey)."""

    id: int
    name: str
    passes: int = Field(description="passes of its pass plan")


class FieldChoiceItem(ResponseModel):
    """One field of several in an uploaded file."""

    index: int = Field(description="its number, from 1: the form field feature picks it")
    name: str = Field(description="its name in the file, empty when it has none")
    area_ha: float
    inner_rings: int = Field(description="inner rings (no-go zones) it has")
    outline: list[list[float]] = Field(description="its boundary, [longitude, latitude] pairs")


class FieldChoices(ResponseModel):
    """A 422 answer to an upload of several fields with none picked."""

    detail: str
    choices: list[FieldChoiceItem]


class FieldImportError(BaseModel):
    """A 422 answer to an upload: what is wrong, and for a file of several fields with none
    picked, the fields to pick from (``choices``, absent otherwise)."""

    detail: str = Field(description="the file and the line or feature, and what is wrong")
    choices: list[FieldChoiceItem] | None = Field(
        default=None, description="a file of several fields: each, to pick with feature=N"
    )


class FieldVersionCreated(FieldCreated):
    """An edited field, stored as the next version of its lineage."""

    version: int
    lineage: int = Field(description="the id of the field's first version")


class FieldEditStart(ResponseModel):
    """What the console's field editor starts from."""

    outline: list[Point] = Field(
        description="the whole boundary (main field and headlands), field frame, no closing "
        "vertex: the one a derived field came from"
    )
    headland_width_m: float | None = Field(description="null: the headlands were surveyed")
    row_bearing_deg: float = Field(description="the rows' bearing, clockwise from north")
    guidance: bool = Field(description="the rows follow the file's guidance line")
    no_go: list[list[Point]] = Field(description="no-go zones, field frame, no closing vertex")


class GeoJsonFeature(ResponseModel):
    """A GeoJSON feature (RFC 7946; positions ``[lon, lat]``)."""

    type: Literal["Feature"]
    geometry: dict[str, Any] | None
    properties: dict[str, Any]


class GeoJsonFeatureCollection(ResponseModel):
    """A GeoJSON FeatureCollection (RFC 7946; positions ``[lon, lat]``)."""

    type: Literal["FeatureCollection"]
    features: list[GeoJsonFeature]


class FieldGeoJson(GeoJsonFeatureCollection):
    """A field definition as GeoJSON: features with ``properties.role`` field, headland or
    row; the field feature carries the settings."""

    name: str


class HeadlandLayoutInfo(ResponseModel):
    """Where the headlands come from: surveyed, or derived from the boundary alone."""

    layout: Literal["surveyed", "end headlands", "headland ring"] = Field(
        description="surveyed; end headlands (the two end edges moved in by the headland width, "
        "the sides by the outer pass clearance); headland ring (every edge moved in)"
    )
    headland_width_m: float | None = Field(
        default=None, description="the headland width asked for (derived only)"
    )
    row_bearing_deg: float | None = Field(
        default=None, description="the rows' bearing, clockwise from north (derived only)"
    )
    direction_from: Literal["guidance line", "row bearing", "longest edge"] | None = Field(
        default=None, description="what gave the rows' direction (derived only)"
    )


class FieldSummary(ResponseModel):
    """Areas, row bearing, widths and pass counts of a field and its pass plan."""

    name: str
    origin: GeoPoint = Field(description="the field frame's origin (its minimum corner)")
    main_area_m2: float
    headland_areas_m2: list[float]
    row_bearing_deg: float = Field(description="bearing of the first row A→B, clockwise from N")
    rows: int = Field(description="surveyed rows")
    row_spacing_m: float
    working_width_m: float = Field(description="distance between passes")
    speed_mps: float = Field(description="the field's speed setpoint")
    first_turn: TurnDirection = Field(description="turn at the first headland reached")
    first_headland: int = Field(description="the first headland reached (1 or 2)")
    first_turn_leads_into_field: bool = Field(
        description="false: the first turn leads out of the field (the robot will stop there)"
    )
    headland_turns: dict[str, TurnDirection] = Field(
        description="turning direction per headland ('1', '2')"
    )
    headlands: HeadlandLayoutInfo
    boundary_margin_m: float = Field(
        description="how far the robot may reach beyond the field and headlands (0: not at all)"
    )
    cells: int = Field(description="parts of the main field worked one after another")
    transits: int = Field(description="drives through the headland from one cell to the next")
    no_go_zones: int = Field(description="no-go zones (ponds, poles): outside the field")
    passes: int
    total_pass_length_m: float
    uncovered_behind_first_row_m: float
    uncovered_beyond_last_pass_m: float


class PlannedPass(ResponseModel):
    """One pass over the main field, straight or curved, in driving order."""

    index: int = Field(description="driving order, 0 for the first row A→B")
    start: Point = Field(description="where it enters the main field")
    end: Point = Field(description="where it leaves the main field")
    path: list[Point] = Field(
        description="the waypoints from start to end: [start, end] for a straight pass, the "
        "curve for a curved one"
    )
    offset_m: float = Field(description="distance from the first row, across the rows")
    length_m: float = Field(description="length along the path")
    heading_rad: float = Field(
        description="driving direction at the start (a curve's start tangent), "
        "counter-clockwise from east"
    )
    end_headland: int = Field(
        description="the headland it ends in (1 or 2; 3 and on: around a no-go zone)"
    )
    turn: TurnDirection | None = Field(description="turn at its end; null for the last pass")
    cell: int = Field(description="the part of the main field it works (0 for a field in one)")
    transit: list[Point] = Field(
        description="the path through the headland from its end to the next pass, in another "
        "cell (empty: a headland turn leads there)"
    )


class FieldFrameGeometry(ResponseModel):
    """The field in its frame, and the frame itself.

    WGS 84 to the field frame: ``+proj=tmerc +lat_0=<lat0_deg> +lon_0=<lon0_deg> +k=1 +x_0=0
    +y_0=0 +ellps=WGS84``, then subtract ``x0_m``/``y0_m``.
    """

    origin: GeoPoint = Field(description="WGS 84 position of the frame's origin (0, 0)")
    lat0_deg: float = Field(description="latitude of the projection centre")
    lon0_deg: float = Field(description="central meridian")
    x0_m: float = Field(description="projected easting of the origin (subtract from x)")
    y0_m: float = Field(description="projected northing of the origin (subtract from y)")
    main: list[Point] = Field(description="main field polygon (no closing vertex)")
    headlands: list[list[Point]] = Field(description="headland polygons (no closing vertex)")
    rows: list[tuple[Point, Point]] = Field(description="surveyed rows, [start, end]")
    row_paths: list[list[Point]] = Field(
        description="the rows' vertices, start to end (more than two for a curved row)"
    )
    no_go: list[list[Point]] = Field(description="no-go zones (no closing vertex)")


class FieldDetail(ResponseModel):
    """A field's geometry (WGS 84 GeoJSON and field frame) and pass plan."""

    id: int
    name: str
    version: int = Field(description="1 for a field as imported; an edit stores the next one")
    lineage: int = Field(description="the id of the field's first version")
    edit: FieldEditStart
    summary: FieldSummary
    pass_plan: list[PlannedPass]
    geojson: FieldGeoJson
    frame: FieldFrameGeometry


# --- surveys -------------------------------------------------------------------------------


class SurveyPointView(ResponseModel):
    """A captured survey point."""

    lat: float = Field(description="WGS 84 (deg), the average of the samples")
    lon: float = Field(description="WGS 84 (deg), the average of the samples")
    fix: FixQuality = Field(description="the worst fix among the samples")
    samples: int = Field(description="GNSS readings averaged")
    time: str = Field(description="capture time, ISO 8601 UTC")
    std_m: float = Field(description="horizontal standard deviation of the samples")


class SurveyView(ResponseModel):
    """A survey: its points and what is still missing."""

    name: str
    created: str = Field(description="creation time, ISO 8601 UTC")
    points: dict[str, SurveyPointView] = Field(description="captured points by label")
    missing: list[SurveyLabel] = Field(description="labels not yet captured, in survey order")
    next: SurveyLabel | None = Field(description="the next point to capture; null when complete")
    next_meaning: str | None = Field(description="where the next point is, in words")
    labels: dict[str, str] = Field(description="every label and where its point is")


class SurveyListItem(ResponseModel):
    """A stored survey in the list."""

    name: str
    broken: str | None = Field(
        description="why the survey's file cannot be read (it can only be deleted); null when "
        "it can"
    )


# --- runs ----------------------------------------------------------------------------------


class RunStarted(ResponseModel):
    """A run just started."""

    id: int


class RunControlResult(ResponseModel):
    """What was done to the run in progress."""

    id: int
    action: Literal["stop_run", "pause", "resume"]
    status: Literal["running", "paused", "stopped"] = Field(description="the run's status now")
    reason: str | None = Field(default=None, description="why it is paused or stopped")
    stored: bool = Field(
        default=True,
        description="the store has the new status; false: it cannot write now and stores it "
        "once it can (see GET /api/health)",
    )


class RunSettings(ResponseModel):
    """What a run was started with."""

    first_turn: TurnDirection
    speed_mps: float
    passes: int | None = Field(description="passes to drive; null for every pass of the plan")
    field_name: str = Field(description="the field's name when the run started")
    mission: MissionKind = Field(
        default="gps", description="the mission (runs stored before missions existed: gps)"
    )
    boundary_margin_m: float = Field(
        default=0.0,
        description="how far the robot could reach beyond the field and headlands (runs stored "
        "before margins existed: 0)",
    )
    allow_misfit: bool = Field(
        default=False,
        description="whether the operator started it over a route that does not fit (runs "
        "stored before the route check: false)",
    )
    route_misfit: str | None = Field(
        default=None,
        description="what did not fit when it was started with allow_misfit, in words; else null",
    )


class ErrorStats(ResponseModel):
    """Standard deviation, mean, minimum and maximum of an error; null without samples."""

    std: float | None = None
    mean: float | None = None
    min: float | None = None
    max: float | None = None


class PassStats(ResponseModel):
    """The errors over one pass in the main field (FollowPath transmitting), as Figs 5 and 6."""

    model_config = ConfigDict(populate_by_name=True, extra="allow")

    pass_: int = Field(alias="pass", description="the pass (1-based)")
    samples: int
    t_start_s: float
    t_end_s: float
    lateral_error_cm: ErrorStats
    heading_error_rad: ErrorStats
    true_lateral_error_cm: ErrorStats | None = Field(
        default=None, description="against the simulator's true pose; null on a real robot"
    )
    true_heading_error_rad: ErrorStats | None = None


class TurnStats(ResponseModel):
    """The errors over one headland turn (FollowHeadlandPath transmitting), as Figs 8 and 9."""

    model_config = ConfigDict(extra="allow")

    from_pass: int = Field(description="the pass the turn starts from (1-based)")
    t_start_s: float
    t_end_s: float
    start_lateral_error_cm: float | None = None
    start_heading_error_rad: float | None = None
    max_lateral_error_cm: float | None = None
    max_heading_error_rad: float | None = None
    true_max_lateral_error_cm: float | None = None
    exit_t_s: float | None = Field(default=None, description="when the hoe left the headland")
    exit_lateral_error_cm: float | None = Field(
        default=None, description="averaged over 0.3 m of hoe travel either side of the exit"
    )
    exit_heading_error_rad: float | None = None
    exit_sample_lateral_error_cm: float | None = None
    exit_sample_heading_error_rad: float | None = None
    true_exit_lateral_error_cm: float | None = None


class RunStats(ResponseModel):
    """A run's paper-style statistics, stored when it ends."""

    model_config = ConfigDict(extra="allow")

    passes: list[PassStats] = Field(default_factory=list)
    turns: list[TurnStats] = Field(default_factory=list)
    passes_completed: int | None = None
    pass_count: int | None = None
    stopped_outside_field: bool | None = None
    emergency: dict[str, str] = Field(
        default_factory=dict, description="emergency sources active at the end"
    )


class Run(ResponseModel):
    """A stored run."""

    id: int
    field_id: int | None = Field(description="null once the field is deleted")
    field_name: str | None = Field(description="the field's current name; null once deleted")
    started_at: float = Field(description="s since the epoch")
    ended_at: float | None = Field(description="s since the epoch; null while it runs")
    status: RunStatus
    settings: RunSettings
    outcome: str | None = Field(description="how it ended, in words")
    stats: RunStats | None = Field(description="paper-style statistics once it ended")


class RunDetail(Run):
    """A stored run, with counts and the time span of its samples."""

    sample_count: int
    event_count: int
    t_first: float | None = Field(description="time of the first sample (s); null without any")
    t_last: float | None = Field(description="time of the last sample (s); null without any")
    pause_reason: str | None = Field(
        default=None, description="why the run in progress is paused (null: not paused)"
    )


class Sample(ResponseModel):
    """One telemetry sample of a run (``rowpilot.runs.store.SAMPLE_COLUMNS``); null where the
    value was unknown."""

    t: float = Field(description="s on the run's clock")
    x: float | None = Field(description="field frame, east (m)")
    y: float | None = Field(description="field frame, north (m)")
    heading: float | None = Field(description="rad, counter-clockwise from east")
    lat: float | None = Field(description="WGS 84 (deg)")
    lon: float | None = Field(description="WGS 84 (deg)")
    speed_mps: float | None
    speed_setpoint_mps: float | None
    lateral_error_m: float | None
    heading_error_rad: float | None
    gps_quality: FixQuality | None = Field(description="fix quality of the latest GNSS reading")
    behaviour: str | None = Field(description="the behaviour whose setpoints were transmitted")
    pass_index: int | None = Field(description="the pass being driven (0-based)")
    act_in_mid_field: bool | None
    rows_in_view: bool | None
    mode: Mode | None
    estop: bool | None
    behaviours: int | None = Field(default=None, description="bitmask of behaviour states")
    wheel_fl_rad: float | None = Field(default=None, description="front left wheel angle")
    wheel_fr_rad: float | None = Field(default=None, description="front right wheel angle")
    wheel_rl_rad: float | None = Field(default=None, description="rear left wheel angle")
    wheel_rr_rad: float | None = Field(default=None, description="rear right wheel angle")


class RunEvent(ResponseModel):
    """An event of a run: a behaviour switch, headland path, stop, mode or mission step."""

    t: float = Field(description="s on the run's clock")
    kind: EventKind
    behaviour: str | None = Field(description="the behaviour concerned, if any")
    reason: str = Field(description="why, in words")
    data: dict[str, Any] = Field(description="details (a headland path's points, ...)")


# --- control -------------------------------------------------------------------------------


class Ok(ResponseModel):
    """The command was taken."""

    ok: bool


class EStopState(ResponseModel):
    """The emergency stop's state."""

    estop: bool = Field(description="engaged")
    sources: dict[str, str] = Field(description="active sources: source -> reason")


class EStopResult(ResponseModel):
    """The emergency stop after pressing or resetting it."""

    estop: bool = Field(description="still engaged")
    sources: list[str] = Field(description="active sources, sorted")


class EStopPressed(EStopResult):
    """The emergency stop after pressing it."""

    engaged: str | None = Field(
        default=None, description="the source this call engaged (pressing: always console)"
    )
    source: str | None = Field(
        default=None, description="who pressed it, as the body said (trimmed; for the log)"
    )
    reason: str | None = Field(default=None, description="why, as the body said (trimmed)")
    run_paused: int | None = Field(
        default=None, description="the run the stop paused (it stays paused after a reset)"
    )
