"""ISOXML guidance lines as farm software writes them: v3 and v4 AB lines and AB curves read,
A+ lines, pivots and spirals refused by name, all of them in one message; no-go polygons (an
obstacle, water, a building) read as the field's no-go zones."""

from __future__ import annotations

import pytest

from rowpilot.field.errors import FieldError
from rowpilot.field.isoxml import parse_isoxml
from rowpilot.field.validate import build_field
from rowpilot.geometry import GeoPoint

TOL_DEG = 1e-9

# A 40 m x 100 m field near Dronten, written by hand: boundary, main field, two headland strips at
# the south and north ends, rows running north. 1e-5 deg latitude ~ 1.11 m, longitude ~ 0.69 m here.
FIELD = """<PLN A="1" B="Perceelgrens" C="4000"><LSG A="1">
   <PNT A="2" C="52.52000" D="5.70000"/><PNT A="2" C="52.52000" D="5.70058"/>
   <PNT A="2" C="52.52090" D="5.70058"/><PNT A="2" C="52.52090" D="5.70000"/>
  </LSG></PLN>
  <PLN A="9" B="Hoofdveld"><LSG A="1">
   <PNT A="2" C="52.52009" D="5.70000"/><PNT A="2" C="52.52009" D="5.70058"/>
   <PNT A="2" C="52.52081" D="5.70058"/><PNT A="2" C="52.52081" D="5.70000"/>
  </LSG></PLN>
  <PLN A="10" B="Kopakker zuid"><LSG A="1">
   <PNT A="2" C="52.52000" D="5.70000"/><PNT A="2" C="52.52000" D="5.70058"/>
   <PNT A="2" C="52.52009" D="5.70058"/><PNT A="2" C="52.52009" D="5.70000"/>
  </LSG></PLN>
  <PLN A="10" B="Kopakker noord"><LSG A="1">
   <PNT A="2" C="52.52081" D="5.70000"/><PNT A="2" C="52.52081" D="5.70058"/>
   <PNT A="2" C="52.52090" D="5.70058"/><PNT A="2" C="52.52090" D="5.70000"/>
  </LSG></PLN>"""


def v3_geobird(guidance: str) -> bytes:
    """A v3 task file as geo-bird 3.3 and MyEasyFarm write one: LSG A=5 directly in the PFD."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ISO11783_TaskData VersionMajor="3" VersionMinor="3" ManagementSoftwareManufacturer="geo-bird"
 ManagementSoftwareVersion="3.3" DataTransferOrigin="1">
 <CTR A="CTR1" B="Akkerbouw De Vries"/>
 <FRM A="FRM1" B="Dronten" I="CTR1"/>
 <PFD A="PFD1" C="Beet" D="4000" E="CTR1" F="FRM1">
  {FIELD}
  {guidance}
 </PFD>
</ISO11783_TaskData>
""".encode()


def v4_task(gpns: str, extra: str = "") -> bytes:
    """A v4 task file with a guidance group of the given patterns."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ISO11783_TaskData VersionMajor="4" VersionMinor="2" ManagementSoftwareManufacturer="FarmCo"
 ManagementSoftwareVersion="7.0" DataTransferOrigin="1">
 <PFD A="PFD1" C="Beet" D="4000">
  {FIELD}
  {extra}
  <GGP A="GGP1" B="Sporen">{gpns}</GGP>
 </PFD>
</ISO11783_TaskData>
""".encode()


AB_V4 = """<GPN A="GPN1" B="AB noord" C="1"><LSG A="5" C="1500">
   <PNT A="6" C="52.52009" D="5.70010"/><PNT A="7" C="52.52081" D="5.70010"/>
  </LSG></GPN>"""
A_PLUS = """<GPN A="GPN2" B="A+ north" C="2" G="0.0"><LSG A="5" C="1500">
   <PNT A="6" C="52.52009" D="5.70020"/>
  </LSG></GPN>"""
CURVE = """<GPN A="GPN3" B="Slinger" C="3"><LSG A="5" C="1500">
   <PNT A="6" C="52.52009" D="5.70010"/><PNT A="9" C="52.52030" D="5.70020"/>
   <PNT A="9" C="52.52060" D="5.70015"/><PNT A="7" C="52.52081" D="5.70010"/>
  </LSG></GPN>"""
