"""Headlands derived from a boundary alone, as farm software exports a field: the end-headland
layout on rectangles, trapezoids and skewed fields, the headland ring on an L-shape and a
hexagon, rows from the guidance line, the bearing or the longest edge, and every message."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from rowpilot.field import FieldError, build_field
from rowpilot.field.derive import (
    MIN_DRIVABLE_PASS_M,
    DeriveOptions,
    TurnRoom,
    derive_field,
)
from rowpilot.field.errors import Where
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.io import parse_file
from rowpilot.field.isoxml import to_isoxml
from rowpilot.field.kml import to_kml
from rowpilot.field.model import FieldDefinition, Ring, Row
from rowpilot.geometry import FieldFrame
from rowpilot.planning import plan_passes
from rowpilot.planning.route import turn_room

from .test_farm_exports import _placemark, google_earth

ROOM = turn_room(1.5)
#: Near Dronten, in the frame every shape here is drawn in (x east, y north, metres).
FRAME = FieldFrame(52.52, 5.70)


def _ring(xy, file="t.geojson") -> Ring:
    return Ring(tuple(FRAME.point_to_wgs84(x, y) for x, y in xy), Where(file, feature="feature 1"))


def _boundary(xy, **settings) -> FieldDefinition:
    return FieldDefinition("parcel", _ring(xy), (), ()).with_settings(**settings)


def _derive(xy, width=12.0, bearing=None, rows=(), **settings):
    defn = FieldDefinition("parcel", _ring(xy), (), tuple(rows)).with_settings(**settings)
    derived = derive_field(defn, DeriveOptions(width, bearing, turn_room))
    field = build_field(derived)
    return derived, field, plan_passes(field)


def _local(field, polygon_or_points):
    """Shapes of a built field in the test's frame (the field's frame has its own origin)."""
    pts = polygon_or_points
    geo = [field.frame.point_to_wgs84(x, y) for x, y in pts]
    return [FRAME.point_to_local(p) for p in geo]


def _pass_lines(field, plan):
    return [LineString(_local(field, [p.start, p.end])) for p in plan.passes]


# --- end headlands ----------------------------------------------------------------------------


def test_a_rectangle_gets_end_headlands_and_passes_clear_of_its_sides():
    w, length = 24.0, 60.0
    derived, field, plan = _derive([(0, 0), (w, 0), (w, length), (0, length)], bearing=0.0)
    d = derived.derived
    assert d is not None
    assert (d.layout, d.direction_from, d.headland_width_m) == ("end headlands", "row bearing", 12)
    # The outer passes keep the turns' room from the sides; the main field is what they cover.
    side = ROOM.side_m
    expected_passes = math.floor((w - 2 * side) / 1.5 + 1e-9) + 1
    assert len(plan.passes) == expected_passes == 14
    lines = _pass_lines(field, plan)
    xs = sorted(line.coords[0][0] for line in lines)
    # The first pass (east, the first turn left) as near the side as the room allows.
    assert w - xs[-1] == pytest.approx(side, abs=0.05)
    assert w - xs[-1] >= side - 1e-6 and xs[0] >= side - 1e-6
    assert np.diff(xs) == pytest.approx([1.5] * (len(xs) - 1), abs=1e-3)
    for line in lines:  # every pass runs the whole main field, 12 m from each end
        ys = sorted(y for _, y in line.coords)
        assert ys == pytest.approx([12.0, length - 12.0], abs=0.01)
    # The main field is the passes' swaths, and at most a few centimetres more on one side.
    spare = field.main.area / (length - 24.0) - ((xs[-1] - xs[0]) + 1.5)
    assert -1e-6 <= spare <= 0.1 + 1e-6
    assert plan.uncovered_beyond_m == pytest.approx(spare, abs=1e-3)
    # Boundary = main field ∪ both headlands, without overlap.
    total = field.main.area + sum(h.area for h in field.headlands)
    assert total == pytest.approx(w * length, rel=1e-4)
    assert plan.uncovered_behind_m == pytest.approx(0.0, abs=1e-6)


def test_the_longest_edge_gives_the_rows_when_nothing_else_does():
    derived, _, plan = _derive([(0, 0), (70, 0), (70, 30), (0, 30)])
    assert derived.derived is not None
    assert derived.derived.direction_from == "longest edge"
    assert derived.derived.row_bearing_deg % 180.0 == pytest.approx(90.0, abs=1e-3)
    assert len(plan.passes) == math.floor((30 - 2 * ROOM.side_m) / 1.5 + 1e-9) + 1


@pytest.mark.parametrize("first_turn", ["left", "right"])
def test_a_trapezoid_with_a_leaning_side_keeps_the_turns_clear_over_the_headland(first_turn):
    # The east side leans in by 4 m over 70 m: beside the north headland it is 0.7 m further in
    # than beside the main field, and the outer pass is moved in for it.
    xy = [(0, 0), (30, 0), (26, 70), (3, 75)]
    derived, field, plan = _derive(xy, bearing=0.0, first_turn=first_turn)
    assert derived.derived is not None and derived.derived.layout == "end headlands"
    outline = Polygon(xy)
    for line in _pass_lines(field, plan):
        x = line.coords[0][0]
        ys = [y for _, y in line.coords]
        # Along the pass and 10 m beyond its ends, the side boundary stays ROOM.side_m away.
        lo, hi = min(ys) - ROOM.depth_m, max(ys) + ROOM.depth_m
        for y in np.linspace(lo, hi, 60):
            inside_end = outline.contains(LineString([(x, y), (x, y + 1e-3)]))
            if not inside_end:
                continue  # beyond the field's end, not its side
            west = LineString([(x - ROOM.side_m, y), (x, y)])
            east = LineString([(x, y), (x + ROOM.side_m, y)])
            assert outline.buffer(1e-6).contains(west) or outline.buffer(1e-6).contains(east)
    first = plan.passes[0]
    assert plan.first_turn == first_turn
    start_x = _local(field, [first.start])[0][0]
    # Turning left at the first headland, the robot starts on the east side, and vice versa.
    assert (start_x > 15.0) == (first_turn == "left")


def test_skewed_end_edges_keep_end_headlands():
    # 24 m × 50 m, the ends skewed 8° to the rows (as in the paper's field).
    skew = math.tan(math.radians(8.0)) * 24.0
    derived, _, plan = _derive([(0, 0), (24, -skew), (24, 50 - skew), (0, 50)], bearing=0.0)
    assert derived.derived is not None and derived.derived.layout == "end headlands"
    assert len(plan.passes) == 14
    for p in plan.passes:
        assert p.length_m == pytest.approx(50.0 - 2 * 12.0 / math.cos(math.radians(8.0)), abs=0.05)


# --- headland ring ----------------------------------------------------------------------------


def test_an_l_shape_gets_a_headland_ring_cut_where_the_passes_end():
    xy = [(0, 0), (60, 0), (60, 36), (30, 36), (30, 80), (0, 80)]
    derived, field, plan = _derive(xy, bearing=0.0)
    assert derived.derived is not None and derived.derived.layout == "headland ring"
    main = Polygon(_local(field, np.asarray(field.main.exterior.coords)))
    assert main.buffer(1e-3).within(Polygon(xy).buffer(-12.0, join_style="mitre").buffer(0.01))
    # Each half holds the ends of the passes of its end: the south ends in headland 1.
    starts = [p.start for p in plan.passes]
    ends = [p.end for p in plan.passes]
    south = [s if s[1] < e[1] else e for s, e in zip(starts, ends, strict=True)]
    h1, h2 = field.headlands
    assert all(h1.distance(Point(p)) < 0.01 for p in south)
    assert all(h2.distance(Point(p)) > 1.0 for p in south)
    # Passes in the L's two arms: 36 m − 24 m = 12 m long in the foot, 56 m in the upright.
    lengths = sorted({round(p.length_m) for p in plan.passes})
    assert lengths == [12, 56]
    assert len(plan.passes) == math.floor((60 - 24 - 1.5) / 1.5 + 1e-9) + 1


def test_a_hexagon_drops_the_passes_too_short_to_drive():
    xy = [(10, 0), (30, 0), (40, 30), (30, 60), (10, 60), (0, 30)]
    derived, _, plan = _derive(xy, bearing=90.0)
    assert derived.derived is not None and derived.derived.layout == "headland ring"
    assert min(p.length_m for p in plan.passes) >= MIN_DRIVABLE_PASS_M - 1e-6


# --- guidance lines ---------------------------------------------------------------------------


def test_rows_follow_a_guidance_line_on_its_grid():
    # An AB line at 37° through a point that is not on any "natural" grid of the boundary.
    h = math.radians(90.0 - 37.0)
    a = (31.3, 20.0)
    b = (a[0] + 40 * math.cos(h), a[1] + 40 * math.sin(h))
    guidance = Row(FRAME.point_to_wgs84(*a), FRAME.point_to_wgs84(*b), Where("t.geojson"))
    xy = [(0, 0), (80, 0), (80, 70), (0, 70)]
    derived, field, plan = _derive(xy, bearing=None, rows=[guidance])
    d = derived.derived
    assert d is not None and d.direction_from == "guidance line" and d.guidance == guidance
    # (within the meridian convergence between the test's frame and the field's, 0.5 mdeg)
    assert d.row_bearing_deg == pytest.approx(37.0, abs=2e-3)
    for p in plan.passes:  # every pass a whole number of working widths off the line
        s, e = _local(field, [p.start, p.end])
        dist = abs((s[0] - a[0]) * -math.sin(h) + (s[1] - a[1]) * math.cos(h))
        assert dist / 1.5 == pytest.approx(round(dist / 1.5), abs=1e-4)
        assert math.degrees(math.atan2(e[0] - s[0], e[1] - s[1])) % 180 == pytest.approx(
            37.0, abs=2e-3
        )


# --- messages ---------------------------------------------------------------------------------


def _message(xy, width=12.0, bearing=None, **settings) -> str:
    with pytest.raises(FieldError) as err:
        _derive(xy, width, bearing, **settings)
    return str(err.value)


def test_what_cannot_become_a_field_says_why():
    rect = [(0, 0), (24, 0), (24, 60), (0, 60)]
    assert _message(rect, 6.0) == (
        "t.geojson: feature 1: a headland of 6 m is too shallow for the robot's turns: they "
        f"reach {ROOM.depth_m:.1f} m past the main field (tracking error included): give a "
        "headland width of 10 m or more"
    )
    assert _message(rect, 30.0) == (
        "t.geojson: feature 1: a headland of 30 m leaves no main field: the field is 60.0 m "
        "long along the rows and 24.0 m across them"
    )
    assert _message([(0, 0), (4, 0), (4, 60), (0, 60)], 12.0, 0.0) == (
        "t.geojson: feature 1: the main field is too narrow for a pass of 1.5 m working width "
        f"{ROOM.side_m:.2f} m clear of both sides"
    )
    assert _message(rect, -2.0) == (
        "t.geojson: feature 1: the headland width must be a positive number of metres, not -2.0"
    )
    assert _message(rect, 1000.0) == (
        "t.geojson: feature 1: the headland width is 1000 m: at most 100 m is accepted"
    )


def test_a_room_can_be_given_for_another_robot():
    defn = _boundary([(0, 0), (24, 0), (24, 60), (0, 60)])
    wide = derive_field(defn, DeriveOptions(12.0, 0.0, lambda w: TurnRoom(4.0, 11.0)))
    plan = plan_passes(build_field(wide))
    assert len(plan.passes) == math.floor((24 - 8.0) / 1.5 + 1e-9) + 1


# --- files ------------------------------------------------------------------------------------


def _geojson_parcel(xy) -> bytes:
    """A parcel as a public register exports it: a Feature with the register's attributes."""
    coords = [[round(p.lon, 8), round(p.lat, 8)] for p in _ring(xy).points]
    doc = {
        "type": "FeatureCollection",
        "name": "brpgewaspercelen",
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}},
        "features": [
            {
                "type": "Feature",
                "properties": {
                    "category": "Bouwland",
                    "gewas": "Bieten, suiker-",
                    "gewascode": 256,
                },
                "geometry": {"type": "MultiPolygon", "coordinates": [[[*coords, coords[0]]]]},
            }
        ],
    }
    return json.dumps(doc).encode()


