"""Events: every release or suppression change, stop, e-stop and mission step, with a reason.

Events are plain data with a kind and words, so a run's log replays by reading them back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class EventKind(StrEnum):
    """What happened."""

    RELEASED = "released"
    UNRELEASED = "unreleased"
    SUPPRESSED = "suppressed"
    UNSUPPRESSED = "unsuppressed"
    PERCEPTION = "perception"
    HEADLAND_PATH = "headland_path"
    STOP_OUTSIDE_FIELD = "stop_outside_field"
    EMERGENCY = "emergency"
    EMERGENCY_CLEARED = "emergency_cleared"
    MODE = "mode"
    PASS_STARTED = "pass_started"
    PASS_COMPLETED = "pass_completed"
    MISSION_COMPLETE = "mission_complete"
    MAPPED_ROWS = "mapped_rows"


@dataclass(frozen=True, slots=True)
class Event:
    """One event.

    Attributes:
        t_s: time (s) of the control tick it happened in.
        kind: what happened.
        reason: why, in words.
        behaviour: the behaviour concerned, if any.
        data: JSON-ready details (points of a headland path, the contour point outside, ...).
    """

    t_s: float
    kind: EventKind
    reason: str
    behaviour: str | None = None
    data: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready form."""
        out: dict[str, Any] = {"t": self.t_s, "kind": self.kind.value, "reason": self.reason}
        if self.behaviour is not None:
            out["behaviour"] = self.behaviour
        if self.data:
            out["data"] = self.data
        return out
