"""No-go zones (issue 12): the inner boundaries of a field, read from every format as the real
software writes them (a QGIS parcel with a pond, a Google Earth placemark with an inner
boundary, an ISOXML partfield with a power pole and a pond, a shapefile record with a hole),
written back so that they round-trip, and checked by ``build_field``. Every message asserted
whole."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from pyproj import Transformer

from rowpilot.field import FieldError, build_field
from rowpilot.field.choice import FieldChoice
from rowpilot.field.errors import Where
from rowpilot.field.geojson import parse_geojson, read_geojson, to_geojson
from rowpilot.field.isoxml import parse_isoxml, to_isoxml
from rowpilot.field.kml import parse_kml, read_kml, to_kml
from rowpilot.field.model import Derivation, Field, FieldDefinition, FieldSettings, Ring, Row
from rowpilot.field.shapefile import read_shapefile
from rowpilot.geometry import FieldFrame, GeoPoint

from .shapefiles import POLYGON, UTM32N_PRJ, esri_files, rectangle, reversed_ring

#: Near Wageningen, the frame every shape here is drawn in (x east, y north, metres).
FRAME = FieldFrame(51.9875, 5.6610)
#: A 20 m × 60 m main field between two 18 m headlands, rows running north.
MAIN = [(0.0, 0.0), (20.0, 0.0), (20.0, 60.0), (0.0, 60.0)]
HEADLAND_1 = [(0.0, -18.0), (20.0, -18.0), (20.0, 0.0), (0.0, 0.0)]
HEADLAND_2 = [(0.0, 60.0), (20.0, 60.0), (20.0, 78.0), (0.0, 78.0)]
ROWS = [((0.75, 2.0), (0.75, 58.0)), ((2.25, 2.0), (2.25, 58.0))]
#: A pond in the main field, a power pole on the edge of headland 1, a shed in headland 2.
POND = [(5.0, 20.0), (9.0, 20.0), (9.0, 24.0), (5.0, 24.0)]
MAST = [(14.0, -0.5), (15.0, -0.5), (15.0, 0.5), (14.0, 0.5)]
SHED = [(2.0, 70.0), (6.0, 70.0), (6.0, 74.0), (2.0, 74.0)]

XY = list[tuple[float, float]]


def _geo(x: float, y: float) -> GeoPoint:
    return FRAME.point_to_wgs84(x, y)


def _ring(xy: XY, feature: str) -> Ring:
    return Ring(tuple(_geo(x, y) for x, y in xy), Where("t", feature=feature))


def _field(*zones: XY, name: str = "Mühlenfeld") -> FieldDefinition:
    return FieldDefinition(
        name,
        _ring(MAIN, "field"),
        (_ring(HEADLAND_1, "headland 1"), _ring(HEADLAND_2, "headland 2")),
        tuple(Row(_geo(*a), _geo(*b), Where("t", feature="row")) for a, b in ROWS),
        FieldSettings(working_width_m=1.5),
        no_go=tuple(_ring(z, f"zone {k}") for k, z in enumerate(zones, start=1)),
    )


def _error(call, *args) -> str:
    with pytest.raises(FieldError) as info:
        call(*args)
    message = str(info.value)
    assert "None" not in message and "\n" not in message and "Traceback" not in message
    return message


def _assert_zones(field: Field, expected: list[list[GeoPoint]]) -> None:
    """The field's no-go zones are the expected rings, vertex by vertex within a centimetre
    (starting anywhere, in either direction), each oriented counter-clockwise."""
    assert len(field.no_go) == len(expected)
    for poly, ring in zip(field.no_go, expected, strict=True):
        assert poly.exterior.is_ccw
        got = list(poly.exterior.coords)[:-1]
        want = [field.frame.point_to_local(p) for p in ring]
        assert len(got) == len(want)
        for a, b in ((got, want), (want, got)):
            for x, y in a:
                assert min(math.hypot(x - u, y - v) for u, v in b) < 0.01, (x, y)


def _geo_ring(xy: XY) -> list[GeoPoint]:
    return [_geo(x, y) for x, y in xy]


def _same_rings(a: tuple[Ring, ...], b: tuple[Ring, ...], tol_deg: float = 1e-9) -> bool:
    return len(a) == len(b) and all(
        len(ra.points) == len(rb.points)
        and all(
            abs(p.lat - q.lat) <= tol_deg and abs(p.lon - q.lon) <= tol_deg
            for p, q in zip(ra.points, rb.points, strict=True)
        )
        for ra, rb in zip(a, b, strict=True)
    )


# --- GeoJSON -----------------------------------------------------------------------------------


def _lon_lat(xy: XY) -> str:
    pts = [_geo(x, y) for x, y in [*xy, xy[0]]]
    return ", ".join(f"[ {p.lon:.15g}, {p.lat:.15g} ]" for p in pts)


# A parcel as QGIS 3 exports a polygon layer: layer name, CRS84 member, the attribute table as
# properties, a MultiPolygon of one part whose second ring is the pond.
QGIS_PARCEL = f"""{{
"type": "FeatureCollection",
"name": "percelen_2024",
"crs": {{ "type": "name", "properties": {{ "name": "urn:ogc:def:crs:OGC:1.3:CRS84" }} }},
"features": [
{{ "type": "Feature", "properties": {{ "fid": 7, "name": "Mühlenfeld", "gewas": "Suikerbieten", "opp_ha": 0.12 }}, "geometry": {{ "type": "MultiPolygon", "coordinates": [ [ [ {_lon_lat(MAIN)} ], [ {_lon_lat(POND[::-1])} ] ] ] }} }}
]
}}
"""


def test_a_qgis_parcel_with_a_pond_gives_its_field_the_pond_as_a_no_go_zone():
    ff = read_geojson(QGIS_PARCEL, "percelen.geojson")
    (choice,) = ff.choices()
    assert choice.inner_rings == 1
    assert str(choice) == "   1        0.12 ha  Mühlenfeld  (1 no-go zone)"
    assert _error(ff.definition) == (
        "percelen.geojson: 1 polygon (1 no-go zone), no headlands, no rows: give "
        "--headland-width M (and --row-bearing DEG, or a guidance line) to derive them"
    )
    (pond,) = ff.boundaries[0].holes
    assert str(pond.where) == "percelen.geojson: feature 1 (Mühlenfeld), inner ring 1"
    # With the headlands and rows the parcel lacks, the pond is the field's no-go zone.
    survey = _field()
    defn = dataclasses.replace(ff, headlands=survey.headlands, rows=survey.rows).definition()
    assert defn.no_go == (pond,)
    field = build_field(defn)
    _assert_zones(field, [_geo_ring(POND[::-1])])
    assert field.main.area == pytest.approx(20.0 * 60.0, rel=1e-4)  # the pond is not cut out


def test_no_go_zones_round_trip_through_geojson_as_obstacle_features():
    defn = _field(POND, MAST, SHED)
    text = to_geojson(defn)
    doc = json.loads(text)
    assert [(f["properties"]["role"], f["properties"]["name"]) for f in doc["features"][5:]] == [
        ("obstacle", "no-go zone 1"),
        ("obstacle", "no-go zone 2"),
        ("obstacle", "no-go zone 3"),
    ]
    back = parse_geojson(text, "f.geojson")
    assert _same_rings(back.no_go, defn.no_go)
    assert [str(z.where) for z in back.no_go] == [
        f"f.geojson: feature {k} (role obstacle)" for k in (6, 7, 8)
    ]
    assert to_geojson(parse_geojson(to_geojson(back), "g.geojson")) == text
    _assert_zones(build_field(back), [_geo_ring(z) for z in (POND, MAST, SHED)])


def test_an_obstacle_layer_of_multipolygons_gives_a_zone_per_part():
    doc = json.loads(to_geojson(_field()))
    parts = [[[[p.lon, p.lat] for p in _geo_ring([*z, z[0]])]] for z in (POND, SHED)]
    doc["features"].append(
        {
            "type": "Feature",
            "properties": {"fid": 1, "role": "obstacle", "name": "Vijver en schuur"},
            "geometry": {"type": "MultiPolygon", "coordinates": parts},
        }
    )
    back = parse_geojson(json.dumps(doc), "f.geojson")
    assert [str(z.where) for z in back.no_go] == [
        "f.geojson: feature 6 (role obstacle), part 1",
        "f.geojson: feature 6 (role obstacle), part 2",
    ]
    _assert_zones(build_field(back), [_geo_ring(POND), _geo_ring(SHED)])


def _derived(*zones: XY) -> FieldDefinition:
    outline = _ring([(0.0, -18.0), (20.0, -18.0), (20.0, 78.0), (0.0, 78.0)], "boundary")
    derivation = Derivation(outline, 18.0, 0.0, "row bearing", "end headlands")
    return dataclasses.replace(_field(*zones), derived=derivation)


def test_the_holes_of_a_derived_fields_boundary_are_its_zones_only_without_obstacles():
    text = to_geojson(_derived(POND))
    doc = json.loads(text)
    (outline,) = [f for f in doc["features"] if f["properties"]["role"] == "boundary"]
    assert len(outline["geometry"]["coordinates"]) == 1  # written as obstacle features
    pond = [[p.lon, p.lat] for p in _geo_ring([*SHED, SHED[0]])]
    outline["geometry"]["coordinates"].append(pond)
    both = parse_geojson(json.dumps(doc), "f.geojson")
    assert [str(z.where) for z in both.no_go] == ["f.geojson: feature 6 (role obstacle)"]
    doc["features"] = [f for f in doc["features"] if f["properties"]["role"] != "obstacle"]
    holes = parse_geojson(json.dumps(doc), "f.geojson")
    assert [str(z.where) for z in holes.no_go] == [
        "f.geojson: feature 6 (role boundary), inner ring 1"
    ]
    assert holes.derived is not None
    _assert_zones(build_field(holes), [_geo_ring(SHED)])


@pytest.mark.parametrize(
    ("geometry", "expected"),
    [
        (
            {"type": "LineString", "coordinates": [[5.6611, 51.9876], [5.6612, 51.9877]]},
            "role obstacle needs a Polygon or MultiPolygon geometry, not LineString",
        ),
        ({"type": "MultiPolygon", "coordinates": []}, "MultiPolygon has no polygons"),
        (
            {
                "type": "Polygon",
                "coordinates": [
                    [[p.lon, p.lat] for p in _geo_ring([*POND, POND[0]])],
                    [[p.lon, p.lat] for p in _geo_ring([(6, 21), (7, 21), (7, 22), (6, 21)])],
                ],
            },
            "a no-go zone is one outer ring, this one has 1 inner ring (the robot keeps out "
            "of all of it)",
        ),
    ],
)
def test_an_obstacle_feature_that_is_no_zone_is_refused_by_name(geometry, expected):
    doc = json.loads(to_geojson(_field()))
    doc["features"].append(
        {"type": "Feature", "properties": {"role": "obstacle"}, "geometry": geometry}
    )
    assert _error(parse_geojson, json.dumps(doc), "f.geojson") == (
        f"f.geojson: feature 6 (role obstacle): {expected}"
    )


# --- KML ---------------------------------------------------------------------------------------


def _ge(xy: XY) -> str:
    return " ".join(f"{p.lon:.14f},{p.lat:.14f},0" for p in _geo_ring([*xy, xy[0]]))


def _ge_polygon(outer: XY, *inner: XY) -> str:
    holes = "".join(
        "<innerBoundaryIs><LinearRing><coordinates>\n"
        f"\t\t\t\t\t\t{_ge(h)} \n\t\t\t\t\t</coordinates></LinearRing></innerBoundaryIs>"
        for h in inner
    )
    return (
        "<Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing><coordinates>\n"
        f"\t\t\t\t\t\t{_ge(outer)} \n\t\t\t\t\t</coordinates></LinearRing></outerBoundaryIs>"
        f"{holes}</Polygon>"
    )


def _ge_line(a: tuple[float, float], b: tuple[float, float]) -> str:
    p, q = _geo(*a), _geo(*b)
    return (
        "<LineString><tessellate>1</tessellate><coordinates>\n"
        f"\t\t\t\t\t{p.lon:.14f},{p.lat:.14f},0 {q.lon:.14f},{q.lat:.14f},0 \n"
        "\t\t\t\t</coordinates></LineString>"
    )


def _ge_placemark(name: str, geometry: str, extended: str = "") -> str:
    return f"""\t\t<Placemark>
