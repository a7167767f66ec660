"""GeoJSON field files: both ways, and each error naming the file and the feature."""

from __future__ import annotations

import json
import math

import pytest

from rowpilot.field import FieldError, build_field
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.synthetic import FieldLayout, make_field


def _doc(defn=None) -> dict:
    return json.loads(to_geojson(defn or make_field(FieldLayout())))


def _err(doc) -> str:
    text = doc if isinstance(doc, str) else json.dumps(doc)
    with pytest.raises(FieldError) as exc:
        build_field(parse_geojson(text, "f.geojson"))
    return str(exc.value)


@pytest.mark.parametrize(
    "layout",
    [
        FieldLayout(),
        FieldLayout(lat_deg=-33.9, lon_deg=18.4, bearing_deg=123.0, skew1_deg=10, skew2_deg=-7),
    ],
)
def test_roundtrip(layout):
    defn = make_field(layout, "rt", working_width_m=1.5, first_turn="left", speed_mps=0.45)
    back = parse_geojson(to_geojson(defn), "rt.geojson")
    assert back.name == "rt" and back.settings == defn.settings
    for ring_a, ring_b in zip(
        (back.boundary, *back.headlands), (defn.boundary, *defn.headlands), strict=True
    ):
        # The written closing vertex is dropped on reading by build_field; compare the corners.
        for a, b in zip(ring_a.points, ring_b.points, strict=False):
            assert math.isclose(a.lat, b.lat, abs_tol=1e-9) and math.isclose(
                a.lon, b.lon, abs_tol=1e-9
            )
    assert abs(build_field(back).main.area - build_field(defn).main.area) < 1e-3


def test_written_document_is_standard_geojson():
    doc = _doc()
    assert doc["type"] == "FeatureCollection"
    roles = [f["properties"]["role"] for f in doc["features"]]
    assert roles == ["field", "headland", "headland", "row", "row"]
    ring = doc["features"][0]["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1]  # RFC 7946 rings are closed
    lon, lat = ring[0]
    assert 5.6 < lon < 5.7 and 51.9 < lat < 52.0  # [lon, lat] order


def test_invalid_json_names_the_line():
    assert (
        _err('{"type": "FeatureCollection",\n "features": [,]}')
        == "f.geojson:2: invalid JSON: Expecting value"
    )


def test_unknown_role_names_the_feature():
    doc = _doc()
    doc["features"][2]["properties"]["role"] = "hedland"
    assert _err(doc) == (
        "f.geojson: feature 3 (role hedland): properties.role must be one of field, headland, "
        "row, boundary, guidance, obstacle, not 'hedland'"
    )


def test_bad_number_and_range():
    doc = _doc()
    doc["features"][1]["geometry"]["coordinates"][0][2][0] = "5.66"
    assert _err(doc) == "f.geojson: feature 2 (role headland): longitude '5.66' is not a number"
    doc = _doc()
    doc["features"][0]["geometry"]["coordinates"][0][1][1] = -91.0
    assert (
        _err(doc) == "f.geojson: feature 1 (role field): latitude -91.0 is out of range [-90, 90]"
    )


def test_geometry_errors():
    doc = _doc()
    doc["features"][0]["geometry"]["coordinates"].append([[5.6612, 51.9877]])
    assert _err(doc) == (
        "f.geojson: feature 1 (role field), inner ring 1: "
        "no-go zone 1 has 1 distinct vertices, at least 3 are needed"
    )
    doc = _doc()
    del doc["features"][3]["geometry"]["coordinates"][1:]
    assert _err(doc).endswith(
        "feature 4 (role row): a row is its begin and end position (and, for a curve, the "
        "positions between), found 1 position"
    )
    doc = _doc()
    doc["features"][1]["geometry"]["type"] = "MultiPolygon"
    assert _err(doc).endswith(
        "feature 2 (role headland): role headland needs a Polygon geometry, not MultiPolygon"
    )
    doc = _doc()
    del doc["features"][0]
    assert _err(doc) == (
        'f.geojson: no field boundary in the file (a Polygon with properties.role "field", '
        "or without a role)"
    )
    doc = _doc()
    del doc["features"][2]
    assert _err(doc) == (
        "f.geojson: 1 polygon, 1 headland, 2 rows: this needs a second end headland "
        '(Polygons with properties.role "headland"); or remove the headlands and give '
        "--headland-width M to derive them"
    )


def test_geometric_rules_apply_to_geojson_too():
    doc = _doc()
    ring = doc["features"][0]["geometry"]["coordinates"][0]
    ring[1], ring[2] = ring[2], ring[1]
    assert _err(doc).endswith("feature 1 (role field): main field ring intersects itself")
    doc = _doc()
    doc["features"][0]["properties"]["working_width_m"] = -1.5
    assert (
        _err(doc) == "f.geojson: feature 1 (role field): working_width_m must be positive, got -1.5"
    )


def test_a_round_trip_keeps_the_rings_as_they_were():
    """GeoJSON closes its rings; reading one back must not add the closing vertex to the ring
    (stored fields are read back from GeoJSON every time the server starts)."""
    from pathlib import Path

    from rowpilot.field.geojson import parse_geojson, to_geojson
    from rowpilot.field.io import read_definition

    defn = read_definition(Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008")
    once = parse_geojson(to_geojson(defn), "once.geojson")
    twice = parse_geojson(to_geojson(once), "twice.geojson")
    assert len(once.boundary.points) == len(defn.boundary.points) == len(twice.boundary.points)
    assert [len(h.points) for h in twice.headlands] == [len(h.points) for h in defn.headlands]
    assert to_geojson(twice) == to_geojson(defn)
