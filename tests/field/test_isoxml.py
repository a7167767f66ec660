"""ISO 11783-10 TASKDATA.XML field files: round trips, a farm software export, and the errors."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import rowpilot
from rowpilot.field import textdir
from rowpilot.field.errors import FieldError
from rowpilot.field.io import load_field, save_field
from rowpilot.field.isoxml import parse_isoxml, to_isoxml
from rowpilot.field.model import FieldDefinition, FieldSettings
from rowpilot.field.synthetic import FieldLayout, layout_geopoints, make_field
from rowpilot.field.validate import build_field
from rowpilot.geometry import GeoPoint

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
TOL_DEG = 1e-9
# PNT C/D carry 9 decimals (the ISOXML convention, 0.1 mm), so the numbers derived from the
# vertices can move by a few 1e-5 m; the main field area stays within 1e-3 m² for these layouts.
TOL_HEADLAND_AREA_M2 = 5e-3
TOL_WIDTH_M = 5e-4
TOL_HEADING_RAD = 1e-5

LAYOUTS = {
    "default": FieldLayout(),
    "south-skewed": FieldLayout(
        lat_deg=-33.9, lon_deg=18.4, bearing_deg=123.0, skew1_deg=10, skew2_deg=-7
    ),
}


def _close(a: GeoPoint, b: GeoPoint) -> bool:
    return abs(a.lat - b.lat) <= TOL_DEG and abs(a.lon - b.lon) <= TOL_DEG


def _assert_same_geometry(a: FieldDefinition, b: FieldDefinition) -> None:
    for ra, rb in zip((a.boundary, *a.headlands), (b.boundary, *b.headlands), strict=True):
        assert len(ra.points) == len(rb.points)
        assert all(_close(p, q) for p, q in zip(ra.points, rb.points, strict=True))
    assert len(a.rows) == len(b.rows)
    for ra, rb in zip(a.rows, b.rows, strict=True):
        assert _close(ra.start, rb.start)
        assert _close(ra.end, rb.end)


def _assert_same_field(a: FieldDefinition, b: FieldDefinition) -> None:
    fa, fb = build_field(a), build_field(b)
    assert fa.main.area == pytest.approx(fb.main.area, abs=1e-3)
    for ha, hb in zip(fa.headlands, fb.headlands, strict=True):
        assert ha.area == pytest.approx(hb.area, abs=TOL_HEADLAND_AREA_M2)
    assert fa.working_width_m == pytest.approx(fb.working_width_m, abs=TOL_WIDTH_M)
    assert fa.row_heading_rad == pytest.approx(fb.row_heading_rad, abs=TOL_HEADING_RAD)
    assert fa.first_turn == fb.first_turn


@pytest.mark.parametrize("layout", LAYOUTS.values(), ids=LAYOUTS.keys())
def test_round_trip_keeps_geometry_and_settings(layout: FieldLayout) -> None:
    original = make_field(layout, "Achterveld 3")
    parsed = parse_isoxml(to_isoxml(original).encode("utf-8"), "TASKDATA.XML")
    assert parsed.name == "Achterveld 3"
    _assert_same_geometry(original, parsed)
    assert parsed.settings == original.settings
    _assert_same_field(original, parsed)


def test_round_trip_keeps_every_setting() -> None:
    original = make_field(
        LAYOUTS["south-skewed"],
        "Stellenbosch",
        working_width_m=1.2345,
        first_turn="left",
        row_spacing_m=0.45,
        speed_mps=0.35,
    )
    parsed = parse_isoxml(to_isoxml(original).encode("utf-8"), "TASKDATA.XML")
    assert parsed.settings == original.settings
    _assert_same_field(original, parsed)


def test_document_header_and_structure() -> None:
    text = to_isoxml(make_field(FieldLayout(), working_width_m=1.5))
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>\n<ISO11783_TaskData ')
    for attr in (
        'VersionMajor="4"',
        'VersionMinor="3"',
        'ManagementSoftwareManufacturer="Rowpilot"',
        f'ManagementSoftwareVersion="{rowpilot.__version__}"',
        'DataTransferOrigin="1"',
    ):
        assert attr in text
    assert re.search(r'<PFD A="PFD1" C="synthetic" D="40[45]"', text)  # 9 m x 45 m
    assert text.count('<PLN A="9"') == 1
    assert text.count('<PLN A="10"') == 2
    assert '<GGP A="GGP1"' in text
    assert '<GPN A="GPN2" B="row 2" C="1">' in text
    assert text.count('<LSG A="5" C="1500">') == 2
    assert text.count('<PNT A="6"') == text.count('<PNT A="7"') == 2


def test_working_width_read_from_the_guidance_line_without_the_comment() -> None:
    text = to_isoxml(make_field(FieldLayout(), working_width_m=1.5, speed_mps=0.5))
    text = re.sub(r"<!--.*?-->", "", text)
    parsed = parse_isoxml(text.encode("utf-8"), "TASKDATA.XML")
    assert parsed.settings == FieldSettings(working_width_m=1.5)


def _pnts(points: list[GeoPoint], kind: int = 2) -> str:
    return "".join(f'<PNT A="{kind}" C="{p.lat:.9f}" D="{p.lon:.9f}"/>' for p in points)


def farm_taskdata(layout: FieldLayout | None = None, *, obstacle: bool = False) -> str:
    """A TASKDATA.XML as a farm management system exports it: customer, farm, a partfield with a
    boundary (no mainfield), two headland polygons, an AB guidance line and perhaps an obstacle."""
    g = layout_geopoints(layout or FieldLayout())

    def ring(*labels: str) -> str:
        return _pnts([g[k] for k in (*labels, labels[0])])

    pole = f'<PLN A="6" B="Pole"><LSG A="1">{ring("A", "B", "C")}</LSG></PLN>' if obstacle else ""

    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ISO11783_TaskData VersionMajor="4" VersionMinor="2" ManagementSoftwareManufacturer="FarmCo"
  ManagementSoftwareVersion="12.1" DataTransferOrigin="1" TaskControllerManufacturer="">
  <CTR A="CTR1" B="Van den Berg"/>
  <FRM A="FRM1" B="Hoeve Zuid" I="CTR1"/>
  <PFD A="PFD7" C="Bieten Noord" D="405" E="CTR1" F="FRM1">
    <PLN A="1" B="Boundary" C="729">
      <LSG A="1">{ring("P1", "P2", "P8", "P7")}</LSG>
    </PLN>
    <PLN A="10" B="Headland west"><LSG A="1">{ring("P1", "P2", "P4", "P3")}</LSG></PLN>
    <PLN A="10" B="Headland east"><LSG A="1">{ring("P5", "P6", "P8", "P7")}</LSG></PLN>
    {pole}
    <GGP A="GGP1" B="AB lines">
      <GPN A="GPN1" B="AB 1" C="1" G="17.0">
        <LSG A="5" C="1500">
          <PNT A="6" C="{g["A"].lat:.9f}" D="{g["A"].lon:.9f}"/>
          <PNT A="7" C="{g["B"].lat:.9f}" D="{g["B"].lon:.9f}"/>
        </LSG>
      </GPN>
    </GGP>
  </PFD>
</ISO11783_TaskData>
"""


