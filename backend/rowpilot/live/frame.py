"""The telemetry frame, defined once: the live loop builds each tick's frame as this model
(``live/telemetry.py``); the WebSocket's ``telemetry`` message is its JSON, the stored sample is
taken from it, and the OpenAPI schema (and so the console's generated TypeScript types) comes
from it (``api/schemas`` names it). ``GET /api/state`` answers the last one."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.json_schema import SkipJsonSchema

from rowpilot.sensors.fix import FixQuality
from rowpilot.supervisor import MissionKind
from rowpilot.wire import Mode, ResponseModel


class TelemetryPose(ResponseModel):
    """The robot middle's pose as path following steers on it (the fixes fused with the wheels'
    odometry; each fix as it comes with ``steer_on="gnss"``), in the field frame and in WGS 84."""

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


class MountingEstimate(ResponseModel):
    """The row camera's mounting as the last calibration from the images estimated it."""

    tilt_deg: float = Field(description="optical axis from the vertical")
    roll_deg: float = Field(description="roll about the forward axis, positive right side down")
    height_m: float = Field(description="lens height above the ground")
    images: int = Field(description="images with three rows found at the estimate")
    spacing_m: float | None = Field(description="the rows' median spacing at the estimate")


class CameraMounting(ResponseModel):
    """The row camera's mounting, refined online from the images (``vision/mounting.py``)."""

    tilt_deg: float = Field(description="the tilt the detector looks through now")
    roll_deg: float = Field(description="the roll the detector looks through now")
    height_m: float = Field(description="the height the detector looks through now")
    estimate: MountingEstimate | None = Field(description="the last estimate; null before one")
    estimates: int = Field(description="calibrations made in this run's camera")
    adopted: int = Field(description="estimates taken (two in a row agreeing)")
    failed: int = Field(description="calibrations that found too few rows")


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
    mounting: CameraMounting | None = Field(
        default=None,
        description="the camera's mounting refined from the images; null for a detector that "
        "renders no images (the geometric stand-in) or a robot's own camera",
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

    # Built by field name in the loop (``pass_``), sent by alias (``pass``).
    model_config = ConfigDict(populate_by_name=True)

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
