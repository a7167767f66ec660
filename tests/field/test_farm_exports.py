"""Field files as farm software, GIS and public registers write them: no roles, a boundary and
perhaps a guidance line, several fields in one file. Every message asserted whole."""

from __future__ import annotations

import json
import pickle
import re

import pytest

from rowpilot.field import FieldError, build_field
from rowpilot.field.choice import FieldChoice, FieldChoiceError
from rowpilot.field.geojson import parse_geojson, read_geojson, to_geojson
from rowpilot.field.io import parse_file, read_field_file
from rowpilot.field.kml import parse_kml, read_kml
from rowpilot.field.synthetic import FieldLayout, layout_geopoints, make_field

GEOJSON_NEEDS = "give --headland-width M (and --row-bearing DEG, or a guidance line) to derive them"
KML_NEEDS = GEOJSON_NEEDS

# A parcel register as QGIS exports it (layer name, CRS84 member, attribute table as
# properties, MultiPolygons of one part, a parcel with a ditch-side pond as an inner ring: a
# no-go zone).
REGISTER_GEOJSON = """{
"type": "FeatureCollection",
"name": "percelen_2024",
"crs": { "type": "name", "properties": { "name": "urn:ogc:def:crs:OGC:1.3:CRS84" } },
"features": [
{ "type": "Feature", "properties": { "fid": 1, "name": "Achter de schuur", "gewas": "Suikerbieten", "gewascode": 256, "jaar": 2024 }, "geometry": { "type": "MultiPolygon", "coordinates": [ [ [ [ 5.66, 51.987 ], [ 5.662, 51.987 ], [ 5.662, 51.988 ], [ 5.66, 51.988 ], [ 5.66, 51.987 ] ] ] ] } },
{ "type": "Feature", "properties": { "fid": 2, "name": "Dijkstuk", "gewas": "Grasland, blijvend", "gewascode": 265, "jaar": 2024 }, "geometry": { "type": "Polygon", "coordinates": [ [ [ 5.664, 51.987 ], [ 5.665, 51.987 ], [ 5.665, 51.9875 ], [ 5.664, 51.9875 ], [ 5.664, 51.987 ] ] ] } },
{ "type": "Feature", "properties": { "fid": 3, "name": null, "gewas": "Mais, snij-", "gewascode": 259, "jaar": 2024 }, "geometry": { "type": "Polygon", "coordinates": [ [ [ 5.67, 51.99 ], [ 5.672, 51.99 ], [ 5.672, 51.991 ], [ 5.67, 51.991 ], [ 5.67, 51.99 ] ], [ [ 5.6705, 51.9903 ], [ 5.6706, 51.9903 ], [ 5.6706, 51.9904 ], [ 5.6705, 51.9903 ] ] ] } }
]
}
"""


def _error(call, *args) -> str:
    with pytest.raises(FieldError) as info:
        call(*args)
    message = str(info.value)
    assert "None" not in message and "\n" not in message
    return message


def _choice_error(call, *args) -> FieldChoiceError:
    with pytest.raises(FieldChoiceError) as info:
        call(*args)
    assert "None" not in str(info.value)
    return info.value


# --- GeoJSON -----------------------------------------------------------------------------------


def test_a_register_lists_its_fields_with_name_and_area():
    exc = _choice_error(parse_geojson, REGISTER_GEOJSON, "percelen.geojson")
    assert str(exc) == "percelen.geojson: 3 fields in the file: pick one by its number or name"
    assert exc.problem == "3 fields in the file"
    assert [(c.index, c.name, c.inner_rings) for c in exc.choices] == [
        (1, "Achter de schuur", 0),
        (2, "Dijkstuk", 0),
        (3, "", 1),
    ]
    # 0.002° × 0.001° at 52° N: 137.3 m × 111.3 m; the area in each parcel's own field frame.
    assert [round(c.area_ha, 2) for c in exc.choices] == [1.53, 0.38, 1.53]
    assert [str(c) for c in exc.choices] == [
        "   1        1.53 ha  Achter de schuur",
        "   2        0.38 ha  Dijkstuk",
        "   3        1.53 ha  (no name)  (1 no-go zone)",
    ]
    back = pickle.loads(pickle.dumps(exc))  # it crosses from the server's worker processes
    assert isinstance(back, FieldChoiceError) and back.choices == exc.choices


