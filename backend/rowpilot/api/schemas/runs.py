"""Runs (started, their settings, statistics, samples and events) and the control answers (the
emergency stop's)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field

from rowpilot.api.schemas.common import Mode, ResponseModel
from rowpilot.events import EventKind
from rowpilot.field.model import TurnDirection
from rowpilot.runs.store import RunStatus
from rowpilot.sensors.fix import FixQuality
from rowpilot.supervisor import MissionKind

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
    first_pass: int = Field(
        default=1, description="the pass it began at (1-based; a run finishing a field: later)"
    )
    first_pass_from_m: float = Field(
        default=0.0,
        description="a run finishing a field: how far along its first pass it took the work up "
        "(the field's runs had worked it that far from its start; 0: from the start)",
    )
    field_name: str = Field(description="the field's name when the run started")
    mission: MissionKind = Field(
        default="gps", description="the mission (runs stored before missions existed: gps)"
    )
    boundary_margin_m: float = Field(
        default=0.0,
        description="how far the robot could reach beyond the field and headlands (runs stored "
        "before margins existed: 0)",
    )
    gnss_degraded: Literal["hold", "slow", "drive"] = Field(
        default="drive",
        description="what the robot did with a fix below RTK fixed (runs stored before the "
        "graded GNSS policy: drive, the paper's)",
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
    hitch_m: float | None = Field(default=None, description="the hitch's measured height (m)")
    true_x: float | None = Field(default=None, description="the simulator's true x (m)")
    true_y: float | None = Field(default=None, description="the simulator's true y (m)")
    true_heading: float | None = Field(
        default=None, description="the simulator's true heading (rad), CCW from east"
    )
    passes_done: int | None = Field(
        default=None, description="the mission's cursor: passes completed so far"
    )
    pass_entered: bool | None = Field(
        default=None,
        description="the mission's cursor: the hoe has entered the main field on the current pass",
    )
    turn_leg: int | None = Field(
        default=None, description="the leg of a turn planned in legs being driven (0-based)"
    )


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
