"""The telemetry frame the WebSocket sends at the control rate (``GET /api/state`` answers the
last one), and its parts: defined with the loop that builds it (``live/frame.py``)."""

from __future__ import annotations

from rowpilot.live.frame import (
    BehaviourState,
    Hitch,
    Lamps,
    Perception,
    RowLine,
    StoreHealth,
    TelemetryFrame,
    TelemetryPose,
    TruePose,
    VisionTelemetry,
    WheelTelemetry,
)

__all__ = [
    "BehaviourState",
    "Hitch",
    "Lamps",
    "Perception",
    "RowLine",
    "StoreHealth",
    "TelemetryFrame",
    "TelemetryPose",
    "TruePose",
    "VisionTelemetry",
    "WheelTelemetry",
]