@pytest.mark.parametrize("feature", [2, "2", " dijkstuk ", "DIJKSTUK"])
def test_a_field_is_picked_by_number_or_name(feature):
    assert _error(parse_geojson, REGISTER_GEOJSON, "p.geojson", feature) == (
        f"p.geojson: field 2 of 3 (Dijkstuk), no headlands, no rows: {GEOJSON_NEEDS}"
    )
    register = read_geojson(REGISTER_GEOJSON, "p.geojson")
    index, boundary = register.pick(feature)
    assert index == 2 and boundary.name == "Dijkstuk" and len(boundary.ring.points) == 4


@pytest.mark.parametrize(
    ("feature", "problem"),
    [
        (4, "no field 4 in the file (they are numbered 1 to 3)"),
        ("0", "no field 0 in the file (they are numbered 1 to 3)"),
        ("Nergens", "no field named 'Nergens' in the file"),
    ],
)
def test_an_unknown_field_lists_the_choices(feature, problem):
    exc = _choice_error(parse_geojson, REGISTER_GEOJSON, "p.geojson", feature)
    assert exc.problem == problem and len(exc.choices) == 3
    assert str(exc) == f"p.geojson: {problem}: pick one by its number or name"


def test_two_fields_of_one_name_are_picked_by_number():
    doc = json.loads(REGISTER_GEOJSON)
    doc["features"][1]["properties"]["name"] = "Achter de schuur"
    exc = _choice_error(parse_geojson, json.dumps(doc), "p.geojson", "achter de schuur")
    assert exc.problem == "2 fields are named 'achter de schuur' (numbers 1, 2)"


def test_the_hole_of_a_picked_polygon_is_its_no_go_zone():
    assert _error(parse_geojson, REGISTER_GEOJSON, "p.geojson", 3) == (
        f"p.geojson: field 3 of 3 (1 no-go zone), no headlands, no rows: {GEOJSON_NEEDS}"
    )
    _, boundary = read_geojson(REGISTER_GEOJSON, "p.geojson").pick(3)
    (pond,) = boundary.holes
    assert [(p.lon, p.lat) for p in pond.points] == [
        (5.6705, 51.9903),
        (5.6706, 51.9903),
        (5.6706, 51.9904),
    ]
    assert str(pond.where) == "p.geojson: feature 3, inner ring 1"
    one = json.loads(REGISTER_GEOJSON)["features"][2]
    one["properties"]["name"] = "Bij de vijver"
    assert _error(parse_geojson, json.dumps(one), "one.geojson") == (
        f"one.geojson: 1 polygon (1 no-go zone), no headlands, no rows: {GEOJSON_NEEDS}"
    )


def test_a_bare_feature_and_a_bare_geometry_are_read():
    feature = json.loads(REGISTER_GEOJSON)["features"][1]
    assert _error(parse_geojson, json.dumps(feature), "dijk.geojson") == (
        f"dijk.geojson: 1 polygon, no headlands, no rows: {GEOJSON_NEEDS}"
    )
    assert read_geojson(json.dumps(feature), "dijk.geojson").boundaries[0].name == "Dijkstuk"
    geometry = feature["geometry"]
    assert _error(parse_geojson, json.dumps(geometry), "g.geojson") == (
        f"g.geojson: 1 polygon, no headlands, no rows: {GEOJSON_NEEDS}"
    )
    line = {"type": "LineString", "coordinates": [[5.66, 51.987], [5.66, 51.988]]}
    assert _error(parse_geojson, json.dumps(line), "ab.geojson") == (
        'ab.geojson: no field boundary in the file (a Polygon with properties.role "field", '
        "or without a role)"
    )


def _without_roles(doc: dict, *indices: int) -> dict:
    for i in indices:
        del doc["features"][i]["properties"]["role"]
    return doc