def test_farm_software_export_parses() -> None:
    parsed = parse_isoxml(farm_taskdata().encode("utf-8"), "TASKDATA.XML")
    assert parsed.name == "Bieten Noord"
    assert len(parsed.headlands) == 2
    assert len(parsed.rows) == 1
    assert parsed.settings.working_width_m == 1.5
    # The boundary PLN (A=1) is the main field here: the whole field, headlands included.
    assert len(parsed.boundary.points) == 4


def test_farm_software_export_with_a_mainfield_builds() -> None:
    g = layout_geopoints(FieldLayout())
    main = _pnts([g[k] for k in ("P3", "P4", "P6", "P5")])
    text = farm_taskdata().replace(
        "<GGP", f'<PLN A="9" B="Mainfield"><LSG A="1">{main}</LSG></PLN>\n    <GGP'
    )
    parsed = parse_isoxml(text.encode("utf-8"), "TASKDATA.XML")
    field = build_field(parsed)
    assert field.main.area == pytest.approx(9.0 * 45.0, rel=1e-3)
    assert field.working_width_m == 1.5
    assert [len(h.exterior.coords) for h in field.headlands] == [5, 5]


def test_tram_lines_are_rows() -> None:
    g = layout_geopoints(FieldLayout())
    mid = GeoPoint(0.5 * (g["C"].lat + g["D"].lat), 0.5 * (g["C"].lon + g["D"].lon))
    tram = f'<LSG A="3" B="tramline 1">{_pnts([g["C"], mid, g["D"]])}</LSG>'
    text = to_isoxml(make_field(FieldLayout()))
    text = re.sub(r"<GGP .*</GGP>", "", text, flags=re.S)
    text = text.replace("</PFD>", f"{tram}</PFD>")
    parsed = parse_isoxml(text.encode("utf-8"), "TASKDATA.XML")
    assert len(parsed.rows) == 1
    assert _close(parsed.rows[0].start, g["C"])
    assert _close(parsed.rows[0].end, g["D"])


