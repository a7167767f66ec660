"""The run in progress on the live loop."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any

from rowpilot.field.model import Field
from rowpilot.planning.mission import Mission
from rowpilot.runs.lifecycle import PauseCause
from rowpilot.runs.stats import Samples
from rowpilot.supervisor import MissionKind


@dataclass
class LiveRun:
    """The run in progress."""

    id: int
    field_id: int
    field: Field
    mission: Mission
    settings: dict[str, Any]
    started_t: float
    samples: Samples = dc_field(default_factory=Samples)
    status: str = "running"
    mission_kind: MissionKind = "gps"
    mapped_points: int = 0
    pause_reason: str | None = None
    pause_cause: PauseCause | None = None
    #: A resumed run waits in manual mode for the robot's first position (a simulator put back
    #: where the run stopped has none yet), then goes autonomous.
    awaiting_fix: bool = False