def test_a_boundary_and_guidance_lines_without_roles_make_the_field():
    original = make_field(FieldLayout(), "Achterveld")
    doc = _without_roles(json.loads(to_geojson(original)), 0, 3, 4)
    parsed = parse_geojson(json.dumps(doc), "a.geojson")
    assert parsed.name == "Achterveld" and len(parsed.rows) == 2
    field, expected = build_field(parsed), build_field(original)
    assert field.main.area == pytest.approx(expected.main.area, abs=1e-3)
    assert field.row_heading_rad == pytest.approx(expected.row_heading_rad, abs=1e-6)
    assert field.working_width_m == pytest.approx(1.5, abs=1e-3)


def test_missing_pieces_are_named_together():
    doc = _without_roles(json.loads(to_geojson(make_field(FieldLayout()))), 0)
    rows_only = {**doc, "features": [doc["features"][0], doc["features"][3]]}
    assert _error(parse_geojson, json.dumps(rows_only), "f.geojson") == (
        "f.geojson: 1 polygon, no headlands, 1 row: give --headland-width M to derive them"
    )
    headlands_only = {**doc, "features": doc["features"][:3]}
    assert _error(parse_geojson, json.dumps(headlands_only), "f.geojson") == (
        "f.geojson: 1 polygon, 2 headlands, no rows: this needs a surveyed row A→B "
        '(a LineString (an AB line or curve), with properties.role "row" or without a role)'
    )


def test_a_curved_guidance_line_is_a_curved_row():
    doc = _without_roles(json.loads(to_geojson(make_field(FieldLayout()))), 0, 3)
    doc["features"][3]["properties"]["name"] = "AB curve 1"
    coords = doc["features"][3]["geometry"]["coordinates"]
    middle = [(a + b) / 2 + 1e-6 for a, b in zip(*coords, strict=True)]
    coords.insert(1, middle)
    (row, _) = parse_geojson(json.dumps(doc), "c.geojson").rows
    assert row.curved and [(p.lon, p.lat) for p in row.via] == [tuple(middle)]
    assert [row.start.lon, row.start.lat] == coords[0] and [row.end.lon, row.end.lat] == coords[2]


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            lambda d: d["features"][2]["properties"].update(role=5),
            "feature 3 (headland 2): properties.role must be one of field, headland, row, "
            "boundary, guidance, obstacle, not 5",
        ),
        (
            lambda d: d["features"][1].update(geometry=None),
            "feature 2 (role headland): role headland needs a geometry, the feature has none",
        ),
        (
            lambda d: d["features"][1]["geometry"]["coordinates"][0].__setitem__(1, None),
            "feature 2 (role headland): position null is not [lon, lat]",
        ),
        (
            lambda d: d["features"][1]["geometry"]["coordinates"][0][1].__setitem__(1, None),
            "feature 2 (role headland): latitude null is not a number",
        ),
        (
            lambda d: d["features"][0]["properties"].update(first_turn=True),
            "feature 1 (role field): first_turn must be 'left' or 'right', not true",
        ),
        (
            lambda d: d["features"][0]["properties"].update(speed_mps=None, working_width_m=[1]),
            "feature 1 (role field): working_width_m must be a number, not [1]",
        ),
        (
            lambda d: d["features"][3].update(geometry={"type": "GeometryCollection"}),
            "feature 4 (role row): role row needs a LineString geometry, not GeometryCollection",
        ),
        (
            lambda d: (
                d["features"][3]["properties"].pop("role")
                and d["features"][3].update(geometry={"type": "MultiLineString"})
            ),
            "feature 4 (row 1): a MultiLineString geometry is not supported "
            "(a field is Polygons and LineStrings)",
        ),
    ],
)
def test_messages_speak_json_never_python(change, expected):
    doc = json.loads(to_geojson(make_field(FieldLayout())))
    change(doc)
    assert _error(parse_geojson, json.dumps(doc), "f.geojson") == f"f.geojson: {expected}"


