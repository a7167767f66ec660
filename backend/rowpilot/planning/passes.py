"""Deliberate layer: the pass plan (paper §3.1).

Every pass is a straight path parallel to the surveyed rows, one working width apart, from the
first row outward while its swath (the working width around it) lies on the main field, clipped
to the main field (whose ends are the headland boundaries, which need
not be perpendicular to the rows), in driving order with alternating direction. The turning
direction given for the first headland the robot arrives at stays with that headland; the other
headland gets the opposite one. Passes are laid out on the side the first turn leads to.

A curved first row (a guidance curve) gives curved passes: offsets of the row, continued
straight along its end tangents, k working widths to the turn side (mitred, so each pass has a
vertex beside each of the row's), clipped to the main field the same way. A pass that would
loop (an offset beyond a bend's radius) or bend tighter than the robot can turn is refused.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from rowpilot.field.errors import FieldError
from rowpilot.field.model import Field, LocalRow, TurnDirection, polygon_xy
from rowpilot.geometry import polyline
from rowpilot.planning.headland import turn_limits
from rowpilot.vehicle.params import VehicleParams

#: A pass shorter than this inside the main field is not worth driving.
MIN_PASS_LENGTH_M = 1.0
#: Pass 0 is the surveyed row itself: it may run this close outside the main field's side.
ROW_TOLERANCE_M = 0.1


def opposite(turn: TurnDirection) -> TurnDirection:
    """The other turning direction."""
    return "right" if turn == "left" else "left"


@dataclass(frozen=True, slots=True)
class Pass(polyline.Track):
    """One pass over the main field, straight or curved.

    Attributes:
        index: driving order, 0 for the first row A→B.
        start: where the pass enters the main field (field frame, m).
        end: where it leaves the main field.
        offset_m: distance from the first row, across the rows.
        end_headland: index into ``Field.headlands`` of the headland the pass ends in.
        turn: turning direction at its end towards the next pass; ``None`` for the last pass.
        path: the waypoints from start to end: (start, end) for a straight pass (the default).
        cell: the part of the main field the pass works (``planning.cells``; 0 for a field in
            one part).
        boundary: the main-field boundary around the pass's end, where its turn is built, for a
            field in cells (empty: the boundary of the headland it ends in).
    """

    index: int
    start: tuple[float, float]
    end: tuple[float, float]
    offset_m: float
    end_headland: int
    turn: TurnDirection | None
    path: tuple[tuple[float, float], ...] = ()
    cell: int = 0
    boundary: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not self.path:
            object.__setattr__(self, "path", (self.start, self.end))

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """The path from start to end (inside the main field)."""
        return self.path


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
        transits: for a field in cells, the path from the end of pass k (the key) through the
            headland to the start of pass k + 1 in another cell.
        cells: for a field in cells, each cell's part of the main field (by cell number).
    """

    passes: tuple[Pass, ...]
    first_turn: TurnDirection
    headland_turns: dict[int, TurnDirection]
    working_width_m: float
    uncovered_behind_m: float
    uncovered_beyond_m: float
    transits: dict[int, tuple[tuple[float, float], ...]] = dc_field(default_factory=dict)
    cells: dict[int, Polygon] = dc_field(default_factory=dict)

    @property
    def in_cells(self) -> bool:
        """Whether the field is worked in several cells."""
        return len(self.cells) > 1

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


def _refuse_crossings(field: Field, k: int, parts: list[LineString]) -> None:
    if len(parts) > 1:
        raise FieldError(
            field.definition.boundary.where,
            f"pass {k + 1} crosses the main field {len(parts)} times: the field must be "
            "convex across the rows",
        )


Path = list[tuple[float, float]]


def _straight_paths(
    field: Field, turn: TurnDirection
) -> tuple[list[tuple[float, Path]], float, float]:
    """Straight passes: (offset, [start, end] along A→B) each, and the main field's extent
    across the rows behind and beyond row 1."""
    row = field.rows[0]
    a = np.array(row.start)
    u = np.array([math.cos(row.heading_rad), math.sin(row.heading_rad)])
    left = np.array([-u[1], u[0]])
    n = left if turn == "left" else -left
    width = field.working_width_m

    across = (polygon_xy(field.main) - a) @ n
    far, near = float(across.max()), float(across.min())
    segments: list[tuple[float, Path]] = []
    k = 0
    while True:
        offset = k * width
        if k > 0 and offset + width / 2.0 > far + 1e-6:
            break  # this pass's swath would reach beyond the main field
        origin = a + offset * n
        parts = _clip(field, origin, u, 1e-6)
        if k == 0 and not parts:
            parts = _clip(field, origin, u, ROW_TOLERANCE_M)
        _refuse_crossings(field, k, parts)
        if not parts or parts[0].length < MIN_PASS_LENGTH_M:
            if k == 0:
                raise FieldError(
                    field.definition.rows[0].where, "row 1 does not cross the main field"
                )
            break
        c = np.asarray(parts[0].coords, dtype=float)
        s = (c - a) @ u
        lo, hi = c[int(np.argmin(s))], c[int(np.argmax(s))]
        segments.append((offset, [(float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))]))
        k += 1
    return segments, near, far


