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