def test_a_null_role_and_points_and_attribute_rows_are_not_field_pieces():
    doc = json.loads(to_geojson(make_field(FieldLayout())))
    doc["features"][0]["properties"]["role"] = None
    doc["features"].append(
        {"type": "Feature", "properties": {"name": "gate"}, "geometry": {"type": "Point"}}
    )
    doc["features"].append({"type": "Feature", "properties": {"fid": 9}, "geometry": None})
    parsed = parse_geojson(json.dumps(doc), "f.geojson")
    assert len(parsed.headlands) == 2 and len(parsed.rows) == 2


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[1, 2]", "not GeoJSON: no type (a FeatureCollection, a Feature or a geometry)"),
        (
            '{"type": "Topology"}',
            "not GeoJSON: type 'Topology' (a FeatureCollection, a Feature or a geometry)",
        ),
    ],
)
def test_not_geojson(text, expected):
    assert _error(parse_geojson, text, "t.json") == f"t.json: {expected}"


# --- KML ---------------------------------------------------------------------------------------


def _ge(points) -> str:
    return " ".join(f"{p.lon:.8f},{p.lat:.8f},0" for p in points)


def _placemark(name: str, coordinates: str, inner: str = "") -> str:
    holes = (
        f"<innerBoundaryIs><LinearRing><coordinates>{inner}</coordinates></LinearRing>"
        "</innerBoundaryIs>"
        if inner
        else ""
    )
    return f"""    <Placemark>
      <name>{name}</name>
      <styleUrl>#m_ylw-pushpin</styleUrl>
      <Polygon>
        <tessellate>1</tessellate>
        <outerBoundaryIs>
          <LinearRing>
            <coordinates>
              {coordinates}
            </coordinates>
          </LinearRing>
        </outerBoundaryIs>{holes}
      </Polygon>
    </Placemark>
"""


def google_earth(*placemarks: str, document: str = "Mijn plaatsen.kml") -> bytes:
    """A document as Google Earth saves "My Places": Document, Style, Folder, Placemarks."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2" xmlns:kml="http://www.opengis.net/kml/2.2" xmlns:atom="http://www.w3.org/2005/Atom">
<Document>
  <name>{document}</name>
  <StyleMap id="m_ylw-pushpin"><Pair><key>normal</key><styleUrl>#s_ylw-pushpin</styleUrl></Pair></StyleMap>
  <Style id="s_ylw-pushpin"><LineStyle><color>ff00ffff</color><width>2</width></LineStyle></Style>
  <Folder>
    <name>Percelen</name>
    <open>1</open>
{"".join(placemarks)}  </Folder>
</Document>
</kml>
""".encode()


def _line(name: str, points) -> str:
    return f"""    <Placemark>
      <name>{name}</name>
      <LineString><tessellate>1</tessellate><coordinates>
        {_ge(points)}
      </coordinates></LineString>
    </Placemark>
"""


G = layout_geopoints(FieldLayout())
FAR = layout_geopoints(FieldLayout(lat_deg=51.99, lon_deg=5.67))


def _ring(g, *labels: str) -> str:
    return _ge([g[k] for k in (*labels, labels[0])])


def test_a_drawn_polygon_and_path_say_what_is_missing():
    data = google_earth(
        _placemark("Achter de schuur", _ring(G, "P3", "P4", "P6", "P5")),
        _line("AB lijn", [G["A"], G["B"]]),
    )
    assert _error(parse_kml, data, "schuur.kml") == (
        "schuur.kml: 1 polygon, no headlands, 1 row: give --headland-width M to derive them"
    )
    only = read_kml(data, "schuur.kml")
    assert only.name == "Mijn plaatsen.kml" and only.boundaries[0].name == "Achter de schuur"
    assert _error(parse_kml, google_earth(), "leeg.kml") == (
        "leeg.kml: no field boundary in the file "
        "(a Polygon placemark with role field, or without a role)"
    )