def test_a_register_parcel_and_a_google_earth_polygon_become_fields():
    xy = [(0, 0), (24, 0), (24, 60), (0, 60)]
    opts = DeriveOptions(12.0, 0.0, turn_room)
    a = parse_file(_geojson_parcel(xy), "perceel.geojson", "geojson", derive=opts)
    ge = " ".join(f"{p.lon:.8f},{p.lat:.8f},0" for p in (*_ring(xy).points, _ring(xy).points[0]))
    b = parse_file(google_earth(_placemark("Achterkamp", ge)), "a.kml", "kml", derive=opts)
    for defn in (a, b):
        assert len(plan_passes(build_field(defn)).passes) == 14


def test_a_derived_field_is_written_and_read_back_in_every_format():
    derived, field, plan = _derive([(0, 0), (30, 0), (26, 70), (3, 75)], bearing=0.0)
    again = parse_geojson(to_geojson(derived), "d.geojson")
    assert again.derived is not None
    assert again.derived.layout == "end headlands"
    assert again.derived.headland_width_m == 12.0
    assert len(again.derived.outline.points) == 4
    for text, fmt in ((to_kml(derived), "kml"), (to_isoxml(derived), "isoxml")):
        back = build_field(parse_file(text.encode(), f"d.{fmt}", fmt))
        assert len(plan_passes(back).passes) == len(plan.passes)
        assert back.main.area == pytest.approx(field.main.area, rel=1e-6)


