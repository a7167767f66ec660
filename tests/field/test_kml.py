"""KML field files: round trips, a Google Earth style document, and one test per error."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowpilot.field import textdir
from rowpilot.field.errors import FieldError
from rowpilot.field.io import load_field, save_field
from rowpilot.field.kml import parse_kml, to_kml
from rowpilot.field.model import FieldDefinition
from rowpilot.field.synthetic import FieldLayout, layout_geopoints, make_field
from rowpilot.field.validate import build_field
from rowpilot.geometry import GeoPoint

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
TOL_DEG = 1e-9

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
        assert ha.area == pytest.approx(hb.area, abs=1e-3)
    assert fa.working_width_m == pytest.approx(fb.working_width_m, abs=1e-4)
    assert fa.row_heading_rad == pytest.approx(fb.row_heading_rad, abs=1e-6)
    assert fa.first_turn == fb.first_turn


@pytest.mark.parametrize("layout", LAYOUTS.values(), ids=LAYOUTS.keys())
def test_round_trip_keeps_geometry_and_settings(layout: FieldLayout) -> None:
    original = make_field(layout, "Achterveld 3")
    parsed = parse_kml(to_kml(original).encode("utf-8"), "f.kml")
    assert parsed.name == "Achterveld 3"
    _assert_same_geometry(original, parsed)
    assert parsed.settings == original.settings
    _assert_same_field(original, parsed)


def test_round_trip_keeps_every_setting() -> None:
    original = make_field(
        LAYOUTS["south-skewed"],
        "Stellenbosch",
        working_width_m=1.25,
        first_turn="left",
        row_spacing_m=0.45,
        speed_mps=0.35,
    )
    parsed = parse_kml(to_kml(original).encode("utf-8"), "f.kml")
    assert parsed.settings == original.settings
    _assert_same_field(original, parsed)


def test_rings_are_written_closed_and_read_open() -> None:
    original = make_field(FieldLayout())
    text = to_kml(original)
    first = text.split("<coordinates>")[1].split("</coordinates>")[0].split()
    assert first[0] == first[-1]
    assert len(first) == len(original.boundary.points) + 1
    parsed = parse_kml(text.encode("utf-8"), "f.kml")
    assert len(parsed.boundary.points) == len(original.boundary.points)


def _ge(points: list[GeoPoint]) -> str:
    return " ".join(f"{p.lon:.8f},{p.lat:.8f},0" for p in points)


def google_earth_kml(layout: FieldLayout | None = None) -> str:
    """A field drawn in Google Earth: roles only in names, 3D coordinates, folders and styles."""
    g = layout_geopoints(layout or FieldLayout())

    def ring(*labels: str) -> str:
        return _ge([g[k] for k in (*labels, labels[0])])

    return f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2">
<Document>
  <name>Wageningen beet</name>
  <Style id="s"><LineStyle><color>ff0000ff</color><width>2</width></LineStyle></Style>
  <Folder>
    <name>Boundaries</name>
    <Placemark>
      <name>Main field</name>
      <styleUrl>#s</styleUrl>
      <Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing>
        <coordinates>
          {ring("P3", "P4", "P6", "P5")}
        </coordinates>
      </LinearRing></outerBoundaryIs></Polygon>
    </Placemark>
    <Folder>
      <name>Headlands</name>
      <Placemark><name>Headland south</name><Polygon><outerBoundaryIs><LinearRing>
        <coordinates>{ring("P1", "P2", "P4", "P3")}</coordinates>
      </LinearRing></outerBoundaryIs></Polygon></Placemark>
      <Placemark><name>headland2</name><Polygon><outerBoundaryIs><LinearRing>
        <coordinates>{ring("P5", "P6", "P8", "P7")}</coordinates>
      </LinearRing></outerBoundaryIs></Polygon></Placemark>
    </Folder>
  </Folder>
  <Placemark><name>Gate</name><Point><coordinates>{_ge([g["P1"]])}</coordinates></Point></Placemark>
  <Placemark><name>Row A-B</name><LineString><tessellate>1</tessellate>
    <coordinates>{_ge([g["A"], g["B"]])}</coordinates></LineString></Placemark>
  <Placemark><name>row C-D</name><LineString>
    <coordinates>{_ge([g["C"], g["D"]])}</coordinates></LineString></Placemark>
</Document>
</kml>
"""


