"""Editing a stored field over the API, as the console does (a real server on loopback): the
editor's starting point in the field's detail, a live preview of the derived field, and the edit
stored as the next version, with runs keeping the version they drove."""

from __future__ import annotations

import pytest

from .test_field_import import _parcel_kml


@pytest.fixture
def parcel(server):
    files = {"files": ("noordkavel.kml", _parcel_kml(), "application/vnd.google-earth.kml+xml")}
    r = server.http.post(
        "/api/fields",
        files=files,
        data={"headland_width_m": "12", "row_bearing_deg": "0"},
        headers=server.auth,
    )
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _area(ring) -> float:
    return 0.5 * abs(
        sum(
            x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(ring, [*ring[1:], ring[0]], strict=True)
        )
    )


def test_the_detail_says_where_an_edit_starts(server, parcel):
    detail = server.http.get(f"/api/fields/{parcel}").json()
    assert (detail["version"], detail["lineage"]) == (1, parcel)
    edit = detail["edit"]
    assert edit["headland_width_m"] == 12.0 and edit["guidance"] is False
    assert len(edit["outline"]) == 4
    # The outline is the whole parcel, 30 m × 80 m as drawn (within the drawing's rounding).
    assert _area(edit["outline"]) == pytest.approx(30 * 80, rel=0.01)
    listed = {f["id"]: f for f in server.http.get("/api/fields").json()}
    assert (listed[parcel]["version"], listed[parcel]["lineage"]) == (1, parcel)


def test_a_preview_derives_the_edit_and_stores_nothing(server, parcel):
    start = server.http.get(f"/api/fields/{parcel}").json()
    stored = len(server.http.get("/api/fields").json())
    outline = start["edit"]["outline"]
    # Drag the north-east corner 6 m east: a trapezoid, wider in the north.
    k = max(range(4), key=lambda i: outline[i][0] + outline[i][1])
    dragged = [list(p) for p in outline]
    dragged[k][0] += 6.0
    body = {"outline": dragged, "headland_width_m": 12.0}
    r = server.http.post(f"/api/fields/{parcel}/preview", json=body, headers=server.auth)
    assert r.status_code == 200, r.text
    preview = r.json()
    assert preview["summary"]["main_area_m2"] > start["summary"]["main_area_m2"]
    assert _area(preview["edit"]["outline"]) == pytest.approx(_area(dragged), rel=1e-6)
    # Drawn in the frame of the field it edits, so the console overlays the two.
    for key in ("lat0_deg", "lon0_deg", "x0_m", "y0_m"):
        assert preview["frame"][key] == start["frame"][key]
    wider = server.http.post(
        f"/api/fields/{parcel}/preview",
        json={**body, "headland_width_m": 16.0},
        headers=server.auth,
    ).json()
    assert wider["summary"]["main_area_m2"] < preview["summary"]["main_area_m2"]
    assert len(server.http.get("/api/fields").json()) == stored  # nothing stored
    r = server.http.post(
        f"/api/fields/{parcel}/preview",
        json={**body, "headland_width_m": 6.0},
        headers=server.auth,
    )
    assert r.status_code == 422
    assert "a headland of 6 m is too shallow for the robot's turns" in r.json()["detail"]
    r = server.http.post(f"/api/fields/{parcel}/preview", json=body)
    assert r.status_code == 401
    r = server.http.post("/api/fields/999/preview", json=body, headers=server.auth)
    assert r.status_code == 404
    r = server.http.post(
        f"/api/fields/{parcel}/preview",
        json={"outline": dragged[:2], "headland_width_m": 12.0},
        headers=server.auth,
    )
    assert r.status_code == 422


def test_an_edit_is_stored_as_the_next_version_and_runs_keep_theirs(server, parcel):
    start = server.http.get(f"/api/fields/{parcel}").json()
    body = {"outline": start["edit"]["outline"], "headland_width_m": 14.0, "row_bearing_deg": 0.0}
    r = server.http.post(f"/api/fields/{parcel}/versions", json=body, headers=server.auth)
    assert r.status_code == 201, r.text
    v2 = r.json()
    assert (v2["name"], v2["version"], v2["lineage"]) == ("Noordkavel (v2)", 2, parcel)
    r = server.http.post(f"/api/fields/{v2['id']}/versions", json=body, headers=server.auth)
    assert r.status_code == 201, r.text
    assert (r.json()["name"], r.json()["version"]) == ("Noordkavel (v3)", 3)
    detail = server.http.get(f"/api/fields/{v2['id']}").json()
    assert detail["edit"]["headland_width_m"] == 14.0
    assert detail["summary"]["passes"] == v2["passes"]
    # The first version is untouched.
    assert server.http.get(f"/api/fields/{parcel}").json()["edit"]["headland_width_m"] == 12.0
    r = server.http.post(
        f"/api/fields/{parcel}/versions",
        json={**body, "name": "Noordkavel (v2)"},
        headers=server.auth,
    )
    assert r.status_code == 409
    r = server.http.post(f"/api/fields/{parcel}/versions", json=body)
    assert r.status_code == 401