def test_a_file_with_headlands_of_its_own_is_not_derived_again():
    derived, _, _ = _derive([(0, 0), (24, 0), (24, 60), (0, 60)], bearing=0.0)
    with pytest.raises(FieldError) as err:
        parse_file(to_geojson(derived).encode(), "d.geojson", "geojson", derive=DeriveOptions(12))
    assert str(err.value) == (
        "d.geojson: 1 polygon, 2 headlands, 2 rows: the file has headlands of its own; leave "
        "out --headland-width M to use them, or remove them from the file to derive new ones"
    )


def test_a_dent_in_a_side_is_worked_round_in_cells():
    # 120 m × 300 m, an 8 m deep, 20 m long dent in the east side (as a ditch bay would make).
    xy = [(0, 0), (120, 0), (120, 140), (112, 145), (112, 155), (120, 160), (120, 300), (0, 300)]
    derived, _, plan = _derive(xy, bearing=0.0)
    assert derived.derived is not None and derived.derived.layout == "headland ring"
    # The lines beside the dent (shrunk by the 12 m headland: x from 100 to 108) are split
    # round its headland: one cell south of it, one north, and the rest of the field.
    assert len(plan.cells) == 3
    lines = {round(p.offset_m, 3) for p in plan.passes}
    assert len(lines) == math.floor((120 - 24 - 1.5) / 1.5 + 1e-6) + 1 == 64
    sizes = sorted(sum(p.cell == c for p in plan.passes) for c in plan.cells)
    assert sizes == [5, 5, 59]  # five lines beside the dent, each in two pieces
    split = [p for p in plan.passes if sum(q.cell == p.cell for q in plan.passes) == 5]
    assert all(p.length_m < (300 - 24) / 2 + 10 for p in split)
    # The dent's strip is left out; all the rest is worked.
    assert sum(p.length_m for p in plan.passes) == pytest.approx(
        64 * (300 - 24) - 5 * (20 + 2 * 8 / 5 * 5 + 24), rel=0.03
    )