def test_google_earth_style_document_parses() -> None:
    parsed = parse_kml(google_earth_kml().encode("utf-8"), "ge.kml")
    assert parsed.name == "Wageningen beet"
    assert len(parsed.boundary.points) == 4
    assert len(parsed.headlands) == 2
    assert len(parsed.rows) == 2
    field = build_field(parsed)
    assert field.main.area == pytest.approx(9.0 * 45.0, rel=1e-3)
    assert field.working_width_m == pytest.approx(1.5, abs=1e-3)


def test_no_namespace_and_extended_data_roles() -> None:
    g = layout_geopoints(FieldLayout())
    text = f"""<kml><Document><name>doc name</name>
<Placemark><name>Noord</name>
 <ExtendedData><SchemaData schemaUrl="#x">
  <SimpleData name="role">field</SimpleData><SimpleData name="working_width_m">1.5</SimpleData>
 </SchemaData></ExtendedData>
 <Polygon><outerBoundaryIs><LinearRing><coordinates>{_ge([g[k] for k in ("P3", "P4", "P6", "P5")])}
 </coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>
<Placemark><name>kopakker 1</name>
 <ExtendedData><Data name="role"><value>headland</value></Data></ExtendedData>
 <Polygon><outerBoundaryIs><LinearRing><coordinates>{_ge([g[k] for k in ("P1", "P2", "P4", "P3")])}
 </coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>
<Placemark><name>kopakker 2</name>
 <ExtendedData><Data name="role"><value>headland</value></Data></ExtendedData>
 <Polygon><outerBoundaryIs><LinearRing><coordinates>{_ge([g[k] for k in ("P5", "P6", "P8", "P7")])}
 </coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>
<Placemark><name>spoor</name>
 <ExtendedData><Data name="role"><value>row</value></Data></ExtendedData>
 <LineString><coordinates>{_ge([g["A"], g["B"]])}</coordinates></LineString></Placemark>
<Placemark><name>sloot</name>
 <ExtendedData><Data name="role"><value>ditch</value></Data></ExtendedData>
 <LineString><coordinates>{_ge([g["A"], g["B"], g["C"]])}</coordinates></LineString></Placemark>
</Document></kml>"""
    parsed = parse_kml(text.encode("utf-8"), "nl.kml")
    assert parsed.name == "Noord"
    assert parsed.settings.working_width_m == 1.5
    assert [len(h.points) for h in parsed.headlands] == [4, 4]
    assert len(parsed.rows) == 1
    assert build_field(parsed).working_width_m == 1.5


def test_generic_field_name_falls_back_to_document_name() -> None:
    text = to_kml(make_field(FieldLayout(), "field")).replace(
        "<name>field</name>", "<name>Oost</name>", 1
    )
    assert parse_kml(text.encode("utf-8"), "f.kml").name == "Oost"
    assert parse_kml(to_kml(make_field(FieldLayout(), "field")).encode(), "f.kml").name == "field"


def test_example_field_round_trip() -> None:
    original = textdir.read_folder(EXAMPLE)
    parsed = parse_kml(to_kml(original).encode("utf-8"), "example")
    assert parsed.name == original.name
    assert parsed.settings == original.settings
    _assert_same_geometry(original, parsed)
    fa, fb = build_field(original), build_field(parsed)
    assert fb.main.area == pytest.approx(fa.main.area, abs=1e-3)
    assert fb.working_width_m == pytest.approx(fa.working_width_m, abs=1e-3)


def test_save_and_load_through_io(tmp_path: Path) -> None:
    original = make_field(LAYOUTS["south-skewed"], "Kaap")
    dst = tmp_path / "kaap.kml"
    saved = save_field(original, dst)
    loaded = load_field(dst)
    assert loaded.name == "Kaap"
    assert loaded.main.area == pytest.approx(saved.main.area, abs=1e-3)


# --- errors: one line naming the file and the place, and what is wrong -----------------------


def _error(text: str | bytes, display: str = "bad.kml") -> str:
    data = text.encode("utf-8") if isinstance(text, str) else text
    with pytest.raises(FieldError) as info:
        parse_kml(data, display)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(display)
    return message


def _valid_text() -> str:
    return to_kml(make_field(FieldLayout()))


def test_malformed_xml_names_the_line() -> None:
    text = "<kml>\n<Document>\n<Placemark>\n</Document>\n</kml>\n"
    message = _error(text)
    assert message.startswith("bad.kml:4:")
    assert "malformed XML" in message
    assert "mismatched tag" in message