def _curved_paths(
    field: Field, turn: TurnDirection, min_radius_m: float
) -> tuple[list[tuple[float, Path]], float, float]:
    """Curved passes, as :func:`_straight_paths`: offsets of row 1 continued along its end
    tangents, each path along A→B."""
    row = field.rows[0]
    side = 1.0 if turn == "left" else -1.0
    width = field.working_width_m
    ref = list(row.extended(field.main.length + 1.0))
    across = [side * polyline.side_offset(ref, x, y) for x, y in polygon_xy(field.main)]
    far, near = max(across), min(across)
    xy = np.asarray(ref)
    kappa = polyline.vertex_curvature(ref)
    normals = polyline.vertex_normals(ref)
    inside = field.main.buffer(width)
    segments: list[tuple[float, Path]] = []
    k = 0
    while True:
        offset = k * width
        if k > 0 and offset + width / 2.0 > far + 1e-6:
            break  # this pass's swath would reach beyond the main field
        _refuse_tight(field, k, side * offset, xy, kappa, normals, inside, min_radius_m)
        curve = LineString(polyline.offset(ref, side * offset))
        parts = _clip_curve(field, curve, 1e-6)
        if k == 0 and not parts:
            parts = _clip_curve(field, curve, ROW_TOLERANCE_M)
        _refuse_crossings(field, k, parts)
        if not parts or parts[0].length < MIN_PASS_LENGTH_M:
            if k == 0:
                raise FieldError(
                    field.definition.rows[0].where, "row 1 does not cross the main field"
                )
            break
        # A vertex of the curve next to where the boundary cuts it would leave a segment too
        # short to have a direction.
        path = polyline.without_repeats(list(parts[0].coords), 1e-3)
        if curve.project(Point(path[0])) > curve.project(Point(path[-1])):
            path.reverse()
        segments.append((offset, path))
        k += 1
    return segments, near, far


def _clip_curve(field: Field, curve: LineString, grow_m: float) -> list[LineString]:
    hit = curve.intersection(field.main.buffer(grow_m, join_style="mitre"))
    if hit.is_empty:
        return []
    parts = list(getattr(hit, "geoms", [hit]))
    return [p for p in parts if isinstance(p, LineString) and p.length > 1e-9]


def _refuse_tight(
    field: Field,
    k: int,
    offset_m: float,
    xy: np.ndarray,
    kappa: np.ndarray,
    normals: np.ndarray,
    near_main: BaseGeometry,
    min_radius_m: float,
) -> None:
    """Refuse pass k when, beside a vertex of row 1 whose offset lies on or near the main
    field, it would loop (an offset beyond the bend's radius) or turn tighter than the robot
    can: an offset δ (left positive) of a curve of curvature κ has the radius (1 − κδ)/|κ|."""
    f = 1.0 - kappa * offset_m
    with np.errstate(divide="ignore"):
        radius = np.where(kappa != 0.0, f / np.abs(kappa), np.inf)
    for i in np.flatnonzero(radius < min_radius_m):
        x, y = xy[i] + offset_m * normals[i]
        if not near_main.contains(Point(float(x), float(y))):
            continue
        along = float(polyline.stations(xy)[i] - np.hypot(*(xy[1] - xy[0])))
        bend = 1.0 / abs(float(kappa[i]))
        limit = f"tighter than the robot's smallest path radius of {min_radius_m:.2f} m"
        if offset_m == 0.0:
            why = f"row 1 bends with a radius of {bend:.2f} m, {limit}"
        else:
            what = "loop" if f[i] <= 0.0 else f"bend with a radius of {radius[i]:.2f} m, {limit}"
            why = (
                f"pass {k + 1} would {what}: it lies {abs(offset_m):.2f} m inside a bend of "
                f"row 1 of radius {bend:.2f} m"
            )
        raise FieldError(field.definition.rows[0].where, f"{why}, {along:.1f} m from its start")


def _row_frame(field: Field, turn: TurnDirection) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Row 1's start, direction, the unit vector to the turn side, and how many pass lines
    one working width apart have their swath on the main field."""
    row = field.rows[0]
    a = np.array(row.start)
    u = np.array([math.cos(row.heading_rad), math.sin(row.heading_rad)])
    left = np.array([-u[1], u[0]])
    n = left if turn == "left" else -left
    far = float(((polygon_xy(field.main) - a) @ n).max())
    count = 1 + max(
        0, math.floor((far - field.working_width_m / 2.0) / field.working_width_m + 1e-6)
    )
    return a, u, n, count


def _crossed_twice(field: Field, turn: TurnDirection) -> bool:
    """Whether the main field has holes (headlands round no-go zones), or, in a derived field,
    a pass line crosses it twice: a field worked in cells. A surveyed field crossed twice keeps
    the paper's rule (refused)."""
    if field.main.interiors:
        return True
    if field.definition.derived is None:
        return False
    a, u, n, count = _row_frame(field, turn)
    return any(
        len(_clip(field, a + k * field.working_width_m * n, u, 1e-6)) > 1 for k in range(count)
    )


