"""Checks that turn a FieldDefinition into a navigable Field, each failure a one-line FieldError.

Syntax (numbers, ranges, counts) is checked by the readers as they parse; the geometric rules
live here so that every format gets the same ones.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import unicodedata

import shapely
from shapely.geometry import LinearRing, LineString, MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import (
    TURN_DIRECTIONS,
    Field,
    FieldDefinition,
    FieldSettings,
    LocalRow,
    Ring,
    Row,
)
from rowpilot.geometry import FieldFrame, GeoPoint, polyline
from rowpilot.gnss_policy import check_policy

#: A headland must share an edge with the main field within this distance (surveying tolerance).
SHARED_EDGE_TOLERANCE_M = 0.5
#: The shortest shared edge that counts as a common boundary rather than a touching corner.
MIN_SHARED_EDGE_M = 1.0
#: Rows must be parallel within this angle.
MAX_ROW_ANGLE_DEG = 5.0
#: A curved row may turn by at most MAX_CURVE_TURN_DEG within CURVE_WINDOW_M: more is a radius
#: under 1.9 m (the robot's wheelbase), a row that turns back rather than one to hoe along; the
#: robot middle's tightest turn (planning.headland.turn_limits) is 0.65 m, and the passes inside
#: such a bend would be tighter still.
MAX_CURVE_TURN_DEG = 90.0
CURVE_WINDOW_M = 3.0
#: Rows may stick out of field ∪ headlands by this much (GNSS and surveying noise).
ROW_INSIDE_TOLERANCE_M = 0.1
#: No-go zones may stick out of field ∪ headlands, and into each other, by this much (the same
#: noise): more is a zone of another field, or two zones that are one.
NO_GO_TOLERANCE_M = 0.1
#: The longest field name (it names the field in the console, the CLI and file headers).
MAX_NAME_LENGTH = 100
#: Unicode categories a name may not hold: control characters and line/paragraph separators.
_NAME_FORBIDDEN = ("Cc", "Zl", "Zp")


def check_field_name(name: str, where: Where) -> str:
    """The name without surrounding spaces, if it has no control character (NUL, newline,
    tab, ...: anywhere, at the ends too) and 1 to ``MAX_NAME_LENGTH`` characters.

    Raises:
        FieldError: at ``where``'s file, feature ``name``, saying what is wrong.
    """
    at = Where(where.file, feature="name")
    if not isinstance(name, str):
        raise FieldError(at, f"a field name must be text, not {name!r}")
    if len(name) > 10 * MAX_NAME_LENGTH:  # not worth scanning; said without the name
        raise FieldError(
            at, f"the field name is {len(name)} characters long, at most {MAX_NAME_LENGTH}"
        )
    bad = next((c for c in name if unicodedata.category(c) in _NAME_FORBIDDEN), None)
    if bad is not None:
        shown = name if len(name) <= 40 else name[:40] + "…"
        raise FieldError(
            at,
            f"the field name {shown!r} holds a control character (U+{ord(bad):04X}): "
            "no NUL, newline, tab or other control character",
        )
    trimmed = name.strip()
    if not trimmed:
        raise FieldError(at, "the field name is empty")
    if len(trimmed) > MAX_NAME_LENGTH:
        raise FieldError(
            at, f"the field name is {len(trimmed)} characters long, at most {MAX_NAME_LENGTH}"
        )
    return trimmed


def check_lat_lon(lat: float, lon: float, where: Where) -> None:
    """Reject non-finite or out-of-range WGS84 coordinates."""
    if not math.isfinite(lat) or not math.isfinite(lon):
        raise FieldError(where, f"coordinate ({lat}, {lon}) is not a finite number")
    if not -90.0 <= lat <= 90.0:
        raise FieldError(where, f"latitude {lat} is out of range [-90, 90]")
    if not -180.0 <= lon <= 180.0:
        raise FieldError(where, f"longitude {lon} is out of range [-180, 180]")


#: The widest boundary margin: "enlarge slightly" (paper §5), where nothing stops the robot.
MAX_BOUNDARY_MARGIN_M = 2.0


def check_settings(settings: FieldSettings, where: Where) -> None:
    """Reject non-positive spacings and speeds, a boundary margin out of range and unknown
    turning directions."""
    for key in ("row_spacing_m", "working_width_m", "speed_mps"):
        value = getattr(settings, key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise FieldError(where, f"{key} must be a number, not {value!r}")
        if not math.isfinite(value) or value <= 0.0:
            raise FieldError(where, f"{key} must be positive, got {value}")
    margin = settings.boundary_margin_m
    if margin is not None:
        if isinstance(margin, bool) or not isinstance(margin, int | float):
            raise FieldError(where, f"boundary_margin_m must be a number, not {margin!r}")
        if not math.isfinite(margin) or not 0.0 <= margin <= MAX_BOUNDARY_MARGIN_M:
            raise FieldError(
                where,
                f"boundary_margin_m must be from 0 to {MAX_BOUNDARY_MARGIN_M:g} m, got {margin}",
            )
    problem = check_policy(settings.gnss_degraded, settings.gnss_slow_mps, settings.gnss_fixed_s)
    if problem is not None:
        raise FieldError(where, problem)
    if settings.first_turn is not None and settings.first_turn not in TURN_DIRECTIONS:
        raise FieldError(
            where, f"first_turn must be 'left' or 'right', not {settings.first_turn!r}"
        )


#: A vertex closer than this to the line through its neighbours is dropped (m).
SIMPLIFY_M = 0.001
#: The most vertices a ring may keep: the control loop tests the robot against them each tick.
MAX_VERTICES = 5000


def dedupe_ring(ring: Ring) -> Ring:
    """Drop a repeated closing vertex and consecutive duplicates."""
    pts: list[GeoPoint] = []
    wh: list[Where] = []
    for i, p in enumerate(ring.points):
        if pts and p == pts[-1]:
            continue
        pts.append(p)
        wh.append(ring.where_of_vertex(i))
    while len(pts) > 1 and pts[0] == pts[-1]:
        pts.pop()
        wh.pop()
    return Ring(tuple(pts), ring.where, tuple(wh) if ring.vertex_where else ())


#: No ring of a field reaches this far from its frame's origin (a field is a few km across at
#: most; beyond, the projection's arithmetic is no longer exact).
MAX_LOCAL_M = 100_000.0


def local_polygon(ring: Ring, frame: FieldFrame, role: str) -> Polygon:
    if len(ring.points) < 3:
        raise FieldError(
            ring.where, f"{role} has {len(ring.points)} distinct vertices, at least 3 are needed"
        )
    xs, ys = frame.to_local([p.lat for p in ring.points], [p.lon for p in ring.points])
    coords = list(zip(xs.tolist(), ys.tolist(), strict=True))
    far = next((i for i, (x, y) in enumerate(coords) if not math.hypot(x, y) < MAX_LOCAL_M), None)
    if far is not None:
        raise FieldError(
            ring.where_of_vertex(far),
            f"{role} reaches {MAX_LOCAL_M / 1000:g} km or more from the field (vertex {far + 1})",
        )
    lr = LinearRing(coords)
    if not lr.is_simple:
        raise FieldError(_crossing_where(ring, coords, lr), f"{role} ring intersects itself")
    poly = Polygon(coords)
    if poly.area <= 1e-6:
        raise FieldError(ring.where, f"{role} has no area (its vertices are collinear)")
    # Vertices within a millimetre of the line through their neighbours change nothing a robot
    # can follow, and every control tick tests the robot's contour against these rings.
    poly = poly.simplify(SIMPLIFY_M, preserve_topology=True)
    vertices = len(poly.exterior.coords) - 1
    if vertices > MAX_VERTICES:
        raise FieldError(
            ring.where,
            f"{role} has {vertices} vertices (besides those on straight lines): at most "
            f"{MAX_VERTICES} are supported; simplify it in your GIS (to 5 cm, say)",
        )
    return orient(poly, 1.0)


def _crossing_where(ring: Ring, coords: list[tuple[float, float]], lr: LinearRing) -> Where:
    """The source place of the edge nearest to where a ring crosses itself."""
    m = re.search(r"\[([-\d.eE+]+) ([-\d.eE+]+)\]", explain_validity(Polygon(lr)))
    if m is None:
        return ring.where
    hit = Point(float(m.group(1)), float(m.group(2)))
    n = len(coords)
    dists = [LineString([coords[i], coords[(i + 1) % n]]).distance(hit) for i in range(n)]
    return ring.where_of_vertex(min(range(n), key=dists.__getitem__))


def _shared_edge_length(headland: Polygon, main: Polygon) -> float:
    """Length of the longest main-field edge piece lying within tolerance of the headland: the
    common boundary (a headland edge may run on beyond the main field's, as a derived one
    does along the field's end)."""
    band = headland.buffer(SHARED_EDGE_TOLERANCE_M)
    rings = [main.exterior, *main.interiors]  # a headland around a no-go zone borders a hole
    return max(
        (
            LineString([a, b]).intersection(band).length
            for ring in rings
            for a, b in itertools.pairwise(list(ring.coords))
        ),
        default=0.0,
    )


def build_field(defn: FieldDefinition, frame: FieldFrame | None = None) -> Field:
    """Check a definition and project it into its field frame (or into ``frame``: an edit is
    shown in the frame of the field it edits).

    Raises:
        FieldError: naming the file and the line or feature of the first problem found.
    """
    name = check_field_name(defn.name, defn.boundary.where)
    if name != defn.name:
        defn = dataclasses.replace(defn, name=name)
    boundary = dedupe_ring(defn.boundary)
    headlands = tuple(dedupe_ring(h) for h in defn.headlands)
    needs = []
    # A field with no-go zones may have a headland around each zone besides the two ends.
    extra = len(defn.no_go)
    if not 2 <= len(headlands) <= 2 + extra:
        needs.append(f"exactly 2 headlands (one at each end of the rows), found {len(headlands)}")
    if not defn.rows:
        needs.append("a surveyed row (A→B), found none")
    if needs:  # everything missing in one message
        raise FieldError(defn.boundary.where, f"a field needs {', and '.join(needs)}")
    no_go = tuple(dedupe_ring(z) for z in defn.no_go)
    for ring in (boundary, *headlands, *no_go):
        for i, p in enumerate(ring.points):
            check_lat_lon(p.lat, p.lon, ring.where_of_vertex(i))
    for row in defn.rows:
        for p in row.points:
            check_lat_lon(p.lat, p.lon, row.where)
    check_settings(defn.settings, defn.boundary.where)

    if frame is None:
        frame = FieldFrame.around([*boundary.points, *(p for h in headlands for p in h.points)])
    main = local_polygon(boundary, frame, "main field")
    local_headlands = []
    for k, ring in enumerate(headlands, start=1):
        poly = local_polygon(ring, frame, f"headland {k}")
        if k > 2 and poly.within(main.buffer(SHARED_EDGE_TOLERANCE_M)):
            # A headland around a no-go zone (a derived field's headland 3, 4, ...) lies inside
            # the main field's boundary: it is a hole in the main field.
            main = orient(main.difference(poly), 1.0)
            if not isinstance(main, Polygon):
                raise FieldError(ring.where, f"headland {k} cuts the main field in parts")
        shared = _shared_edge_length(poly, main)
        if shared < MIN_SHARED_EDGE_M:
            raise FieldError(
                ring.where,
                f"headland {k} does not share an edge with the main field "
                f"(within {SHARED_EDGE_TOLERANCE_M} m)",
            )
        overlap = poly.intersection(main).area
        if overlap > max(1.0, 0.01 * poly.area):
            raise FieldError(
                ring.where, f"headland {k} overlaps the main field by {overlap:.1f} m²"
            )
        local_headlands.append(poly)
    if local_headlands[0].intersection(local_headlands[1]).area > 1.0:
        raise FieldError(headlands[1].where, "headland 2 overlaps headland 1")
    local_no_go = _no_go_zones(no_go, frame, shapely.union_all([main, *local_headlands]))

    rows: list[LocalRow] = []
    region = shapely.union_all([main, *local_headlands]).buffer(ROW_INSIDE_TOLERANCE_M)
    reach = main.length + 1.0  # rows continued this far along their end tangents reach across
    for k, row in enumerate(defn.rows, start=1):
        local = _local_row(row, frame)
        if local.length_m < 1.0:
            raise FieldError(
                row.where, f"row {k} is {local.length_m:.2f} m long, too short to follow"
            )
        if not region.contains(local.line):
            outside = local.line.difference(region).length
            raise FieldError(
                row.where,
                f"row {k} is not inside the field and headlands "
                f"({outside:.2f} m of it lies outside)",
            )
        if local.curved:
            _check_curve(local, k, row.where)
        rows.append(local)
    for k, other in enumerate(rows[1:], start=2):
        if rows[0].curved or other.curved:
            _check_offset(rows[0], other, k, defn.rows[k - 1].where, reach)
            continue
        diff = abs(other.heading_rad - rows[0].heading_rad) % math.pi
        angle = math.degrees(min(diff, math.pi - diff))
        if angle > MAX_ROW_ANGLE_DEG:
            raise FieldError(
                defn.rows[k - 1].where,
                f"row {k} is not parallel to row 1: {angle:.1f}° apart "
                f"(at most {MAX_ROW_ANGLE_DEG:.0f}°)",
            )

    width = defn.settings.working_width_m
    if width is None:
        if len(rows) < 2:
            raise FieldError(
                defn.rows[0].where,
                "working width is not set and there is no second row (C→D) to measure it from",
            )
        width = _row_distance(rows[0], rows[1], reach)
        if width < 0.05:
            raise FieldError(
                defn.rows[1].where,
                f"rows 1 and 2 are {width:.3f} m apart: the working width must be positive",
            )
    return Field(defn, frame, main, tuple(local_headlands), tuple(rows), float(width), local_no_go)


def _m2(area: float) -> str:
    """An area for a message: to a tenth of a square metre, never "0.0 m²"."""
    return f"{area:.1f} m²" if area >= 0.05 else "less than 0.1 m²"


def _no_go_zones(
    zones: tuple[Ring, ...], frame: FieldFrame, field_area: Polygon | MultiPolygon
) -> tuple[Polygon, ...]:
    """The no-go zones in the field frame, each a simple polygon inside the field and its
    headlands (within ``NO_GO_TOLERANCE_M``) and overlapping no other. A zone may cross the
    main field's edge into a headland: where the passes end around it is the planner's call.

    Raises:
        FieldError: at the zone, naming it by its number (from 1).
    """
    allowed = field_area.buffer(NO_GO_TOLERANCE_M)
    polys: list[Polygon] = []
    for k, ring in enumerate(zones, start=1):
        poly = local_polygon(ring, frame, f"no-go zone {k}")
        if not allowed.contains(poly):
            inside = poly.intersection(field_area).area
            if inside <= 1e-6:
                raise FieldError(
                    ring.where,
                    f"no-go zone {k} lies outside the field and headlands (none of its "
                    f"{_m2(poly.area)} is inside them)",
                )
            raise FieldError(
                ring.where,
                f"no-go zone {k} lies partly outside the field and headlands "
                f"({_m2(poly.area - inside)} of it)",
            )
        for j, other in enumerate(polys, start=1):
            overlap = poly.intersection(other)
            # Deeper than the tolerance somewhere: not two zones surveyed edge to edge.
            if overlap.area > 0.0 and not overlap.buffer(-0.5 * NO_GO_TOLERANCE_M).is_empty:
                raise FieldError(
                    ring.where,
                    f"no-go zone {k} overlaps no-go zone {j} by {_m2(overlap.area)}: "
                    "give them as one zone",
                )
        polys.append(poly)
    return tuple(polys)


def _local_row(row: Row, frame: FieldFrame) -> LocalRow:
    """A row in the field frame. Of a curve, positions within ``SIMPLIFY_M`` of the line
    through their neighbours are dropped: positions on one straight line make a straight row."""
    start, end = frame.point_to_local(row.start), frame.point_to_local(row.end)
    if not row.curved:
        return LocalRow(start, end)
    pts = polyline.without_repeats([frame.point_to_local(p) for p in row.points])
    if len(pts) < 3:
        return LocalRow(start, end)
    kept = list(LineString(pts).simplify(SIMPLIFY_M, preserve_topology=False).coords)
    return LocalRow(start, end, tuple((float(x), float(y)) for x, y in kept[1:-1]))


def _check_curve(row: LocalRow, k: int, where: Where) -> None:
    """Refuse a curved row the robot cannot follow: one that turns back or crosses itself."""
    turn, at = polyline.largest_turn_within(row.points, CURVE_WINDOW_M)
    if math.degrees(turn) > MAX_CURVE_TURN_DEG:
        raise FieldError(
            where,
            f"row {k} turns back: its heading changes by {math.degrees(turn):.0f}° within "
            f"{CURVE_WINDOW_M:.0f} m, {at:.1f} m from its start (at most "
            f"{MAX_CURVE_TURN_DEG:.0f}° within {CURVE_WINDOW_M:.0f} m)",
        )
    if not row.line.is_simple:
        raise FieldError(where, f"row {k} crosses itself")


def _check_offset(first: LocalRow, other: LocalRow, k: int, where: Where, reach_m: float) -> None:
    """Refuse a row whose distance from a curved row 1 (or a curved row beside a straight row 1)
    varies by more than ``MAX_ROW_ANGLE_DEG`` would make it vary over the row's length."""
    ref = first.extended(reach_m)
    line = other.line
    samples = max(2, math.ceil(line.length / 0.5) + 1)
    offsets = [
        polyline.side_offset(ref, q.x, q.y)
        for q in (line.interpolate(i / (samples - 1), normalized=True) for i in range(samples))
    ]
    varies = max(offsets) - min(offsets)
    allowed = other.length_m * math.tan(math.radians(MAX_ROW_ANGLE_DEG))
    if varies > allowed:
        raise FieldError(
            where,
            f"row {k} is not parallel to row 1: its distance from row 1 varies by {varies:.2f} m "
            f"along it (at most {allowed:.2f} m, {MAX_ROW_ANGLE_DEG:.0f}° over its length)",
        )


def _row_distance(first: LocalRow, second: LocalRow, reach_m: float) -> float:
    """Perpendicular distance from the midpoint of ``second`` to the line through ``first``;
    of curves, from the point halfway along ``second`` to ``first`` continued along its end
    tangents."""
    if first.curved or second.curved:
        mid = second.line.interpolate(0.5, normalized=True)
        return abs(first.side_offset((mid.x, mid.y), reach_m))
    ux, uy = math.cos(first.heading_rad), math.sin(first.heading_rad)
    mx = 0.5 * (second.start[0] + second.end[0]) - first.start[0]
    my = 0.5 * (second.start[1] + second.end[1]) - first.start[1]
    return abs(ux * my - uy * mx)