def test_entity_bomb_is_refused() -> None:
    text = '<?xml version="1.0"?>\n<!DOCTYPE kml [<!ENTITY a "aaaaaaaa">]>\n<kml>&a;</kml>'
    assert "entities" in _error(text)


def test_not_a_kml_document() -> None:
    assert "not a KML document" in _error("<gpx><trk/></gpx>")


def test_bad_number() -> None:
    text = _valid_text().replace("5.6610000000,51.9875000000", "5.6610000000,51.98x75", 1)
    message = _error(text)
    assert "placemark 1 (synthetic)" in message
    assert "latitude '51.98x75' is not a number" in message


def test_latitude_out_of_range() -> None:
    text = _valid_text().replace("5.6610000000,51.9875000000", "5.6610000000,91.5", 1)
    message = _error(text)
    assert "placemark 1 (synthetic)" in message
    assert "latitude 91.5 is out of range" in message


def test_missing_coordinates() -> None:
    text = _valid_text()
    start = text.index("<coordinates>")
    end = text.index("</coordinates>") + len("</coordinates>")
    message = _error(text[:start] + "<coordinates> </coordinates>" + text[end:])
    assert "placemark 1 (synthetic)" in message
    assert "has no coordinates" in message


def test_missing_field() -> None:
    text = _valid_text().replace("<value>field</value>", "<value>pasture</value>")
    message = _error(text)
    assert message == (
        "bad.kml: no field boundary in the file "
        "(a Polygon placemark with role field, or without a role)"
    )


def test_second_field() -> None:
    text = _valid_text().replace("<value>headland</value>", "<value>field</value>", 1)
    message = _error(text)
    assert "placemark 2 (headland 1)" in message
    assert "a second placemark with role field" in message


def test_polygon_hole() -> None:
    hole = (
        "</outerBoundaryIs><innerBoundaryIs><LinearRing><coordinates>"
        "5.66105,51.98752 5.66106,51.98752 5.66106,51.98753 5.66105,51.98752"
        "</coordinates></LinearRing></innerBoundaryIs>"
    )
    text = _valid_text().replace("</outerBoundaryIs>", hole, 1)
    (zone,) = parse_kml(text.encode(), "bad.kml").no_go  # a no-go zone of the field
    assert [(p.lon, p.lat) for p in zone.points] == [
        (5.66105, 51.98752),
        (5.66106, 51.98752),
        (5.66106, 51.98753),
    ]
    assert str(zone.where) == "bad.kml: placemark 1 (synthetic), inner ring 1"
    out = _valid_text().replace("</outerBoundaryIs>", hole.replace("5.66106", "5.6615"), 1)
    with pytest.raises(FieldError) as info:
        build_field(parse_kml(out.encode(), "bad.kml"))
    assert str(info.value) == (
        "bad.kml: placemark 1 (synthetic), inner ring 1: no-go zone 1 lies partly outside the "
        "field and headlands (16.4 m² of it)"
    )


def test_row_with_one_position() -> None:
    text = _valid_text()
    head, tail = text.rsplit("<coordinates>", 1)
    tail = tail[tail.index("</coordinates>") :]
    message = _error(f"{head}<coordinates>5.6612,51.9877{tail}")
    assert "placemark 5 (row 2)" in message
    assert (
        "a row is its begin and end position (and, for a curve, the positions between), "
        "found 1 position" in message
    )


def test_row_without_line_string() -> None:
    text = (
        _valid_text().replace("<LineString>", "<Point>", 1).replace("</LineString>", "</Point>", 1)
    )
    message = _error(text)
    assert "placemark 4 (row 1)" in message
    assert "needs a LineString" in message


def test_bad_setting() -> None:
    text = _valid_text().replace("<value>0.3</value>", "<value>fast</value>")
    message = _error(text)
    assert "placemark 1 (synthetic)" in message
    assert "speed_mps must be a number, not 'fast'" in message


def test_negative_setting() -> None:
    text = _valid_text().replace("<value>0.5</value>", "<value>-0.5</value>")
    assert "row_spacing_m must be positive" in _error(text)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "x/y.kml:1: malformed XML: no element found"),
        ("<kml", "x/y.kml:1: malformed XML: unclosed token"),
        ("<kml><Document/></kml>", "x/y.kml: no field boundary in the file"),
    ],
)
def test_empty_and_truncated_documents(text: str, expected: str) -> None:
    assert _error(text, "x/y.kml").startswith(expected)