def test_first_partfield_with_a_mainfield_is_taken() -> None:
    other = '<PFD A="PFD1" C="Weiland" D="0"><PLN A="6"><LSG A="1"/></PLN></PFD>'
    text = to_isoxml(make_field(FieldLayout(), "Akker")).replace('A="PFD1"', 'A="PFD2"')
    text = text.replace("<PFD ", f"{other}\n <PFD ", 1)
    third = '<PFD A="PFD3" C="Later"><PLN A="9"><LSG A="2"/></PLN></PFD>'
    text = text.replace("</ISO11783_TaskData>", f"{third}</ISO11783_TaskData>")
    assert parse_isoxml(text.encode("utf-8"), "TASKDATA.XML").name == "Akker"


def test_example_field_round_trip() -> None:
    original = textdir.read_folder(EXAMPLE)
    parsed = parse_isoxml(to_isoxml(original).encode("utf-8"), "example")
    assert parsed.name == original.name
    assert parsed.settings == original.settings
    _assert_same_geometry(original, parsed)
    fa, fb = build_field(original), build_field(parsed)
    assert fb.main.area == pytest.approx(fa.main.area, abs=1e-2)  # 9 decimals: ~0.1 mm
    assert fb.working_width_m == pytest.approx(fa.working_width_m, abs=1e-3)


def test_save_and_load_through_io(tmp_path: Path) -> None:
    original = make_field(LAYOUTS["south-skewed"], "Kaap", working_width_m=1.5)
    dst = tmp_path / "TASKDATA.XML"
    saved = save_field(original, dst)
    loaded = load_field(dst)
    assert loaded.name == "Kaap"
    assert loaded.working_width_m == 1.5
    assert loaded.main.area == pytest.approx(saved.main.area, abs=1e-3)


# --- errors: one line naming the file and the place, and what is wrong -----------------------


def _error(text: str, display: str = "TASKDATA.XML") -> str:
    with pytest.raises(FieldError) as info:
        parse_isoxml(text.encode("utf-8"), display)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(display)
    return message


def _valid_text() -> str:
    return to_isoxml(make_field(FieldLayout()))


def test_malformed_xml_names_the_line() -> None:
    text = '<ISO11783_TaskData>\n<PFD A="PFD1">\n<PLN A="9">\n</PFD>\n</ISO11783_TaskData>\n'
    message = _error(text)
    assert message.startswith("TASKDATA.XML:4:")
    assert "malformed XML" in message
    assert "mismatched tag" in message


def test_entity_bomb_is_refused() -> None:
    text = '<!DOCTYPE x [<!ENTITY a "aaaa">]>\n<ISO11783_TaskData>&a;</ISO11783_TaskData>'
    assert "entities" in _error(text)


def test_not_task_data() -> None:
    assert "not ISO 11783-10 task data" in _error("<kml/>")


