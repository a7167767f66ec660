"""Curved passes from a guidance curve (issue 12): offsets of the curve one working width apart,
clipped to the main field, in driving order with alternating direction, and headland turns
built on the passes' end tangents. Fields are drawn in metres and surveyed in WGS84."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from rowpilot.field import FieldError, build_field
from rowpilot.field.errors import Where
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.isoxml import parse_isoxml, to_isoxml
from rowpilot.field.kml import parse_kml, to_kml
from rowpilot.field.model import Field, FieldDefinition, FieldSettings, Ring, Row
from rowpilot.geometry import FieldFrame, normalize_angle, polyline
from rowpilot.planning import headland, plan_passes
from rowpilot.planning.mission import Mission
from rowpilot.planning.turn_choice import (
    HeadlandParams,
    generate_turn,
    ideal_turn_start,
)
from rowpilot.vehicle.params import VehicleParams

Point2 = tuple[float, float]
WIDTH_M = 1.5
#: The robot's turn limits at the paper's 0.3 m/s.
LIMITS = headland.turn_limits(VehicleParams(), 0.3)


def centreline(
    pieces: Sequence[tuple[float, float]], heading_deg: float = 17.0, step_m: float = 1.0
) -> list[Point2]:
    """A curve from the origin, heading ``heading_deg`` (CCW from east), of pieces of (length m,
    curvature 1/m, left positive), sampled exactly on it about ``step_m`` apart."""
    x = y = 0.0
    h = math.radians(heading_deg)
    pts = [(x, y)]
    for length, kappa in pieces:
        n = max(1, round(length / step_m))
        ds = length / n
        for _ in range(n):
            if kappa == 0.0:
                x, y = x + ds * math.cos(h), y + ds * math.sin(h)
            else:
                h1 = h + kappa * ds
                x += (math.sin(h1) - math.sin(h)) / kappa
                y -= (math.cos(h1) - math.cos(h)) / kappa
                h = h1
            pts.append((x, y))
    return pts


def curved_field(
    row: Sequence[Point2],
    *,
    left_m: float = 9.5,
    right_m: float = 2.0,
    headland_m: float = 18.0,
    second_row: bool = True,
    lat: float = 51.9875,
    lon: float = 5.661,
    **settings: object,
) -> FieldDefinition:
    """A field along a curved row 1 (field-frame metres around (lat, lon)): the main field
    between the row's offsets ``left_m`` to its left and ``right_m`` to its right, squared off
    at its ends, a ``headland_m`` deep headland beyond each end along the end tangents, and a
    curved row 2 one working width to the left of row 1."""
    frame = FieldFrame(lat, lon)

    def geo(points: Sequence[Point2]) -> tuple:
        return tuple(frame.point_to_wgs84(x, y) for x, y in points)

    left, right = polyline.offset(row, left_m), polyline.offset(row, -right_m)
    h0, h1 = polyline.start_heading(row), polyline.end_heading(row)

    def ahead(p: Point2, h: float, d: float) -> Point2:
        return (p[0] + d * math.cos(h), p[1] + d * math.sin(h))

    head1 = [ahead(right[0], h0, -headland_m), ahead(left[0], h0, -headland_m), left[0], right[0]]
    head2 = [right[-1], left[-1], ahead(left[-1], h1, headland_m), ahead(right[-1], h1, headland_m)]
    f = "<curved field>"
    rows = [Row(*geo([row[0], row[-1]]), Where(f, feature="row 1"), geo(row[1:-1]))]
    if second_row:
        r2 = polyline.offset(row, WIDTH_M)
        rows.append(Row(*geo([r2[0], r2[-1]]), Where(f, feature="row 2"), geo(r2[1:-1])))
    return FieldDefinition(
        "curved",
        Ring(geo(right + left[::-1]), Where(f, feature="field")),
        (
            Ring(geo(head1), Where(f, feature="headland 1")),
            Ring(geo(head2), Where(f, feature="headland 2")),
        ),
        tuple(rows),
        FieldSettings(**settings),  # type: ignore[arg-type]
    )


#: A gentle S: 25 m bending left, 25 m bending right, radius 40 m.
S_CURVE = centreline([(25.0, 1 / 40.0), (25.0, -1 / 40.0)])
#: An arc of radius 30 m, 50 m long, bending left (the passes on its inside) or right.
ARC_LEFT = centreline([(50.0, 1 / 30.0)])
ARC_RIGHT = centreline([(50.0, -1 / 30.0)])
SHAPES = {"S": S_CURVE, "arc inside": ARC_LEFT, "arc outside": ARC_RIGHT}


def _field(row: Sequence[Point2], **kw: object) -> Field:
    return build_field(curved_field(row, **kw))


def _reference(field: Field) -> LineString:
    """Row 1 continued along its end tangents, as the passes are laid out from it."""
    return LineString(field.rows[0].extended(200.0))


def _samples(path: Sequence[Point2], n: int = 400) -> list[Point]:
    line = LineString(path)
    return [line.interpolate(i / (n - 1), normalized=True) for i in range(n)]


@pytest.fixture(scope="module", params=list(SHAPES), ids=list(SHAPES))
def planned(request):
    field = _field(SHAPES[request.param])
    return field, plan_passes(field)


# --- the field ------------------------------------------------------------------------------


def test_a_curved_row_is_a_polyline_and_row_2_gives_the_working_width():
    field = _field(S_CURVE)
    row = field.rows[0]
    assert row.curved and len(row.points) > 20
    assert row.length_m == pytest.approx(50.0, abs=0.01)
    # Measured from the curve: row 2 is its offset by 1.5 m, to the left.
    assert field.working_width_m == pytest.approx(WIDTH_M, abs=1e-6)
    assert field.natural_first_turn() == "left"
    # heading_rad is the start tangent, end_heading_rad the end tangent: an S ends as it began.
    assert row.heading_rad == pytest.approx(row.end_heading_rad, abs=1e-6)
    arc = _field(ARC_LEFT).rows[0]
    turned = normalize_angle(arc.end_heading_rad - arc.heading_rad)
    assert turned == pytest.approx(50.0 / 30.0 - 1.0 / 30.0, abs=1e-6)  # less one segment


def test_positions_on_a_straight_line_make_a_straight_row_planned_as_before():
    straight = centreline([(50.0, 0.0)])
    curved_def = curved_field(straight)
    two_points = curved_field([straight[0], straight[-1]])
    a, b = build_field(curved_def), build_field(two_points)
    assert not a.rows[0].curved
    pa, pb = plan_passes(a), plan_passes(b)
    assert len(pa.passes) == len(pb.passes) == 6
    for p, q in zip(pa.passes, pb.passes, strict=True):
        assert p.path == (p.start, p.end) and not p.curved
        assert np.allclose(p.path, q.path, rtol=0.0, atol=1e-6)


@pytest.mark.parametrize(
    ("row", "expected"),
    [
        (  # 20 m north, then back south half a metre beside itself: a hairpin
            [(0.0, 0.0), (0.0, 20.0), (0.5, 20.0), (0.5, 5.0)],
            "row 1 turns back: its heading changes by 180° within 3 m, 20.0 m from its start "
            "(at most 90° within 3 m)",
        ),
        (  # a gentle loop (radius 6 m) that crosses itself
            centreline([(10.0, 0.0), (2 * math.pi * 6.0 + 4.0, 1 / 6.0), (10.0, 0.0)], 90.0),
            "row 1 crosses itself",
        ),
    ],
)
def test_a_curve_the_robot_cannot_follow_is_refused_by_name(row, expected):
    wide = curved_field(centreline([(50.0, 0.0)], 90.0), left_m=30.0, right_m=30.0)
    frame = FieldFrame(51.9875, 5.661)
    geo = [frame.point_to_wgs84(x, y + 5.0) for x, y in row]
    defn = FieldDefinition(
        wide.name,
        wide.boundary,
        wide.headlands,
        (Row(geo[0], geo[-1], Where("<curved field>", feature="row 1"), tuple(geo[1:-1])),),
        FieldSettings(working_width_m=WIDTH_M),
    )
    with pytest.raises(FieldError) as err:
        build_field(defn)
    assert str(err.value) == f"<curved field>: row 1: {expected}"


def test_a_row_2_drifting_away_from_the_curve_is_not_parallel_to_it():
    # Row 2 starts 1.5 m beside the S and ends 7 m beside it: 5.5 m more over 50 m (6.3°).
    normals = polyline.vertex_normals(S_CURVE)
    s = polyline.stations(S_CURVE) / 50.0
    drifting = [
        (x + (1.5 + 5.5 * t) * nx, y + (1.5 + 5.5 * t) * ny)
        for (x, y), (nx, ny), t in zip(S_CURVE, normals, s, strict=True)
    ]
    defn = curved_field(S_CURVE)
    frame = FieldFrame(51.9875, 5.661)
    geo = [frame.point_to_wgs84(x, y) for x, y in drifting]
    row2 = Row(geo[0], geo[-1], defn.rows[1].where, tuple(geo[1:-1]))
    defn = FieldDefinition(defn.name, defn.boundary, defn.headlands, (defn.rows[0], row2))
    with pytest.raises(FieldError) as err:
        build_field(defn)
    allowed = LineString(drifting).length * math.tan(math.radians(5.0))
    assert str(err.value) == (
        "<curved field>: row 2: row 2 is not parallel to row 1: its distance from row 1 varies "
        f"by 5.50 m along it (at most {allowed:.2f} m, 5° over its length)"
    )
    # Drifting by 1 m instead is a surveyed row 2 a little off, and gives the working width
    # at its middle.
    geo = [
        frame.point_to_wgs84(x + (1.5 + t) * nx, y + (1.5 + t) * ny)
        for (x, y), (nx, ny), t in zip(S_CURVE, normals, s, strict=True)
    ]
    row2 = Row(geo[0], geo[-1], defn.rows[1].where, tuple(geo[1:-1]))
    field = build_field(
        FieldDefinition(defn.name, defn.boundary, defn.headlands, (defn.rows[0], row2))
    )
    assert field.working_width_m == pytest.approx(2.0, abs=0.05)  # its middle by its length


# --- the passes -----------------------------------------------------------------------------


def test_passes_are_offsets_exactly_k_working_widths_from_the_curve(planned):
    field, plan = planned
    ref = _reference(field)
    assert len(plan.passes) == 6
    for p in plan.passes:
        assert p.curved and p.offset_m == pytest.approx(p.index * WIDTH_M, abs=1e-6)
        # Mitred offsets: every vertex exactly k·w from the lines of the row's segments beside
        # it, so every segment exactly k·w from its own.
        for x, y in p.path:
            assert abs(polyline.side_offset(list(ref.coords), x, y)) == pytest.approx(
                p.offset_m, abs=1e-6
            )
        # From the row itself: k·w everywhere, but by up to k·w·(1/cos(θ/2) − 1) more at a
        # vertex on the outside of a bend, from the row's vertex: 1 mm for 7.5 m outside a
        # 30 m radius drawn in 1 m segments (θ = 1/30).
        dist = np.array([ref.distance(q) for q in _samples(p.path)])
        assert np.abs(dist - p.offset_m).max() < 1.1e-3, p.index
        assert np.median(np.abs(dist - p.offset_m)) < 1e-6, p.index
        # On the turn side (left) of A→B.
        mid = LineString(p.path).interpolate(0.5, normalized=True)
        side = field.rows[0].side_offset((mid.x, mid.y), 200.0)
        assert p.index == 0 or side > 0.0


def test_passes_are_clipped_to_the_main_field(planned):
    field, plan = planned
    boundary = field.main.exterior
    for p in plan.passes:
        assert LineString(p.path).difference(field.main.buffer(1e-6)).length < 1e-6
        assert boundary.distance(Point(p.start)) < 2e-6 and boundary.distance(Point(p.end)) < 2e-6
        assert field.headlands[p.end_headland].distance(Point(p.end)) < 2e-6
        assert p.length_m == pytest.approx(polyline.length_m(p.path), abs=1e-9)
        assert p.path[0] == p.start and p.path[-1] == p.end


def test_pass_lengths_follow_their_radius():
    field = _field(ARC_LEFT)
    row = field.rows[0]
    headings = np.unwrap([polyline.start_heading(row.points[i : i + 2]) for i in range(50)])
    mitres = 2.0 * np.tan(0.5 * np.diff(headings)).sum()  # ≈ the 49/30 rad the chords turn
    for p in plan_passes(field).passes:
        # On the inside of the arc: each mitred vertex takes 2·k·w·tan(θ/2) off the length.
        assert p.length_m == pytest.approx(row.length_m - p.offset_m * mitres, abs=1e-5)


def test_driving_order_alternates_and_end_tangents_follow_the_curve(planned):
    field, plan = planned
    row = field.rows[0]
    assert [p.end_headland for p in plan.passes] == [1, 0, 1, 0, 1, 0]
    assert [p.turn for p in plan.passes] == ["left", "right", "left", "right", "left", None]
    assert plan.headland_turns == {1: "left", 0: "right"}
    for p in plan.passes:
        # Offsets share the curve's tangents: pass k ends along the row's end tangent (even k)
        # or, driven back, along its start tangent reversed.
        if p.index % 2 == 0:
            want_start, want_end = row.heading_rad, row.end_heading_rad
        else:
            want_start, want_end = row.end_heading_rad + math.pi, row.heading_rad + math.pi
        assert normalize_angle(p.heading_rad - want_start) == pytest.approx(0.0, abs=1e-6)
        assert normalize_angle(p.end_heading_rad - want_end) == pytest.approx(0.0, abs=1e-6)
    for a, b in zip(plan.passes, plan.passes[1:], strict=False):
        assert math.dist(a.end, b.start) == pytest.approx(WIDTH_M, abs=1e-3)


def _rectangle_field(row: Sequence[Point2], **settings: object) -> Field:
    """A 60 m × 45 m main field with 18 m headlands north and south, and one row."""
    frame = FieldFrame(51.9875, 5.661)

    def ring(xy: Sequence[Point2], name: str) -> Ring:
        return Ring(tuple(frame.point_to_wgs84(x, y) for x, y in xy), Where("<f>", feature=name))

    geo = [frame.point_to_wgs84(x, y) for x, y in row]
    return build_field(
        FieldDefinition(
            "bend",
            ring([(-30, 0), (30, 0), (30, 45), (-30, 45)], "field"),
            (
                ring([(-30, -18), (30, -18), (30, 0), (-30, 0)], "headland 1"),
                ring([(-30, 45), (30, 45), (30, 63), (-30, 63)], "headland 2"),
            ),
            (Row(geo[0], geo[-1], Where("<f>", feature="row 1"), tuple(geo[1:-1])),),
            FieldSettings(**settings),  # type: ignore[arg-type]
        )
    )


def test_a_pass_that_would_loop_inside_a_bend_is_refused_by_name():
    # 20 m north, a 45° bend of radius 5 m to the right, on to the north-east; the passes to
    # the right, on the inside of the bend.
    row = centreline([(20.0, 0.0), (5.0 * math.pi / 4.0, -1 / 5.0), (25.0, 0.0)], 90.0)
    row = [(x, y + 1.0) for x, y in row]
    field = _rectangle_field(row, working_width_m=2.0, first_turn="right")
    with pytest.raises(FieldError) as err:
        plan_passes(field)
    assert str(err.value) == (
        "<f>: row 1: pass 4 would loop: it lies 6.00 m inside a bend of row 1 of radius "
        "5.00 m, 21.0 m from its start"
    )
    field = _rectangle_field(row, working_width_m=1.5, first_turn="right")
    with pytest.raises(FieldError) as err:
        plan_passes(field)
    assert str(err.value) == (
        "<f>: row 1: pass 4 would bend with a radius of 0.50 m, tighter than the robot's "
        "smallest path radius of 0.65 m: it lies 4.50 m inside a bend of row 1 of radius "
        "5.00 m, 21.0 m from its start"
    )
    # Bending the other way, the passes lie outside the bend and are planned.
    assert len(plan_passes(field, "left").passes) > 10


# --- the mission and the turns --------------------------------------------------------------


def test_the_mission_follows_the_curves_and_continues_them_beyond_the_plan():
    field = _field(S_CURVE)
    plan = plan_passes(field)
    mission = Mission.create(field, plan)
    for p in plan.passes:
        line = mission.line(p.index)
        assert line.curved and line.waypoints == list(p.path)
        assert line.end_heading_rad == p.end_heading_rad and line.length_m == p.length_m
        mid = polyline.point_at(line.waypoints, 10.0)
        assert line.along_m(*mid) == pytest.approx(10.0, abs=1e-9)
    # A first turn to the right leads outside: the passes there are offsets of pass 0.
    outward = Mission.for_run(field, "right")
    assert len(outward.plan.passes) == 1 and outward.pass_count == 6
    for k in range(1, 6):
        line = outward.line(k)
        assert not line.planned and line.curved
        for x, y in line.waypoints:
            d = polyline.side_offset(outward.plan.passes[0].path, x, y)
            assert d == pytest.approx(-k * WIDTH_M, abs=1e-6)
        ahead = polyline.point_at(line.waypoints, 1.0)
        side = polyline.side_offset(outward.plan.passes[0].path, *ahead)
        assert side < 0.0  # to the right of pass 0
        # Driven back and forth as planned passes are.
        along0 = normalize_angle(line.heading_rad - outward.plan.passes[0].heading_rad)
        assert abs(along0) < 0.1 if k % 2 == 0 else abs(along0) > math.pi - 0.1


def test_heading_along_a_curved_pass_is_its_tangent_where_the_robot_is():
    field = _field(ARC_LEFT)
    line = Mission.create(field, plan_passes(field)).line(0)
    for s in (0.5, 20.0, 49.5):
        x, y = polyline.point_at(line.waypoints, s)
        assert line.heading_at(x, y) == pytest.approx(
            line.heading_rad + (s // 1.0) / 30.0, abs=0.02
        )
    # Before the start and past the end: the end tangents.
    h0, h1 = line.heading_rad, line.end_heading_rad
    sx, sy = line.start
    assert line.heading_at(sx - 5 * math.cos(h0), sy - 5 * math.sin(h0)) == h0
    ex, ey = line.end
    assert line.heading_at(ex + 5 * math.cos(h1), ey + 5 * math.sin(h1)) == h1


@pytest.mark.parametrize("generator", ["paper", "smooth"])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_the_turn_is_built_on_the_end_tangent_and_joins_the_next_pass(shape, generator):
    field = _field(SHAPES[shape])
    mission = Mission.create(field, plan_passes(field))
    params = HeadlandParams(generator=generator)
    for k in (0, 1):
        mission.current = k
        line, nxt = mission.line(k), mission.line(k + 1)
        boundary = mission.boundary_ahead()
        start = ideal_turn_start(line, boundary, params)
        assert start is not None
        a, heading = start
        # 3 m along the curve before its end, heading along its tangent there.
        assert polyline.station_of(line.waypoints, *a) == pytest.approx(
            line.length_m - 3.0, abs=1e-6
        )
        assert heading == pytest.approx(line.heading_at(*a))
        turn = generate_turn(line, boundary, WIDTH_M, a, heading, params, LIMITS, nxt)
        pts, path = turn.points, turn.path
        u = (math.cos(line.end_heading_rad), math.sin(line.end_heading_rad))
        v = (math.cos(nxt.heading_rad), math.sin(nxt.heading_rad))
        # b and c on the pass's end tangent, 6.5 m and 8 m past the boundary (the pass end).
        for q, depth in ((pts.b, 6.5), (pts.c, 8.0)):
            assert q == pytest.approx((line.end[0] + depth * u[0], line.end[1] + depth * u[1]))
        # e and f on the next pass's start tangent, continued back into the headland.
        for q, depth in ((pts.e, 6.5), (pts.f, 8.0)):
            assert q == pytest.approx((nxt.start[0] - depth * v[0], nxt.start[1] - depth * v[1]))
        # d on the next pass, one working width beside a.
        assert LineString(nxt.waypoints).distance(Point(pts.d)) < 1e-9
        assert math.dist(pts.d, a) == pytest.approx(WIDTH_M, abs=1e-3)
        # The path leaves along the pass and comes back along the next one, without a jump.
        assert path[0] == pytest.approx(a) and path[-1] == pts.d
        steps = [math.dist(p, q) for p, q in itertools.pairwise(path)]
        assert max(steps) < 8.0 and min(steps) >= 0.01
        on_pass = [q for q in path if LineString(line.waypoints).distance(Point(q)) < 1e-9]
        on_next = [q for q in path if LineString(nxt.waypoints).distance(Point(q)) < 1e-9]
        assert line.end in on_pass and nxt.start in on_next
        if generator == "smooth":
            curvature = np.abs(headland.path_curvature(path))
            assert curvature.max() <= LIMITS.max_curvature_per_m * 1.01
            assert len(turn.curvature) == len(path) - 2


# --- the field files carry the curve --------------------------------------------------------


def _same_rows(a: FieldDefinition, b: FieldDefinition) -> None:
    assert len(a.rows) == len(b.rows)
    for ra, rb in zip(a.rows, b.rows, strict=True):
        assert len(ra.points) == len(rb.points) and rb.curved
        for p, q in zip(ra.points, rb.points, strict=True):
            assert abs(p.lat - q.lat) < 1e-9 and abs(p.lon - q.lon) < 1e-9


def test_curved_rows_round_trip_through_geojson_kml_and_isoxml():
    defn = curved_field(S_CURVE, working_width_m=WIDTH_M)
    _same_rows(defn, parse_geojson(to_geojson(defn), "f.geojson"))
    _same_rows(defn, parse_kml(to_kml(defn).encode(), "f.kml"))
    back = parse_isoxml(to_isoxml(defn).encode(), "TASKDATA.XML")
    _same_rows(defn, back)
    assert 'C="3"' in to_isoxml(defn)  # written as AB curves
    a = plan_passes(build_field(back)).passes[3].path
    b = plan_passes(build_field(defn)).passes[3].path
    assert np.allclose(a, b, rtol=0.0, atol=1e-3)  # PNT C, D to 1e-9°: 0.1 mm
