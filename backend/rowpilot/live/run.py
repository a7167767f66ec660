"""The run in progress on the live loop."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any

from rowpilot.field.model import Field
from rowpilot.geometry import Pose
from rowpilot.planning.mission import Mission
from rowpilot.runs.lifecycle import PauseCause
from rowpilot.runs.resume import JoinPlan, ResumePoint, plan_join
from rowpilot.runs.stats import Samples
from rowpilot.supervisor import MissionKind

#: A position this young counts as a fix to go autonomous on (a resumed run).
FIX_FRESH_S = 0.5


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
    #: Where a resumed run's work stopped, until the robot has a position to join it from.
    resume_from: ResumePoint | None = None

    def join(self, pose: Pose, hoe: tuple[float, float]) -> JoinPlan:
        """How the robot at ``pose`` gets back to where this resumed run's work stopped.

        Raises:
            ResumeError: it cannot from there (``runs.resume.plan_join``).
        """
        assert self.resume_from is not None
        return join_plan(self.id, self.resume_from, self.mission, pose, hoe)


def join_plan(
    run_id: int, point: ResumePoint, mission: Mission, pose: Pose, hoe: tuple[float, float]
) -> JoinPlan:
    """How the robot at ``pose`` gets back to where run ``run_id``'s work stopped, on the pass
    its mission resumes at.

    Raises:
        ResumeError: it cannot from there (``runs.resume.plan_join``).
    """
    line = mission.line(mission.current)
    return plan_join(point, line, hoe, (pose.x, pose.y, pose.heading), run_id)
