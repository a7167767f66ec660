"""POST /api/fields with a file that holds several fields: the answer lists them and says how to
pick one; the form field ``feature`` picks one (a real server on loopback)."""

from __future__ import annotations

import json

from rowpilot.field.geojson import to_geojson
from rowpilot.field.io import read_definition

from .conftest import REPO


def _register() -> bytes:
    """The example field as GeoJSON, and a second parcel beside it without a role (as a farm
    register lists its parcels)."""
    doc = json.loads(to_geojson(read_definition(REPO / "fields" / "wageningen-2008")))
    lon, lat = 5.6700, 51.9900
    doc["features"].append(
        {
            "type": "Feature",
            "properties": {"name": "Wei achter"},
            "geometry": {
                "type": "Polygon",
                "coordinates": [
                    [[lon, lat], [lon + 0.001, lat], [lon + 0.001, lat + 0.001], [lon, lat]]
                ],
            },
        }
    )
    return json.dumps(doc).encode()


def test_several_fields_are_listed_and_one_is_picked_by_number_or_name(server):
    files = {"files": ("register.geojson", _register(), "application/geo+json")}
    r = server.http.post("/api/fields", files=files, data={"name": "picked"}, headers=server.auth)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail.startswith(
        "register.geojson: 2 fields in the file: send the form field feature=N|NAME (1 "
    )
    assert "ha wageningen-2008" in detail and "ha Wei achter" in detail
    choices = r.json()["choices"]  # to pick on a map: number, name, area, outline
    assert [(c["index"], c["name"], c["inner_rings"]) for c in choices] == [
        (1, "wageningen-2008", 0),
        (2, "Wei achter", 0),
    ]
    assert choices[1]["outline"][0] == [5.67, 51.99] and len(choices[1]["outline"]) == 3
    assert 0.0 < choices[1]["area_ha"] < choices[0]["area_ha"] + 10
    r = server.http.post(
        "/api/fields", files=files, data={"name": "picked", "feature": "1"}, headers=server.auth
    )
    assert r.status_code == 201, r.text
    assert r.json()["name"] == "picked" and r.json()["passes"] == 6
    r = server.http.post(
        "/api/fields",
        files=files,
        data={"name": "by name", "feature": "wageningen-2008"},
        headers=server.auth,
    )
    assert r.status_code == 201, r.text
    r = server.http.post("/api/fields", files=files, data={"feature": "9"}, headers=server.auth)
    assert r.status_code == 422
    assert "no field 9 in the file (they are numbered 1 to 2)" in r.json()["detail"]


def _parcel_kml() -> bytes:
    """A 30 m × 80 m parcel as Google Earth saves a drawn polygon (no headlands, no rows)."""
    lon, lat = 5.7000, 52.5200
    dlon, dlat = 30 / 67_800.0, 80 / 111_250.0
    ring = [(lon, lat), (lon + dlon, lat), (lon + dlon, lat + dlat), (lon, lat + dlat), (lon, lat)]
    coords = " ".join(f"{x:.8f},{y:.8f},0" for x, y in ring)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><name>Mijn plaatsen</name>
<Placemark><name>Noordkavel</name><Polygon><tessellate>1</tessellate><outerBoundaryIs>
<LinearRing><coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon>
</Placemark></Document></kml>""".encode()


def test_a_boundary_alone_is_imported_with_a_headland_width(server):
    files = {"files": ("noordkavel.kml", _parcel_kml(), "application/vnd.google-earth.kml+xml")}
    r = server.http.post("/api/fields", files=files, headers=server.auth)
    assert r.status_code == 422
    assert r.json()["detail"] == (
        "noordkavel.kml: 1 polygon, no headlands, no rows: give the form field headland_width_m "
        "(and row_bearing_deg, or a guidance line) to derive them"
    )
    r = server.http.post(
        "/api/fields", files=files, data={"row_bearing_deg": "0"}, headers=server.auth
    )
    assert r.status_code == 422
    assert r.json()["detail"] == (
        "row_bearing_deg sets the rows of a derived field: send headland_width_m too"
    )
    r = server.http.post(
        "/api/fields",
        files=files,
        data={"headland_width_m": "12", "row_bearing_deg": "0"},
        headers=server.auth,
    )
    assert r.status_code == 201, r.text
    created = r.json()
    assert created["name"] == "Noordkavel"
    detail = server.http.get(f"/api/fields/{created['id']}").json()
    assert detail["summary"]["headlands"] == {
        "layout": "end headlands",
        "headland_width_m": 12.0,
        "row_bearing_deg": detail["summary"]["headlands"]["row_bearing_deg"],
        "direction_from": "row bearing",
    }
    assert abs(detail["summary"]["headlands"]["row_bearing_deg"] % 360.0) < 1e-3
    assert created["passes"] == detail["summary"]["passes"] == len(detail["pass_plan"]) >= 10
    r = server.http.post(
        "/api/fields",
        files=files,
        data={"name": "shallow", "headland_width_m": "4"},
        headers=server.auth,
    )
    assert r.status_code == 422
    assert "a headland of 4 m is too shallow for the robot's turns" in r.json()["detail"]
    r = server.http.post(
        "/api/fields",
        files=files,
        data={"name": "x", "headland_width_m": "-3"},
        headers=server.auth,
    )
    assert r.status_code == 422  # the form's own bounds