OBSTACLE = """<PLN A="6" B="Mast" E="PLN9"><LSG A="1">
   <PNT A="2" C="52.52040" D="5.70030"/><PNT A="2" C="52.52041" D="5.70030"/>
   <PNT A="2" C="52.52041" D="5.70032"/>
  </LSG></PLN>"""


def _close(lat: float, lon: float, point: GeoPoint) -> bool:
    return abs(point.lat - lat) <= TOL_DEG and abs(point.lon - lon) <= TOL_DEG


def _error(data: bytes) -> str:
    with pytest.raises(FieldError) as info:
        parse_isoxml(data, "TASKDATA.XML")
    return str(info.value)


def test_v4_ab_line_is_a_row() -> None:
    parsed = parse_isoxml(v4_task(AB_V4), "TASKDATA.XML")
    assert len(parsed.rows) == 1
    assert _close(52.52009, 5.70010, parsed.rows[0].start)
    assert _close(52.52081, 5.70010, parsed.rows[0].end)
    assert parsed.settings.working_width_m == 1.5


def test_v3_geobird_ab_line_with_a_and_b_points_is_a_row() -> None:
    # geo-bird writes B before A; the row still runs A to B.
    guidance = """<LSG A="5" B="AB 1" C="3000">
   <PNT A="7" C="52.52081" D="5.70010"/><PNT A="6" C="52.52009" D="5.70010"/></LSG>"""
    parsed = parse_isoxml(v3_geobird(guidance), "TASKDATA.XML")
    assert parsed.name == "Beet"
    assert len(parsed.rows) == 1
    assert _close(52.52009, 5.70010, parsed.rows[0].start)
    assert _close(52.52081, 5.70010, parsed.rows[0].end)
    assert parsed.settings.working_width_m == 3.0
    field = build_field(parsed)
    assert field.working_width_m == 3.0
    assert field.main.area == pytest.approx(40 * 80, rel=0.02)


def test_v3_ab_line_of_plain_points_runs_first_to_last() -> None:
    guidance = """<LSG A="5" C="1500"><PNT A="2" C="52.52009" D="5.70010"/>
   <PNT A="2" C="52.52045" D="5.70010"/><PNT A="2" C="52.52081" D="5.70010"/></LSG>"""
    parsed = parse_isoxml(v3_geobird(guidance), "TASKDATA.XML")
    assert len(parsed.rows) == 1
    assert _close(52.52009, 5.70010, parsed.rows[0].start)
    assert _close(52.52081, 5.70010, parsed.rows[0].end)


def test_v3_guidance_line_that_bends_is_an_ab_curve() -> None:
    # The middle point lies ~7 m east of the line from the first to the last point.
    guidance = """<LSG A="5" B="Slinger" C="1500"><PNT A="2" C="52.52009" D="5.70010"/>
   <PNT A="2" C="52.52045" D="5.70020"/><PNT A="2" C="52.52081" D="5.70010"/></LSG>"""
    (row,) = parse_isoxml(v3_geobird(guidance), "TASKDATA.XML").rows
    assert _close(52.52009, 5.70010, row.start) and _close(52.52081, 5.70010, row.end)
    assert len(row.via) == 1 and _close(52.52045, 5.70020, row.via[0])


def test_a_plus_line_is_refused_by_name() -> None:
    assert _error(v4_task(A_PLUS)) == (
        "TASKDATA.XML: PFD1 (Beet) / GPN2 (A+ north): an A+ guidance line (a point and a "
        "heading) is not supported yet: give it as an AB line (two points)"
    )


def test_a_plus_line_does_not_mask_an_ab_line_error() -> None:
    # An AB line with three points is an error of its own, named before the refusal.
    broken = AB_V4.replace('<PNT A="7"', '<PNT A="2" C="52.52040" D="5.70010"/><PNT A="7"')
    broken = broken.replace('A="6"', 'A="2"').replace('A="7"', 'A="2"')
    assert _error(v4_task(A_PLUS + broken)) == (
        "TASKDATA.XML: PFD PFD1 GGP GGP1 GPN GPN1: an AB row is its A and B point, found 3 points"
    )