def _cell_plan(field: Field, turn: TurnDirection) -> PassPlan:
    """The pass plan of a field worked in cells (``planning.cells``)."""
    from rowpilot.planning.cells import cell_polygons, plan_cells

    a, u, n, count = _row_frame(field, turn)
    planned = plan_cells(field, turn, count, a, u, n)

    def end_headland(point: tuple[float, float]) -> int:
        p = Point(point)
        return min(range(len(field.headlands)), key=lambda i: field.headlands[i].distance(p))

    passes = tuple(
        Pass(
            k,
            c.start,
            c.end,
            c.line * field.working_width_m,
            end_headland(c.end),
            c.turn if k < len(planned) - 1 else None,
            (c.start, c.end),
            c.cell,
            c.boundary,
        )
        for k, c in enumerate(planned)
    )
    transits = {k: c.transit for k, c in enumerate(planned) if c.transit}
    turns = {i: turn for i in range(len(field.headlands))}
    return PassPlan(
        passes=passes,
        first_turn=turn,
        headland_turns=turns,
        working_width_m=field.working_width_m,
        uncovered_behind_m=0.0,
        uncovered_beyond_m=0.0,
        transits=transits,
        cells=cell_polygons(field, planned, field.working_width_m),
    )


def _from_the_other_side(field: Field, vehicle: VehicleParams | None) -> Field:
    """A derived field whose row A→B is its other outer pass: a derived field has no surveyed
    rows, so a first turn away from its row C→D starts at the far side instead of leading
    out of the field."""
    natural = plan_passes(field, field.natural_first_turn(), vehicle).passes
    # The outer pass on the far side (the last one driven, but in cells the order differs),
    # driven the way row A→B runs.
    far = max(natural, key=lambda p: p.offset_m)
    h = field.rows[0].heading_rad
    ahead = (far.end[0] - far.start[0]) * math.cos(h) + (far.end[1] - far.start[1]) * math.sin(h)
    path = far.path if ahead >= 0.0 else far.path[::-1]
    row = LocalRow(path[0], path[-1], tuple(path[1:-1]))
    return dataclasses.replace(field, rows=(row,))


def plan_passes(
    field: Field, first_turn: TurnDirection | None = None, vehicle: VehicleParams | None = None
) -> PassPlan:
    """Plan the passes of a field.

    Args:
        field: a checked field.
        first_turn: turning direction at the first headland; defaults to the field's setting,
            else towards the second surveyed row. On a field derived from a boundary alone,
            the other direction starts at the other outer pass.
        vehicle: the robot, whose smallest path radius (:func:`headland.turn_limits`) bounds
            how tightly a curved pass may bend; default the paper's.

    Raises:
        FieldError: when a pass would cross the main field more than once (a field that is not
            convex across the rows), the first row does not cross the main field, or a curved
            pass would loop or bend tighter than the robot can turn.
    """
    turn = first_turn or field.first_turn
    if field.definition.derived is not None and turn != field.natural_first_turn():
        return plan_passes(_from_the_other_side(field, vehicle), turn, vehicle)
    width = field.working_width_m
    if not field.rows[0].curved and _crossed_twice(field, turn):
        return _cell_plan(field, turn)
    if field.rows[0].curved:
        limits = turn_limits(vehicle or VehicleParams(), field.settings.speed_mps)
        segments, near, far = _curved_paths(field, turn, 1.0 / limits.max_curvature_per_m)
    else:
        segments, near, far = _straight_paths(field, turn)

    # The first headland reached is the one at the end of pass 0 (driven A→B).
    def end_headland(point: tuple[float, float]) -> int:
        p = Point(point)
        return min(range(len(field.headlands)), key=lambda i: field.headlands[i].distance(p))

    paths = [path if k % 2 == 0 else path[::-1] for k, (_, path) in enumerate(segments)]
    first_headland = end_headland(paths[0][-1])
    turns = {
        i: (turn if i == first_headland else opposite(turn)) for i in range(len(field.headlands))
    }
    passes = []
    for k, ((offset, _), path) in enumerate(zip(segments, paths, strict=True)):
        h = end_headland(path[-1])
        last = k == len(paths) - 1
        passes.append(
            Pass(k, path[0], path[-1], offset, h, None if last else turns[h], tuple(path))
        )
    last_offset = segments[-1][0]
    return PassPlan(
        passes=tuple(passes),
        first_turn=turn,
        headland_turns=turns,
        working_width_m=width,
        uncovered_behind_m=max(0.0, -near - width / 2.0),
        uncovered_beyond_m=max(0.0, far - last_offset - width / 2.0),
    )
