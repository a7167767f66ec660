"""The deliberate layer's mission (paper §3.1–3.2): drive the planned passes in order, turning at
each headland in that headland's direction, then stop.

The passes come from the pass plan. The operator's first turning direction decides where the
robot turns; it is the operator's word, not checked against the geometry here. A turn towards
the outside of the field leads to a next pass beyond the main field, which the mission lays out
all the same (the pass lines continue one working width apart) so that the robot really drives
there and StopOutsideField, the safety behaviour, stops it — as on the real robot. On a curved
field the passes beyond the plan are offsets of pass 0's curve.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from dataclasses import field as dc_field

from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from rowpilot.events import Event, EventKind
from rowpilot.field.model import Field, TurnDirection
from rowpilot.geometry import Pose, normalize_angle, polyline
from rowpilot.planning.passes import PassPlan, opposite, plan_passes
from rowpilot.planning.route import RegionEdges, allowed_region
from rowpilot.vehicle.params import VehicleParams

#: Headland edges are those main-field edges within this distance of a headland.
EDGE_TOLERANCE_M = 0.5


#: A robot heads along a pass when within this of its direction.
_ALONG_RAD = math.radians(60.0)
#: The hoe is lowered ahead of a pass's start only when the robot is lined up with the pass:
#: heading within this of it, and the hoe within a quarter of the working width of its line.
_LOWER_ALIGN_RAD = math.radians(15.0)
#: ... and until it is this far into the main field, where CheckActuatorInMidField (with its
#: 5 cm hysteresis) has taken over.
_LOWER_UNTIL_M = 0.25


@dataclass(frozen=True, slots=True)
class PassLine(polyline.Track):
    """A pass, straight or curved: its path and where it ends.

    Attributes:
        index: driving order.
        start, end: entry into and exit from the main field (extrapolated beyond the plan).
        end_headland: index of the headland it ends in.
        turn: turning direction at its end.
        planned: False for a pass beyond the plan (outside the field).
        path: the waypoints from start to end; (start, end) or empty for a straight pass.
    """

    index: int
    start: tuple[float, float]
    end: tuple[float, float]
    end_headland: int
    turn: TurnDirection
    planned: bool
    path: tuple[tuple[float, float], ...] = ()

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """The path from start to end (its two ends when straight)."""
        return self.path if len(self.path) > 2 else (self.start, self.end)

    @property
    def waypoints(self) -> list[tuple[float, float]]:
        """The path FollowPath follows."""
        return list(self.points)


def headland_edges(field: Field) -> tuple[list[tuple[float, float]], ...]:
    """For each headland, the polyline of main-field edges it borders (the boundary the robot
    crosses when it enters that headland)."""
    coords = list(field.main.exterior.coords)[:-1]
    n = len(coords)
    out = []
    for h in field.headlands:
        band = h.buffer(EDGE_TOLERANCE_M)
        shared = [
            i for i in range(n) if band.contains(LineString([coords[i], coords[(i + 1) % n]]))
        ]
        if not shared:
            raise ValueError("a headland shares no edge with the main field")
        # Order the shared edges into one chain (they are consecutive around the ring).
        start = next(i for i in shared if (i - 1) % n not in shared)
        chain = [coords[start]]
        i = start
        while i in shared:
            chain.append(coords[(i + 1) % n])
            i = (i + 1) % n
            if i == start:
                break
        out.append(chain)
    return tuple(out)


#: Where the hoe stands when a run begins: 5 cm before the main field's edge on the first pass.
#: The robot holds there while the hoe goes down (it is about to enter the field), so the hoe
#: works from the edge; standing inside, it would leave the strip behind it unworked.
START_INSIDE_M = -0.05


@dataclass
class Mission:
    """Passes to drive, in order, and progress through them.

    Attributes:
        field: the field.
        plan: the pass plan the passes come from.
        first_turn: the operator's turning direction at the first headland.
        pass_count: how many passes to drive.
        current: index of the pass being driven or turned towards.
        completed: passes finished (the hoe left the main field at their end).
    """

    field: Field
    plan: PassPlan
    first_turn: TurnDirection
    pass_count: int
    current: int = 0
    completed: int = 0
    edges: tuple[list[tuple[float, float]], ...] = dc_field(default=(), repr=False)
    _beyond: dict[tuple[int, TurnDirection], PassLine] = dc_field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    #: The hoe has entered the main field on the current pass (and not left it at its end yet).
    entered_current: bool = dc_field(default=False, init=False, repr=False, compare=False)
    #: The mission's completion has been reported (once).
    complete_reported: bool = dc_field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.edges and not self.plan.in_cells:
            self.edges = headland_edges(self.field)

    @classmethod
    def create(
        cls,
        field: Field,
        plan: PassPlan,
        first_turn: TurnDirection | None = None,
        pass_count: int | None = None,
    ) -> Mission:
        """A mission over a plan; by default every planned pass with the plan's first turn."""
        count = len(plan.passes) if pass_count is None else pass_count
        if count < 1:
            raise ValueError("a mission needs at least one pass")
        return cls(field, plan, first_turn or plan.first_turn, count)

    @classmethod
    def for_run(
        cls, field: Field, first_turn: TurnDirection | None = None, passes: int | None = None
    ) -> Mission:
        """The mission of an autonomous run, as the operator starts it: the passes planned for
        the turning direction (default: the field's), and as many passes as the field's own
        plan has unless ``passes`` says otherwise. A first turn towards the outside plans fewer
        passes; the mission drives the count all the same, beyond the plan (see :meth:`line`).
        """
        turn = first_turn or field.first_turn
        plan = plan_passes(field, turn)
        count = passes if passes is not None else len(plan_passes(field).passes)
        if plan.in_cells:  # no pass beyond a plan in cells: it ends where its last cell does
            count = min(count, len(plan.passes))
        return cls.create(field, plan, turn, count)

    @functools.cached_property
    def region(self) -> BaseGeometry:
        """Where the robot's contour may be: field ∪ headlands grown by the boundary margin,
        less the no-go zones (:func:`~rowpilot.planning.route.allowed_region`)."""
        return allowed_region(self.field)

    @functools.cached_property
    def region_edges(self) -> RegionEdges:
        """:attr:`region`'s edge, for measuring many contours against it."""
        return RegionEdges(self.region)

    def line(self, k: int) -> PassLine:
        """Pass k, from the plan or continued beyond it one working width at a time."""
        p0 = self.plan.passes[0]
        first_h = p0.end_headland
        h = first_h if k % 2 == 0 else 1 - first_h
        turn = self.first_turn if h == first_h else opposite(self.first_turn)
        if k < len(self.plan.passes):
            p = self.plan.passes[k]
            if self.plan.in_cells:  # the plan says each pass's turn
                turn = p.turn or turn
            return PassLine(k, p.start, p.end, p.end_headland, turn, True, p.path)
        side = 1.0 if self.first_turn == "left" else -1.0
        off = k * self.plan.working_width_m
        if p0.curved:
            # Beyond the plan: pass 0's curve offset k working widths to the operator's side.
            key = (k, self.first_turn)
            line = self._beyond.get(key)
            if line is None:
                path = polyline.offset(p0.path, side * off)
                if k % 2 == 1:
                    path.reverse()
                line = PassLine(k, path[0], path[-1], h, turn, False, tuple(path))
                self._beyond[key] = line
            return line
        # Beyond the plan: pass 0 shifted k working widths towards the operator's turn side.
        ux, uy = math.cos(p0.heading_rad), math.sin(p0.heading_rad)
        nx, ny = -uy * side, ux * side
        a = (p0.start[0] + nx * off, p0.start[1] + ny * off)
        b = (p0.end[0] + nx * off, p0.end[1] + ny * off)
        start, end = (a, b) if k % 2 == 0 else (b, a)
        return PassLine(k, start, end, h, turn, False)

    def start_pose(
        self, vehicle: VehicleParams, inside_m: float = START_INSIDE_M, k: int = 0
    ) -> Pose:
        """Where the robot stands to begin: on pass ``k`` (the first), the hoe ``inside_m`` into
        the main field (negative: before its edge)."""
        first = self.line(k)
        ux, uy = math.cos(first.heading_rad), math.sin(first.heading_rad)
        ahead = inside_m - vehicle.hoe_x_m
        return Pose(first.start[0] + ahead * ux, first.start[1] + ahead * uy, first.heading_rad)

    @property
    def done(self) -> bool:
        """Whether every pass has been driven."""
        return self.completed >= self.pass_count

    @property
    def has_next(self) -> bool:
        """Whether a pass follows the current one."""
        return self.current + 1 < self.pass_count

    def boundary_ahead(self) -> list[tuple[float, float]]:
        """The main-field edge the current pass ends at."""
        k = self.current
        if self.plan.in_cells and k < len(self.plan.passes):
            return list(self.plan.passes[k].boundary)
        return self.edges[self.line(k).end_headland]

    def transit_after(self, k: int) -> tuple[tuple[float, float], ...] | None:
        """The path through the headland from the end of pass k to the next pass, in another
        cell; None when the next pass is reached by a headland turn."""
        path = self.plan.transits.get(k)
        return path if path else None

    def cell_ring(self, k: int) -> list[tuple[float, float]] | None:
        """The ring of the part of the main field pass k works, for a field in cells."""
        if not self.plan.in_cells or not 0 <= k < len(self.plan.passes):
            return None
        poly = self.plan.cells[self.plan.passes[k].cell]
        return [(float(x), float(y)) for x, y in list(poly.exterior.coords)[:-1]]

    def reset_progress(self) -> None:
        """Forget a pass begun but not completed, and the completion report (the mission taken
        on afresh)."""
        self.entered_current = False
        self.complete_reported = False

    def resume_at(self, current: int, completed: int, entered: bool) -> None:
        """Take up the mission where an interrupted run left it (its last stored cursor): the
        pass it was on, the passes it had completed, whether the hoe had entered the main field
        on that pass.

        Raises:
            ValueError: a cursor this mission cannot have.
        """
        if not (0 <= current < self.pass_count and current <= completed <= current + 1):
            raise ValueError(
                f"no such place in a mission of {self.pass_count} passes: pass {current + 1}, "
                f"{completed} completed"
            )
        self.current, self.completed = current, completed
        self.entered_current = entered and completed == current
        self.complete_reported = False

    @property
    def turning(self) -> bool:
        """Between passes: the current pass completed, the next not begun."""
        return self.completed > self.current

    def heading_along(self, k: int, pose: Pose | None) -> bool:
        """Whether a robot at ``pose`` heads along pass k (within 60°), not across or against it:
        along the tangent of the pass where it runs nearest to the robot (its start, in the
        headland the robot turns in towards it)."""
        if pose is None:
            return False
        diff = normalize_angle(pose.heading - self.line(k).heading_at(pose.x, pose.y))
        return abs(diff) < _ALONG_RAD

    def entry_ahead(
        self, hoe_xy: tuple[float, float] | None, heading: float, within_m: float
    ) -> bool:
        """Whether the hoe, lined up with the pass it is about to begin, reaches that pass's
        start — where it enters the main field — within ``within_m`` (or has just passed it):
        OperateHitch lowers the hoe from there, so that it works from the field's edge."""
        if hoe_xy is None or self.done or self.entered_current or self.completed != self.current:
            return False
        line = self.line(self.current)
        along = line.along_m(*hoe_xy)
        if not -within_m <= along < _LOWER_UNTIL_M:
            return False
        if abs(normalize_angle(heading - line.heading_rad)) > _LOWER_ALIGN_RAD:
            return False
        across = polyline.side_offset(line.points, *hoe_xy)
        return abs(across) <= self.plan.working_width_m / 4.0

    def note_progress(
        self,
        t_s: float,
        pose: Pose | None,
        hoe_xy: tuple[float, float] | None,
        hoe_in_mid_field: bool,
        was_in_mid_field: bool,
    ) -> list[Event]:
        """Passes begun and completed at a control tick, and the events that say so.

        Robust to the hoe flickering across the boundary in GNSS noise: a pass completes only
        when the hoe leaves the main field past half its length, heading along it; the next pass
        begins only once the robot has turned towards it (a turn is over when the robot heads
        along the next pass: FollowPath follows that one).

        Args:
            t_s: the tick's time.
            pose: the robot middle's pose, if known.
            hoe_xy: where the hoe is (field frame), if known.
            hoe_in_mid_field: CheckActuatorInMidField's perception this tick ...
            was_in_mid_field: ... and the tick before (in autonomous mode).
        """
        events: list[Event] = []
        if hoe_in_mid_field and not was_in_mid_field and not self.done:
            if (
                not self.entered_current
                and self.completed == self.current
                and self.heading_along(self.current, pose)
            ):
                self.entered_current = True
                events.append(
                    Event(
                        t_s,
                        EventKind.PASS_STARTED,
                        f"hoe entered the main field on pass {self.current + 1}",
                        None,
                        {"pass": self.current},
                    )
                )
        elif was_in_mid_field and not hoe_in_mid_field and self.entered_current:
            line = self.line(self.current)
            # How far along its pass the hoe left the main field, from the hoe itself: FollowPath
            # does not project while suppressed (in the follow-rows mission FollowRow drives).
            along = line.along_m(*hoe_xy) if hoe_xy is not None else -math.inf
            if along >= 0.5 * line.length_m:
                self.entered_current = False
                self.completed += 1
                events.append(
                    Event(
                        t_s,
                        EventKind.PASS_COMPLETED,
                        f"hoe left the main field at the end of pass {self.current + 1}",
                        None,
                        {"pass": self.current},
                    )
                )
                if self.done and not self.complete_reported:
                    self.complete_reported = True
                    events.append(
                        Event(t_s, EventKind.MISSION_COMPLETE, f"all {self.pass_count} passes done")
                    )
        if (
            self.completed > self.current
            and self.has_next
            and self.heading_along(self.current + 1, pose)
        ):
            self.current += 1
            events.append(
                Event(
                    t_s,
                    EventKind.PASS_STARTED,
                    f"turned towards pass {self.current + 1}",
                    None,
                    {"pass": self.current},
                )
            )
        return events