def test_a_register_with_headlands_and_lines_gives_the_picked_field():
    data = google_earth(
        _placemark("Achter de schuur", _ring(G, "P3", "P4", "P6", "P5")),
        _placemark("Kavel 12", _ring(FAR, "P3", "P4", "P6", "P5")),
        _placemark("Headland south", _ring(G, "P1", "P2", "P4", "P3")),
        _placemark("headland 2", _ring(G, "P5", "P6", "P8", "P7")),
        _line("AB", [G["A"], G["B"]]),
        _line("CD", [G["C"], G["D"]]),
    )
    exc = _choice_error(parse_kml, data, "reg.kml")
    assert exc.problem == "2 fields in the file"
    assert [(c.index, c.name, round(c.area_ha, 4)) for c in exc.choices] == [
        (1, "Achter de schuur", 0.0405),
        (2, "Kavel 12", 0.0405),
    ]
    field = build_field(parse_kml(data, "reg.kml", "achter DE schuur"))
    assert field.name == "Achter de schuur"
    assert field.main.area == pytest.approx(9.0 * 45.0, rel=1e-3)
    assert field.working_width_m == pytest.approx(1.5, abs=1e-3)
    assert parse_file(data, "reg.kml", "kml", 1).name == "Achter de schuur"
    assert [c.name for c in read_field_file(data, "reg.kml", "kml").choices()] == [
        "Achter de schuur",
        "Kavel 12",
    ]


def test_kml_inner_rings_are_no_go_zones_of_a_boundary_and_of_a_headland():
    hole = _ge([G["A"], G["B"], G["D"], G["A"]])
    data = google_earth(_placemark("Bij de vijver", _ring(G, "P3", "P4", "P6", "P5"), hole))
    assert _error(parse_kml, data, "v.kml") == (
        f"v.kml: 1 polygon (1 no-go zone), no headlands, no rows: {KML_NEEDS}"
    )
    (zone,) = read_kml(data, "v.kml").boundaries[0].holes
    assert [(round(p.lon, 8), round(p.lat, 8)) for p in zone.points] == [
        (round(G[k].lon, 8), round(G[k].lat, 8)) for k in "ABD"
    ]
    assert (
        str(zone.where_of_vertex(2)) == "v.kml: placemark 1 (Bij de vijver), inner ring 1, vertex 3"
    )
    data = google_earth(
        _placemark("Perceel", _ring(G, "P3", "P4", "P6", "P5")),
        _placemark("headland 1", _ring(G, "P1", "P2", "P4", "P3"), hole),
    )
    read = read_kml(data, "v.kml")
    assert read.boundaries[0].holes == () and len(read.headlands) == 1
    assert [str(z.where) for z in read.obstacles] == [
        "v.kml: placemark 2 (headland 1), inner ring 1"
    ]


def test_kml_curves_are_read_and_mixed_placemarks_refused_by_name():
    data = google_earth(
        _placemark("Perceel", _ring(G, "P3", "P4", "P6", "P5")),
        _line("Spoor 1", [G["A"], G["C"], G["B"]]),
    )
    (row,) = read_kml(data, "s.kml").rows
    assert row.curved and len(row.via) == 1
    assert abs(row.via[0].lat - G["C"].lat) < 1e-8 and abs(row.via[0].lon - G["C"].lon) < 1e-8
    both = _placemark("Twee", _ring(G, "P3", "P4", "P6", "P5")).replace(
        "<Polygon>", "<MultiGeometry><Polygon>"
    )
    both = re.sub(
        r"</Polygon>",
        f"</Polygon><LineString><coordinates>{_ge([G['A'], G['B']])}</coordinates></LineString>"
        "</MultiGeometry>",
        both,
    )
    assert _error(parse_kml, google_earth(both), "m.kml") == (
        "m.kml: placemark 1 (Twee): 1 Polygons and 1 LineStrings in one placemark: a placemark "
        "without a role is one Polygon (a field boundary) or one LineString (a guidance line)"
    )


def test_a_file_that_holds_one_field_has_none_to_pick():
    text = to_geojson(make_field(FieldLayout()))
    assert _error(parse_file, text.encode(), "TASKDATA.XML", "isoxml", 1) == (
        "TASKDATA.XML: picking one field of several works in GeoJSON and KML files only"
    )
    assert FieldChoice(1, "x", 2.0).index == 1
