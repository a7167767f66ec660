"""Where an interrupted run resumes: the mission's cursor and the robot's pose in its last stored
sample, and the turn it was in.

Every sample holds the mission's cursor (``pass_index``, ``passes_done``, ``pass_entered``,
``turn_leg``) with the pose, measured and (in the simulator) true: the last one with a cursor is
where the work stopped, as far as the record knows — after a kill, the samples the writer had not
committed are lost with the rest of the process, and the run goes on from the last that were. A
run stopped between passes resumes in its turn: the headland path is generated again from its
point a and the heading there, which its ``headland_path`` event holds (the generator is
deterministic), and a turn planned in legs goes on at the leg it was on.

Pure: rows in, a :class:`ResumePoint` out, or a :class:`ResumeError` that says why not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rowpilot.events import EventKind


class ResumeError(ValueError):
    """A run that cannot be resumed, with the reason."""


@dataclass(frozen=True, slots=True)
class ResumePoint:
    """Where a run resumes.

    Attributes:
        t: the time of the sample it resumes from (the run's clock).
        pass_index: the pass it was on (or turning towards the next of).
        passes_done: the passes it had completed.
        entered: the hoe had entered the main field on ``pass_index``.
        turn_leg: the leg of a turn planned in legs it was on (None: none).
        pose: the robot middle's measured pose (x, y, heading; field frame), if it had one.
        true_pose: the simulator's true pose, if stored.
        hitch_m: the hitch's height.
        turn_a: in a turn: where its headland path was generated (point a).
        turn_heading: ... and the heading it was generated with.
    """

    t: float
    pass_index: int
    passes_done: int
    entered: bool
    turn_leg: int | None
    pose: tuple[float, float, float] | None
    true_pose: tuple[float, float, float] | None
    hitch_m: float | None
    turn_a: tuple[float, float] | None = None
    turn_heading: float | None = None

    @property
    def turning(self) -> bool:
        """Between passes: the current one completed."""
        return self.passes_done > self.pass_index


def _pose(row: dict[str, Any], x: str, y: str, h: str) -> tuple[float, float, float] | None:
    vals = (row.get(x), row.get(y), row.get(h))
    if any(v is None or not math.isfinite(float(v)) for v in vals):
        return None
    return float(vals[0]), float(vals[1]), float(vals[2])  # type: ignore[arg-type]


def resume_point(
    run_id: int,
    pass_count: int,
    samples: Sequence[dict[str, Any]],
    events: Sequence[dict[str, Any]],
) -> ResumePoint:
    """Where run ``run_id`` (a mission of ``pass_count`` passes) resumes, from its samples and
    events in time order.

    Raises:
        ResumeError: no sample with a cursor (a run stored before version 5, or none at all),
            every pass done, or a turn whose headland path cannot be generated again.
    """
    last = next(
        (
            r
            for r in reversed(samples)
            if r.get("passes_done") is not None and r.get("pass_index") is not None
        ),
        None,
    )
    if last is None:
        raise ResumeError(f"run {run_id} stored no mission cursor to resume from")
    k, done = int(last["pass_index"]), int(last["passes_done"])
    if done >= pass_count:
        raise ResumeError(f"run {run_id} has no work left: all {pass_count} passes are done")
    located = next((r for r in reversed(samples) if _pose(r, "x", "y", "heading")), None)
    point = ResumePoint(
        t=float(last["t"]),
        pass_index=k,
        passes_done=done,
        entered=bool(last.get("pass_entered")),
        turn_leg=None if last.get("turn_leg") is None else int(last["turn_leg"]),
        pose=_pose(located, "x", "y", "heading") if located else None,
        true_pose=_pose(last, "true_x", "true_y", "true_heading"),
        hitch_m=None if last.get("hitch_m") is None else float(last["hitch_m"]),
    )
    if not point.turning:
        return point
    turn = next(
        (
            e
            for e in reversed(events)
            if e.get("kind") == EventKind.HEADLAND_PATH.value
            and (e.get("data") or {}).get("pass") == k
            and e["t"] <= point.t
        ),
        None,
    )
    data = (turn or {}).get("data") or {}
    a, heading = (data.get("points") or {}).get("a"), data.get("heading_rad")
    if turn is None or a is None or heading is None:
        raise ResumeError(
            f"run {run_id} stopped in the turn after pass {k + 1}, and its headland path cannot "
            "be generated again (no point a and heading stored): drive the robot onto pass "
            f"{k + 2} and start a run of the passes left"
        )
    return ResumePoint(
        point.t,
        point.pass_index,
        point.passes_done,
        point.entered,
        point.turn_leg,
        point.pose,
        point.true_pose,
        point.hitch_m,
        (float(a[0]), float(a[1])),
        float(heading),
    )


__all__ = ["ResumeError", "ResumePoint", "resume_point"]
