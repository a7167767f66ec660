"""The health answer (``GET /api/health``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from rowpilot.api.schemas.common import Mode, ResponseModel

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
