"""Deliberate layer: the pass plan (paper §3.1).

Every pass is a straight path parallel to the surveyed rows, one working width apart, from the
first row outward while its swath (the working width around it) lies on the main field, clipped
to the main field (whose ends are the headland boundaries, which need
not be perpendicular to the rows), in driving order with alternating direction. The turning
direction given for the first headland the robot arrives at stays with that headland; the other
headland gets the opposite one. Passes are laid out on the side the first turn leads to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import LineString, Point

from rowpilot.field.errors import FieldError
from rowpilot.field.model import Field, TurnDirection, polygon_xy

#: A pass shorter than this inside the main field is not worth driving.
MIN_PASS_LENGTH_M = 1.0
#: Pass 0 is the surveyed row itself: it may run this close outside the main field's side.
ROW_TOLERANCE_M = 0.1


def opposite(turn: TurnDirection) -> TurnDirection:
    """The other turning direction."""
    return "right" if turn == "left" else "left"


@dataclass(frozen=True, slots=True)
class Pass:
    """One straight pass over the main field.

    Attributes:
        index: driving order, 0 for the first row A→B.
        start: where the pass enters the main field (field frame, m).
        end: where it leaves the main field.
        offset_m: distance from the first row, across the rows.
        end_headland: index into ``Field.headlands`` of the headland the pass ends in.
        turn: turning direction at its end towards the next pass; ``None`` for the last pass.
    """

    index: int
    start: tuple[float, float]
    end: tuple[float, float]
    offset_m: float
    end_headland: int
    turn: TurnDirection | None

    @property
    def heading_rad(self) -> float:
        """Driving direction, CCW from east."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    @property
    def length_m(self) -> float:
        """Length inside the main field."""
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])


@dataclass(frozen=True)
class PassPlan:
    """The passes over a field for a first turning direction.

    Attributes:
        passes: in driving order.
        first_turn: turning direction at the first headland reached.
        headland_turns: turning direction per headland index.
        working_width_m: distance between passes.
        uncovered_behind_m: width of main field behind the first row that no pass covers.
        uncovered_beyond_m: width of main field beyond the last pass that no pass covers.
    """

    passes: tuple[Pass, ...]
    first_turn: TurnDirection
    headland_turns: dict[int, TurnDirection]
    working_width_m: float
    uncovered_behind_m: float
    uncovered_beyond_m: float

    @property
    def total_length_m(self) -> float:
        """Summed length of all passes."""
        return sum(p.length_m for p in self.passes)


def _clip(field: Field, origin: np.ndarray, u: np.ndarray, grow_m: float) -> list[LineString]:
    span = 4.0 * (field.main.length + 1.0)
    line = LineString([tuple(origin - span * u), tuple(origin + span * u)])
    hit = line.intersection(field.main.buffer(grow_m, join_style="mitre"))
    if hit.is_empty:
        return []
    parts = list(getattr(hit, "geoms", [hit]))
    return [p for p in parts if isinstance(p, LineString) and p.length > 1e-9]


def plan_passes(field: Field, first_turn: TurnDirection | None = None) -> PassPlan:
    """Plan the passes of a field.

    Args:
        field: a checked field.
        first_turn: turning direction at the first headland; defaults to the field's setting,
            else towards the second surveyed row.

    Raises:
        FieldError: when a pass would cross the main field more than once (a field that is not
            convex across the rows) or the first row does not cross the main field.
    """
    turn = first_turn or field.first_turn
    row = field.rows[0]
    a = np.array(row.start)
    u = np.array([math.cos(row.heading_rad), math.sin(row.heading_rad)])
    left = np.array([-u[1], u[0]])
    n = left if turn == "left" else -left
    width = field.working_width_m

    across = (polygon_xy(field.main) - a) @ n
    far, near = float(across.max()), float(across.min())
    segments: list[tuple[float, LineString]] = []
    k = 0
    while True:
        offset = k * width
        if k > 0 and offset + width / 2.0 > far + 1e-6:
            break  # this pass's swath would reach beyond the main field
        origin = a + offset * n
        parts = _clip(field, origin, u, 1e-6)
        if k == 0 and not parts:
            parts = _clip(field, origin, u, ROW_TOLERANCE_M)
        if len(parts) > 1:
            raise FieldError(
                field.definition.boundary.where,
                f"pass {k + 1} crosses the main field {len(parts)} times: the field must be "
                "convex across the rows",
            )
        if not parts or parts[0].length < MIN_PASS_LENGTH_M:
            if k == 0:
                raise FieldError(
                    field.definition.rows[0].where, "row 1 does not cross the main field"
                )
            break
        segments.append((offset, parts[0]))
        k += 1

    # The first headland reached is the one at the end of pass 0 (driven A→B).
    def end_headland(point: tuple[float, float]) -> int:
        p = Point(point)
        return min(range(len(field.headlands)), key=lambda i: field.headlands[i].distance(p))

    passes_raw = []
    for k, (offset, seg) in enumerate(segments):
        c = np.asarray(seg.coords, dtype=float)
        s = (c - a) @ u
        lo, hi = c[int(np.argmin(s))], c[int(np.argmax(s))]
        start, end = (lo, hi) if k % 2 == 0 else (hi, lo)
        passes_raw.append(
            (k, (float(start[0]), float(start[1])), (float(end[0]), float(end[1])), offset)
        )
    first_headland = end_headland(passes_raw[0][2])
    turns = {
        i: (turn if i == first_headland else opposite(turn)) for i in range(len(field.headlands))
    }
    passes = []
    for k, start, end, offset in passes_raw:
        h = end_headland(end)
        last = k == len(passes_raw) - 1
        passes.append(Pass(k, start, end, offset, h, None if last else turns[h]))
    last_offset = segments[-1][0]
    return PassPlan(
        passes=tuple(passes),
        first_turn=turn,
        headland_turns=turns,
        working_width_m=width,
        uncovered_behind_m=max(0.0, -near - width / 2.0),
        uncovered_beyond_m=max(0.0, far - last_offset - width / 2.0),
    )