\t\t\t<name>{name}</name>{extended}
\t\t\t<styleUrl>#m_ylw-pushpin</styleUrl>
\t\t\t{geometry}
\t\t</Placemark>
"""


def _google_earth(*placemarks: str) -> bytes:
    """A document as Google Earth Pro saves a folder of "My Places"."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2" xmlns:kml="http://www.opengis.net/kml/2.2" xmlns:atom="http://www.w3.org/2005/Atom">
<Document>
\t<name>Mühlenfeld.kml</name>
\t<StyleMap id="m_ylw-pushpin"><Pair><key>normal</key><styleUrl>#s_ylw-pushpin</styleUrl></Pair></StyleMap>
\t<Style id="s_ylw-pushpin"><LineStyle><color>ff00ffff</color><width>2</width></LineStyle></Style>
\t<Folder>
\t\t<name>Mühlenfeld</name>
\t\t<open>1</open>
{"".join(placemarks)}\t</Folder>
</Document>
</kml>
""".encode()


ROLE_DATA = '\n\t\t\t<ExtendedData><Data name="role"><value>obstacle</value></Data></ExtendedData>'
# As GDAL's KML driver (QGIS "Save as KML") writes an attribute table.
ROLE_SCHEMA = (
    '\n\t\t\t<ExtendedData><SchemaData schemaUrl="#percelen">'
    '<SimpleData name="fid">3</SimpleData><SimpleData name="role">obstacle</SimpleData>'
    "</SchemaData></ExtendedData>"
)


def _google_earth_field(*zones: str) -> bytes:
    return _google_earth(
        _ge_placemark("Mühlenfeld", _ge_polygon(MAIN, POND[::-1])),
        _ge_placemark("Headland south", _ge_polygon(HEADLAND_1)),
        _ge_placemark("Headland north", _ge_polygon(HEADLAND_2)),
        _ge_placemark("AB", _ge_line(*ROWS[0])),
        _ge_placemark("CD", _ge_line(*ROWS[1])),
        *zones,
    )


def test_a_google_earth_placemark_with_an_inner_boundary_and_obstacle_placemarks():
    data = _google_earth_field(
        _ge_placemark("Strommast", _ge_polygon(MAST), ROLE_DATA),
        _ge_placemark("Schuur", _ge_polygon(SHED), ROLE_SCHEMA),
    )
    ff = read_kml(data, "m.kml")
    assert [b.name for b in ff.boundaries] == ["Mühlenfeld"]
    assert str(ff.choices()[0]).endswith("Mühlenfeld  (1 no-go zone)")
    defn = parse_kml(data, "m.kml")
    assert [str(z.where) for z in defn.no_go] == [
        "m.kml: placemark 1 (Mühlenfeld), inner ring 1",
        "m.kml: placemark 6 (Strommast)",
        "m.kml: placemark 7 (Schuur)",
    ]
    assert str(defn.no_go[1].where_of_vertex(3)) == "m.kml: placemark 6 (Strommast), vertex 4"
    _assert_zones(build_field(defn), [_geo_ring(z) for z in (POND[::-1], MAST, SHED)])


@pytest.mark.parametrize("name", ["no-go zone 1", "No go area", "Obstacle: well", "nogo"])
def test_a_placemark_named_as_a_no_go_zone_is_one(name):
    data = _google_earth_field(_ge_placemark(name, _ge_polygon(SHED)))
    assert len(parse_kml(data, "m.kml").no_go) == 2


def test_no_go_zones_round_trip_through_kml_as_obstacle_placemarks():
    defn = _field(POND, MAST, SHED)
    text = to_kml(defn)
    assert text.count("<value>obstacle</value>") == 3
    assert "<name>no-go zone 3</name>" in text
    back = parse_kml(text.encode(), "f.kml")
    assert _same_rings(back.no_go, defn.no_go)
    assert to_kml(parse_kml(to_kml(back).encode(), "g.kml")) == text
    _assert_zones(build_field(back), [_geo_ring(z) for z in (POND, MAST, SHED)])


def test_an_obstacle_placemark_that_is_no_zone_is_refused_by_name():
    line = _ge_placemark("Strommast", _ge_line((14, 1), (15, 1)), ROLE_DATA)
    assert _error(parse_kml, _google_earth_field(line), "m.kml") == (
        "m.kml: placemark 6 (Strommast): role obstacle needs a Polygon geometry, none found"
    )
    ring = _ge_placemark("Vijver", _ge_polygon(POND, [(6, 21), (7, 21), (7, 22)]), ROLE_DATA)
    assert _error(parse_kml, _google_earth_field(ring), "m.kml") == (
        "m.kml: placemark 6 (Vijver): a no-go zone is one outer ring, this one has 1 inner "
        "ring (the robot keeps out of all of it)"
    )


# --- ISOXML ------------------------------------------------------------------------------------


def _pnts(xy: XY) -> str:
    return "".join(f'<PNT A="2" C="{p.lat:.9f}" D="{p.lon:.9f}"/>' for p in _geo_ring(xy))


def _pln(kind: int, designator: str, ident: str, xy: XY) -> str:
    return f'\n  <PLN A="{kind}" B="{designator}" E="{ident}"><LSG A="1">{_pnts(xy)}</LSG></PLN>'


def _taskdata(polygons: str) -> bytes:
    """A v4 task file as a German farm management system writes a partfield: customer, farm,
    the partfield's polygons and an AB guidance line."""
    a, b = (_geo(*p) for p in ROWS[0])
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ISO11783_TaskData VersionMajor="4" VersionMinor="2" ManagementSoftwareManufacturer="AgrarSoft"
 ManagementSoftwareVersion="24.1" DataTransferOrigin="1">
 <CTR A="CTR1" B="Hof Meyer"/>
 <FRM A="FRM1" B="Mühlenweg" I="CTR1"/>
 <PFD A="PFD1" C="Mühlenfeld" D="1200" E="CTR1" F="FRM1">{polygons}
  <GGP A="GGP1" B="Spuren"><GPN A="GPN1" B="AB 1" C="1"><LSG A="5" C="1500">
   <PNT A="6" C="{a.lat:.9f}" D="{a.lon:.9f}"/><PNT A="7" C="{b.lat:.9f}" D="{b.lon:.9f}"/>
  </LSG></GPN></GGP>
 </PFD>