def test_a_field_concave_across_the_rows_is_worked_in_cells_too():
    u_shape = [(0, 0), (100, 0), (100, 80), (64, 80), (64, 36), (36, 36), (36, 80), (0, 80)]
    _, _, along = _derive(u_shape, bearing=0.0)  # rows along the arms: one cell
    assert not along.in_cells
    assert len(along.passes) == math.floor((100 - 24 - 1.5) / 1.5 + 1e-9) + 1
    _, _, across = _derive(u_shape, bearing=90.0)
    assert len(across.cells) == 3


def test_an_isoxml_boundary_and_ab_line_from_a_terminal_become_a_field():
    # A 40 m × 100 m field near Dronten as a task controller exports it: the partfield boundary
    # (PLN A=1) and a v4 AB line 7 m from the west side with its working width (LSG C, mm).
    task = b"""<?xml version="1.0" encoding="UTF-8"?>
<ISO11783_TaskData VersionMajor="4" VersionMinor="2" ManagementSoftwareManufacturer="Terminal"
 ManagementSoftwareVersion="5.1" DataTransferOrigin="2">
 <PFD A="PFD1" C="Achterkamp" D="4000">
  <PLN A="1" B="Grenze" C="4000"><LSG A="1">
   <PNT A="2" C="52.52000" D="5.70000"/><PNT A="2" C="52.52000" D="5.70058"/>
   <PNT A="2" C="52.52090" D="5.70058"/><PNT A="2" C="52.52090" D="5.70000"/>
  </LSG></PLN>
  <GGP A="GGP1" B="Spuren"><GPN A="GPN1" B="AB Nord" C="1"><LSG A="5" C="1500">
   <PNT A="6" C="52.52010" D="5.70010"/><PNT A="7" C="52.52080" D="5.70010"/>
  </LSG></GPN></GGP>
 </PFD>
</ISO11783_TaskData>
"""
    with pytest.raises(FieldError) as err:
        parse_file(task, "TASKDATA.XML", "isoxml")
    assert str(err.value) == (
        "TASKDATA.XML: 1 boundary, no headlands, 1 row: give --headland-width M to derive them"
    )
    defn = parse_file(task, "TASKDATA.XML", "isoxml", derive=DeriveOptions(12.0, None, turn_room))
    d = defn.derived
    assert d is not None and d.direction_from == "guidance line" and d.layout == "end headlands"
    field = build_field(defn)
    plan = plan_passes(field)
    ab = d.guidance
    assert ab is not None
    line = LineString([field.frame.point_to_local(ab.start), field.frame.point_to_local(ab.end)])
    for p in plan.passes:  # on the AB line's grid: whole working widths off it
        off = line.distance(Point(p.start)) / 1.5
        assert off == pytest.approx(round(off), abs=1e-3)
    assert defn.settings.working_width_m == 1.5


def test_a_curved_field_concave_across_its_passes_is_refused_with_the_way_forward():
    u_shape = [(0, 0), (100, 0), (100, 80), (64, 80), (64, 36), (36, 36), (36, 80), (0, 80)]
    bend = [(float(x), 20 + 0.002 * (x - 50) ** 2) for x in range(0, 101, 10)]
    geo = [FRAME.point_to_wgs84(x, y) for x, y in bend]
    curve = Row(geo[0], geo[-1], Where("t.geojson"), tuple(geo[1:-1]))
    with pytest.raises(FieldError) as err:
        _derive(u_shape, rows=[curve])
    assert str(err.value).endswith(
        "would cross the main field twice: the boundary is concave across the curved rows, and "
        "working a field of curved passes in parts (cells) is not supported yet; give "
        "--row-bearing (straight rows are worked in cells), or split the field in your farm "
        "software"
    )