def test_bad_number() -> None:
    text = _valid_text().replace('C="51.987500000"', 'C="51,9875"', 1)
    message = _error(text)
    assert "PFD PFD1 PLN 1 (mainfield) PNT 1" in message
    assert "PNT C (north) '51,9875' is not a number" in message


def test_missing_coordinate() -> None:
    text = _valid_text().replace('D="5.661000000"', "", 1)
    message = _error(text)
    assert "PFD PFD1 PLN 1 (mainfield) PNT 1" in message
    assert "PNT has no D (east) attribute" in message


def test_latitude_out_of_range() -> None:
    text = _valid_text().replace('C="51.987500000"', 'C="95.5"', 1)
    message = _error(text)
    assert "PFD PFD1 PLN 1 (mainfield) PNT 1" in message
    assert "latitude 95.5 is out of range" in message


def test_missing_field() -> None:
    text = _valid_text().replace('<PLN A="9"', '<PLN A="8"')
    message = _error(text)
    assert message.startswith("TASKDATA.XML: no partfield has a main field polygon")
    assert "PLN A=9" in message


def test_no_partfield() -> None:
    text = '<ISO11783_TaskData VersionMajor="4"><CTR A="CTR1" B="x"/></ISO11783_TaskData>'
    assert _error(text) == "TASKDATA.XML: no partfield (PFD) in the task data"


def test_external_partfields() -> None:
    text = '<ISO11783_TaskData><XFR A="PFD00001" B="1"/></ISO11783_TaskData>'
    assert "external files (XFR)" in _error(text)


def test_a_hole_in_the_boundary_is_a_no_go_zone_and_in_a_headland_refused() -> None:
    hole = (
        '</LSG><LSG A="2"><PNT A="2" C="51.98752" D="5.66105"/>'
        '<PNT A="2" C="51.98753" D="5.66106"/><PNT A="2" C="51.98752" D="5.66107"/></LSG>'
    )
    text = _valid_text().replace("</LSG>", hole, 1)
    parsed = parse_isoxml(text.encode(), "TASKDATA.XML")
    assert len(parsed.no_go) == 1 and len(parsed.no_go[0].points) == 3
    assert parsed.no_go[0].points[0] == GeoPoint(51.98752, 5.66105)
    assert str(parsed.no_go[0].where) == "TASKDATA.XML: PFD PFD1 PLN 1 (mainfield) LSG 2 (hole)"
    in_headland = _valid_text()
    k = in_headland.index('<PLN A="10"')
    in_headland = in_headland[:k] + in_headland[k:].replace("</LSG>", hole, 1)
    message = _error(in_headland)
    assert "PFD PFD1 PLN 2 (headland)" in message
    assert message.endswith("polygon holes are supported in the field boundary only (LSG A=2)")


def test_headland_without_exterior() -> None:
    text = _valid_text()
    second_pln = text.index('<PLN A="10"')
    text = text[:second_pln] + text[second_pln:].replace('<LSG A="1">', '<LSG A="4">', 1)
    message = _error(text)
    assert "PFD PFD1 PLN 2 (headland)" in message
    assert "no exterior line string (LSG A=1)" in message


def test_row_with_three_positions() -> None:
    text = _valid_text().replace('<PNT A="6"', '<PNT A="2"')
    text = text.replace('<PNT A="7"', '<PNT A="2" C="51.9876" D="5.6611"/><PNT A="2"', 1)
    message = _error(text)
    assert "PFD PFD1 GGP GGP1 GPN GPN1" in message
    assert "an AB row is its A and B point, found 3 points" in message


def test_bad_polygon_type() -> None:
    text = _valid_text().replace('<PLN A="10"', '<PLN A="ten"', 1)
    message = _error(text)
    assert "PFD PFD1 PLN 2" in message
    assert "PLN A='ten' is not an integer" in message


def test_bad_settings_comment() -> None:
    text = _valid_text().replace("speed_mps=0.3", "speed_mps=fast")
    message = _error(text)
    assert "PFD PFD1" in message
    assert "speed_mps must be a number, not 'fast'" in message