</ISO11783_TaskData>
""".encode()


MAST_PLN = _pln(6, "Mast", "PLN5", MAST)
TEICH_PLN = _pln(3, "Teich", "PLN6", POND)


def test_an_isoxml_partfield_boundary_with_a_mast_and_a_pond():
    defn = parse_isoxml(_taskdata(_pln(1, "Feldgrenze", "PLN1", MAIN) + MAST_PLN + TEICH_PLN), "T")
    assert defn.headlands == () and len(defn.rows) == 1
    assert [str(z.where) for z in defn.no_go] == [
        "T: PFD PFD1 PLN 2 (obstacle Mast)",
        "T: PFD PFD1 PLN 3 (water surface Teich)",
    ]
    assert str(defn.no_go[1].where_of_vertex(2)) == "T: PFD PFD1 PLN 3 (water surface Teich) PNT 3"
    assert _same_rings(defn.no_go, (_ring(MAST, ""), _ring(POND, "")), tol_deg=1e-9)


def test_an_isoxml_partfield_with_headlands_builds_with_its_zones():
    whole = [(0.0, -18.0), (20.0, -18.0), (20.0, 78.0), (0.0, 78.0)]
    polygons = (
        _pln(1, "Feldgrenze", "PLN1", whole)
        + _pln(9, "Hauptfeld", "PLN2", MAIN)
        + _pln(10, "Vorgewende Süd", "PLN3", HEADLAND_1)
        + _pln(10, "Vorgewende Nord", "PLN4", HEADLAND_2)
        + MAST_PLN
        + TEICH_PLN
        + _pln(4, "Schuppen", "PLN7", SHED)
    )
    field = build_field(parse_isoxml(_taskdata(polygons), "TASKDATA.XML"))
    _assert_zones(field, [_geo_ring(z) for z in (MAST, POND, SHED)])


def test_no_go_zones_round_trip_through_isoxml_as_obstacle_polygons():
    defn = _field(POND, MAST, SHED)
    text = to_isoxml(defn)
    assert text.count('<PLN A="6" B="no-go zone') == 3
    back = parse_isoxml(text.encode(), "TASKDATA.XML")
    assert _same_rings(back.no_go, defn.no_go)
    assert [str(z.where) for z in back.no_go] == [
        f"TASKDATA.XML: PFD PFD1 PLN {k + 3} (obstacle no-go zone {k})" for k in (1, 2, 3)
    ]
    assert to_isoxml(parse_isoxml(to_isoxml(back).encode(), "T")) == text
    _assert_zones(build_field(back), [_geo_ring(z) for z in (POND, MAST, SHED)])


# --- shapefile ---------------------------------------------------------------------------------

_TO_WGS84 = Transformer.from_crs("EPSG:25832", "EPSG:4326", always_xy=True)
X0, Y0 = 560_000.0, 5_775_000.0  # a parcel near Hildesheim, ETRS89 / UTM zone 32N


def _utm_ring(xy: XY) -> list[GeoPoint]:
    return [GeoPoint(lat, lon) for lon, lat in (_TO_WGS84.transform(X0 + x, Y0 + y) for x, y in xy)]


def test_a_shapefile_record_with_a_hole_gives_its_field_the_hole_as_a_no_go_zone():
    pond = reversed_ring(rectangle(X0 + 5.0, Y0 + 20.0, 4.0, 4.0))  # counter-clockwise: a hole
    files = esri_files(
        "Schlaege",
        POLYGON,
        [[rectangle(X0, Y0, 20.0, 60.0), pond]],
        [("SCHLAGNAME", "C", 40, 0)],
        [["Teichwiese"]],
        prj=UTM32N_PRJ,
    )
    ff = read_shapefile(files, "Schlaege.shp")
    assert str(ff.choices()[0]) == "   1        0.12 ha  Teichwiese  (1 no-go zone)"
    (hole,) = ff.boundaries[0].holes
    assert str(hole.where) == "Schlaege.shp: record 1 (Teichwiese), ring 2"
    headlands = tuple(
        Ring(tuple(_utm_ring(h)), Where("t", feature=f"headland {k}"))
        for k, h in enumerate((HEADLAND_1, HEADLAND_2), start=1)
    )
    rows = tuple(Row(*_utm_ring([a, b]), where=Where("t", feature="row")) for a, b in ROWS)
    defn = dataclasses.replace(ff, headlands=headlands, rows=rows).definition()
    assert defn.no_go == (hole,)
    expected = _utm_ring([(x - X0, y - Y0) for x, y in pond[:-1]])
    _assert_zones(build_field(defn), [expected])


# --- the checks --------------------------------------------------------------------------------


def _checked(*zones: XY) -> Field:
    """A field with zones, through a GeoJSON file (zone k is feature k + 5)."""
    return build_field(parse_geojson(to_geojson(_field(*zones)), "f.geojson"))


@pytest.mark.parametrize(
    ("zones", "expected"),
    [
        (
            [POND, [(5.0, 40.0), (9.0, 44.0), (5.0, 40.0)]],
            "feature 7 (role obstacle): no-go zone 2 has 2 distinct vertices, at least 3 are "
            "needed",
        ),
        (
            [[(5.0, 40.0), (6.0, 41.0), (7.0, 42.0)]],
            "feature 6 (role obstacle): no-go zone 1 has no area (its vertices are collinear)",
        ),
        (
            [[(5.0, 20.0), (9.0, 24.0), (9.0, 20.0), (5.0, 24.0)]],
            "feature 6 (role obstacle): no-go zone 1 ring intersects itself",
        ),
        (
            [POND, [(18.0, 30.0), (22.0, 30.0), (22.0, 34.0), (18.0, 34.0)]],
            "feature 7 (role obstacle): no-go zone 2 lies partly outside the field and "
            "headlands (8.0 m² of it)",
        ),
        (
            [[(30.0, 30.0), (34.0, 30.0), (34.0, 34.0), (30.0, 34.0)]],
            "feature 6 (role obstacle): no-go zone 1 lies outside the field and headlands "
            "(none of its 16.0 m² is inside them)",
        ),
        (
            [POND, MAST, [(7.0, 22.0), (11.0, 22.0), (11.0, 26.0), (7.0, 26.0)]],
            "feature 8 (role obstacle): no-go zone 3 overlaps no-go zone 1 by 4.0 m²: give "
            "them as one zone",
        ),
    ],
)
def test_a_zone_that_cannot_be_is_refused_by_number(zones, expected):
    text = to_geojson(_field(*zones))
    assert _error(build_field, parse_geojson(text, "f.geojson")) == f"f.geojson: {expected}"


def test_a_crossing_zone_names_the_vertex_where_the_file_names_vertices():
    bow_tie = [(5.0, 20.0), (9.0, 24.0), (9.0, 20.0), (5.0, 24.0)]
    text = to_kml(_field(POND, bow_tie)).encode()
    assert _error(build_field, parse_kml(text, "f.kml")) == (
        "f.kml: placemark 7 (no-go zone 2), vertex 1: no-go zone 2 ring intersects itself"
    )


def test_a_zone_a_little_beyond_the_edge_or_touching_another_is_accepted():
    field = _checked(
        MAST,  # across the main field's edge into headland 1: the planner's call
        [(17.0, 40.0), (20.05, 40.0), (20.05, 44.0), (17.0, 44.0)],  # 5 cm out: survey noise
        POND,
        [(9.0, 20.0), (13.0, 20.0), (13.0, 24.0), (9.0, 24.0)],  # edge to edge with the pond
        [(12.95, 30.0), (15.0, 30.0), (15.0, 32.0), (12.95, 32.0)],
        [(10.0, 30.0), (13.0, 30.0), (13.0, 32.0), (10.0, 32.0)],  # into the last by 5 cm
    )
    assert len(field.no_go) == 6
    assert field.no_go[0].area == pytest.approx(1.0, rel=1e-3)


def test_zones_are_oriented_counter_clockwise_and_a_field_without_has_none():
    clockwise = _checked(POND[::-1])
    assert clockwise.no_go[0].exterior.is_ccw
    assert build_field(_field()).no_go == ()


def test_a_field_choice_counts_its_no_go_zones():
    assert str(FieldChoice(2, "Twee vijvers", 1.0, 2)) == (
        "   2        1.00 ha  Twee vijvers  (2 no-go zones)"
    )
    assert str(FieldChoice(3, "Geen", 1.0)) == "   3        1.00 ha  Geen"