def test_a_no_go_zone_drawn_in_an_edit_is_worked_round_in_cells(server, parcel):
    import math

    outline = [[0.0, 0.0], [64.0, 0.0], [64.0, 90.0], [0.0, 90.0]]
    pond = [
        [32 + 4 * math.cos(k * math.pi / 12), 45 + 4 * math.sin(k * math.pi / 12)]
        for k in range(24)
    ]
    body = {"outline": outline, "headland_width_m": 12.0, "row_bearing_deg": 0.0, "no_go": [pond]}
    r = server.http.post(f"/api/fields/{parcel}/preview", json=body, headers=server.auth)
    assert r.status_code == 200, r.text
    preview = r.json()
    assert preview["summary"]["cells"] == 4
    assert len(preview["frame"]["no_go"]) == 1 and len(preview["edit"]["no_go"]) == 1
    assert len(preview["frame"]["headlands"]) == 3  # the ends, and round the pond
    transits = [p for p in preview["pass_plan"] if p["transit"]]
    assert len(transits) == 2
    assert {p["cell"] for p in preview["pass_plan"]} == {0, 1, 2, 3}
    without = server.http.post(
        f"/api/fields/{parcel}/preview", json={**body, "no_go": []}, headers=server.auth
    ).json()
    assert without["summary"]["cells"] == 1 and without["frame"]["no_go"] == []
    r = server.http.post(f"/api/fields/{parcel}/versions", json=body, headers=server.auth)
    assert r.status_code == 201, r.text
    stored = server.http.get(f"/api/fields/{r.json()['id']}").json()
    assert stored["summary"]["cells"] == 4 and len(stored["frame"]["no_go"]) == 1
    # A zone of two vertices is no ring.
    r = server.http.post(
        f"/api/fields/{parcel}/preview", json={**body, "no_go": [pond[:2]]}, headers=server.auth
    )
    assert r.status_code == 422


def test_an_edited_derived_field_leaves_no_sliver_between_its_field_and_headlands(server):
    # The console's edit of issue 12's parcel (its north-east corner 6 m north, 14 m headlands,
    # the rows' bearing kept): the headlands meet the main field's side at a vertex a few µm
    # off its edge (a T-junction after the WGS84 round trip). The hairline hole that leaves in
    # field ∪ headlands must not count as outside: the route check found turn 17 and pass 18
    # "clearing only 0.04 m" there, beside a side with metres of headland.
    files = {"files": ("noordkavel.kml", _parcel_kml(), "application/vnd.google-earth.kml+xml")}
    r = server.http.post(
        "/api/fields", files=files, data={"headland_width_m": "12"}, headers=server.auth
    )
    assert r.status_code == 201, r.text
    v1 = r.json()["id"]
    outline = server.http.get(f"/api/fields/{v1}").json()["edit"]["outline"]
    ne = max(range(len(outline)), key=lambda i: outline[i][0] + outline[i][1])
    outline[ne][1] += 6.0
    r = server.http.post(
        f"/api/fields/{v1}/versions",
        json={"outline": outline, "headland_width_m": 14.0, "row_bearing_deg": None},
        headers=server.auth,
    )
    assert r.status_code == 201, r.text
    v2 = r.json()["id"]
    for turn in ("left", "right"):
        route = server.http.get(f"/api/fields/{v2}/route", params={"first_turn": turn}).json()
        assert route["fits"], route["line"]
        smallest = route["stretches"][route["smallest"]]
        # Beside the outer passes lie the headlands' side strips: metres of room.
        assert smallest["clearance_m"] > 1.0, route["line"]


def test_an_edit_with_a_vertex_far_beyond_any_field_is_a_422_that_names_it(server, parcel):
    # Found by the schema fuzzer: a zone with a vertex at 1.7e308 m made a 500 (GEOS met an
    # infinity); within the request's bounds, a zone 150 km away reaches the derivation.
    outline = server.http.get(f"/api/fields/{parcel}").json()["edit"]["outline"]
    body = {
        "outline": outline,
        "headland_width_m": 12.0,
        "no_go": [[[1.7e308, 1.0], [0, 1], [1, 0]]],
    }
    r = server.http.post(f"/api/fields/{parcel}/versions", json=body, headers=server.auth)
    assert r.status_code == 422 and "no_go" in r.text, r.text
    stored = len(server.http.get("/api/fields").json())
    far = [
        [[5.0, 5.0], [6.0, 5.0], [5.0, 6.0]],
        [[99_000.0, 99_000.0], [99_001.0, 99_000.0], [99_000.0, 99_001.0]],
    ]
    r = server.http.post(
        f"/api/fields/{parcel}/versions",
        json={**body, "no_go": far},
        headers=server.auth,
    )
    assert r.status_code == 422, r.text
    assert "no-go zone 2" in r.json()["detail"] and "100 km or more" in r.json()["detail"]
    assert len(server.http.get("/api/fields").json()) == stored  # nothing half-written