def test_ab_curve_is_a_curved_row_from_a_to_b() -> None:
    parsed = parse_isoxml(v4_task(CURVE), "TASKDATA.XML")
    (row,) = parsed.rows
    assert _close(52.52009, 5.70010, row.start) and _close(52.52081, 5.70010, row.end)
    assert [(p.lat, p.lon) for p in row.via] == [(52.52030, 5.70020), (52.52060, 5.70015)]
    field = build_field(parsed)
    assert field.rows[0].curved and field.working_width_m == 1.5
    # Written B first, the curve still runs from A to B.
    flipped = CURVE.replace('A="6"', 'A="x"').replace('A="7"', 'A="6"').replace('A="x"', 'A="7"')
    (back,) = parse_isoxml(v4_task(flipped), "TASKDATA.XML").rows
    assert back.start == row.end and back.end == row.start and back.via == row.via[::-1]


@pytest.mark.parametrize(
    ("kind", "what"),
    [
        ("4", "a pivot guidance pattern (circles) is not supported yet"),
        ("5", "a spiral guidance pattern is not supported yet"),
    ],
)
def test_pivot_and_spiral_are_refused_by_name(kind: str, what: str) -> None:
    gpn = f'<GPN A="GPN4" C="{kind}"><LSG A="5"><PNT A="8" C="52.5204" D="5.7003"/></LSG></GPN>'
    assert _error(v4_task(AB_V4 + gpn)) == (
        f"TASKDATA.XML: PFD1 (Beet) / GPN4: {what}: give it as an AB line (two points)"
    )


def test_unknown_pattern_type_is_named() -> None:
    gpn = '<GPN A="GPN5" B="X" C="9"/>'
    assert _error(v4_task(gpn)) == (
        "TASKDATA.XML: PFD1 (Beet) / GPN5 (X): guidance pattern type GPN C=9 is not one of "
        "1 AB, 2 A+, 3 curve, 4 pivot, 5 spiral"
    )


def test_obstacle_polygon_is_a_no_go_zone() -> None:
    parsed = parse_isoxml(v4_task(AB_V4, extra=OBSTACLE), "TASKDATA.XML")
    (zone,) = parsed.no_go
    assert [(p.lat, p.lon) for p in zone.points] == [
        (52.52040, 5.70030),
        (52.52041, 5.70030),
        (52.52041, 5.70032),
    ]
    assert str(zone.where) == "TASKDATA.XML: PFD PFD1 PLN 5 (obstacle Mast)"
    assert len(build_field(parsed).no_go) == 1


@pytest.mark.parametrize(("kind", "what"), [("3", "water surface"), ("4", "building")])
def test_water_and_buildings_are_no_go_zones(kind: str, what: str) -> None:
    pln = OBSTACLE.replace('<PLN A="6" B="Mast" E="PLN9">', f'<PLN A="{kind}">')
    (zone,) = parse_isoxml(v4_task(AB_V4, extra=pln), "TASKDATA.XML").no_go
    assert str(zone.where) == f"TASKDATA.XML: PFD PFD1 PLN 5 ({what})"
    assert _close(52.52041, 5.70032, zone.points[2])


def test_every_unsupported_part_is_named_in_one_message() -> None:
    # The AB curve among them is read, not refused, and so is the obstacle.
    pivot = '<GPN A="GPN4" C="4"><LSG A="5"><PNT A="8" C="52.5204" D="5.7003"/></LSG></GPN>'
    assert _error(v4_task(A_PLUS + CURVE + pivot, extra=OBSTACLE)) == (
        "TASKDATA.XML: PFD1 (Beet) / GPN2 (A+ north): an A+ guidance line (a point and a "
        "heading) is not supported yet: give it as an AB line (two points); PFD1 (Beet) / "
        "GPN4: a pivot guidance pattern (circles) is not supported yet: give it as an AB line "
        "(two points)"
    )


def test_polygons_the_reader_does_not_use_are_ignored() -> None:
    zone = OBSTACLE.replace('<PLN A="6" B="Mast" E="PLN9">', '<PLN A="2" B="Zone">')
    assert len(parse_isoxml(v4_task(AB_V4, extra=zone), "TASKDATA.XML").rows) == 1
