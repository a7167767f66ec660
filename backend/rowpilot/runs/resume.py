"""Where an interrupted run resumes: the mission's cursor and the robot's pose in its last stored
sample, and the turn it was in.

Every sample holds the mission's cursor (``pass_index``, ``passes_done``, ``pass_entered``,
``turn_leg``) with the pose, measured and (in the simulator) true: the last one with a cursor is
where the work stopped, as far as the record knows — after a kill, the samples the writer had not
committed are lost with the rest of the process, and the run goes on from the last that were. A
run stopped between passes resumes in its turn: the headland path is generated again from its
point a and the heading there, which its ``headland_path`` event holds (the generator is
deterministic), and a turn planned in legs goes on at the leg it was on.

The robot goes on from where it *is* (:func:`plan_join`): the simulator is put back where the
record says it was when the server restarts, but a real robot, or one driven away since, may
stand elsewhere. On its pass behind the point where the work stopped it drives on along the pass
with the hoe raised, a little ahead of it it backs up, until the hoe is there again (2 cm
behind it: a strip worked twice rather than a sliver missed); there the hoe goes down and the
work goes on. Anywhere else the resume is refused, with where the robot
should be.

Pure: rows in, a :class:`ResumePoint` out, or a :class:`ResumeError` that says why not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rowpilot.events import EventKind
from rowpilot.geometry import normalize_angle, polyline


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


#: On its pass, the robot may resume within this of the pass's line (the hoe) ...
JOIN_LATERAL_M = 0.25
#: ... heading within this of the pass's direction ...
JOIN_HEADING_RAD = math.radians(15.0)
#: ... and at most this far ahead of where the work stopped (it backs up that far).
JOIN_BACK_MAX_M = 5.0
#: Ahead of the point by no more than this, the hoe is there (it lowers and works on).
JOIN_AT_M = 0.02
#: Driven back, the hoe goes down this far behind where the work stopped: it works a strip
#: twice rather than leave a sliver between where the record says the work stopped and where
#: the noisy fix says the hoe went down again.
JOIN_OVERLAP_M = 0.02
#: In a turn, the robot resumes within this of where it stopped.
JOIN_TURN_M = 0.5


@dataclass(frozen=True, slots=True)
class JoinPlan:
    """How the robot gets back to where the work stopped.

    Attributes:
        to_m: drive along the pass, the hoe raised, until the hoe is this far along it (where the
            work stopped, less :data:`JOIN_OVERLAP_M`; None: the hoe is there, or the work had
            not begun on this pass).
        ahead_m: how far the hoe is ahead of where the work stopped (negative: behind it); 0 in
            a turn.
    """

    to_m: float | None
    ahead_m: float


def plan_join(
    point: ResumePoint,
    line: polyline.Track,
    hoe: tuple[float, float],
    now: tuple[float, float, float],
    run_id: int,
) -> JoinPlan:
    """How the robot, at pose ``now`` (its middle, field frame), gets back to where run
    ``run_id`` stopped, on pass ``line`` (the mission's current pass), the hoe at ``hoe`` in the
    robot's frame.

    Raises:
        ResumeError: the robot is not on its pass behind or a little ahead of that point (or,
            in a turn, not near where it stopped), with where it should be.
    """
    x, y, heading = now
    where = point.pose or point.true_pose
    if point.turning or where is None:
        if where is None:
            return JoinPlan(None, 0.0)
        off = math.dist((x, y), where[:2])
        turn = abs(normalize_angle(heading - where[2]))
        if off > JOIN_TURN_M or turn > JOIN_HEADING_RAD:
            raise ResumeError(
                f"run {run_id} stopped in the turn after pass {point.pass_index + 1}, and the "
                f"robot is {off:.2f} m from where it stopped and {math.degrees(turn):.0f}° off "
                f"its heading there: drive it back within {JOIN_TURN_M:g} m of that point"
            )
        return JoinPlan(None, 0.0)

    def hoe_of(p: tuple[float, float, float]) -> tuple[float, float]:
        c, s = math.cos(p[2]), math.sin(p[2])
        return p[0] + c * hoe[0] - s * hoe[1], p[1] + s * hoe[0] + c * hoe[1]

    hx, hy = hoe_of(now)
    jx, jy = hoe_of(where)
    k = point.pass_index + 1
    lateral = abs(polyline.side_offset(list(line.points), hx, hy))
    turn = abs(normalize_angle(heading - line.heading_at(hx, hy)))
    join_m = line.along_m(jx, jy) if point.entered else min(line.along_m(jx, jy), 0.0)
    ahead = line.along_m(hx, hy) - join_m
    if lateral > JOIN_LATERAL_M or turn > JOIN_HEADING_RAD:
        raise ResumeError(
            f"run {run_id} stopped on pass {k}, and the robot is not on it: the hoe is "
            f"{lateral:.2f} m from its line and the robot {math.degrees(turn):.0f}° off its "
            f"direction (at most {JOIN_LATERAL_M:g} m and {math.degrees(JOIN_HEADING_RAD):.0f}°)"
            f": drive it onto pass {k}, behind where the work stopped"
        )
    if -JOIN_OVERLAP_M - JOIN_AT_M <= ahead <= JOIN_AT_M or (ahead < 0.0 and not point.entered):
        return JoinPlan(None, ahead)
    if not point.entered:
        raise ResumeError(
            f"run {run_id} stopped before pass {k}'s start, and the robot is {ahead:.2f} m past "
            f"it: drive it back before the start"
        )
    if ahead > JOIN_BACK_MAX_M:
        raise ResumeError(
            f"run {run_id} stopped on pass {k}, and the robot is {ahead:.2f} m ahead of where "
            f"the work stopped (it backs up at most {JOIN_BACK_MAX_M:g} m): drive it back "
            "behind that point"
        )
    return JoinPlan(join_m - JOIN_OVERLAP_M, ahead)


def point_on_pass(
    k: int, line: polyline.Track, hoe: tuple[float, float], along_m: float
) -> ResumePoint:
    """Where the work on pass ``k`` (``line``) stopped when it is worked from its start to
    ``along_m`` (a field's runs together): the robot's pose with the hoe there, heading along
    the pass, as a cursor that :func:`plan_join` takes the robot back to."""
    pts = list(line.points)
    x, y = polyline.point_at(pts, along_m) if line.curved else _along(line, along_m)
    h = line.heading_at(x, y)
    c, s = math.cos(h), math.sin(h)
    pose = (x - (c * hoe[0] - s * hoe[1]), y - (s * hoe[0] + c * hoe[1]), h)
    return ResumePoint(0.0, k, k, True, None, pose, None, None)


def _along(line: polyline.Track, along_m: float) -> tuple[float, float]:
    h = line.heading_rad
    return line.start[0] + along_m * math.cos(h), line.start[1] + along_m * math.sin(h)


__all__ = [
    "JoinPlan",
    "ResumeError",
    "ResumePoint",
    "plan_join",
    "point_on_pass",
    "resume_point",
]
