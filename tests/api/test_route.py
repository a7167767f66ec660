"""The route check through the API (a real server on loopback): GET /api/fields/{id}/route for
the console, and POST /api/runs refusing a route that does not fit unless the operator overrides
it — the override stored with the run and logged as its event."""

from __future__ import annotations

import time

import pytest

from rowpilot.field.geojson import to_geojson
from rowpilot.field.synthetic import EDGE_ROWS, FieldLayout, make_field

#: Issue 13's field: 24 m × 50 m, rows at 37°, headland boundaries skewed 8°, south of the
#: equator, the first row 0.75 m from the edge (the robot sticks out 12.5 cm on pass 1).
ISSUE_13 = EDGE_ROWS


def _upload(server, layout: FieldLayout, name: str) -> int:  # type: ignore[no-untyped-def]
    body = to_geojson(make_field(layout, name)).encode()
    files = {"files": (f"{name}.geojson", body, "application/geo+json")}
    r = server.http.post("/api/fields", files=files, headers=server.auth)
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def test_the_example_fields_route_fits_stretch_by_stretch(server):
    r = server.http.get("/api/fields/1/route")
    assert r.status_code == 200, r.text
    got = r.json()
    assert got["fits"] is True and got["misfits"] == []
    assert got["line"].startswith("route: fits, smallest clearance ")
    assert (got["field_id"], got["first_turn"], got["generator"]) == (1, "right", "auto")
    # The field's own margin (field.toml: nothing bounds it), as a run would start with.
    assert got["margin_m"] == 0.3 and got["speed_mps"] == 0.3 and got["pass_count"] == 6
    stretches = got["stretches"]
    assert [s["label"] for s in stretches[:3]] == ["pass 1", "turn 1", "pass 2"]
    assert len(stretches) == 11
    smallest = stretches[got["smallest"]]
    assert smallest["clearance_m"] == min(s["clearance_m"] for s in stretches)
    assert got["line"].endswith(f"at {smallest['label']}")
    turn = stretches[1]
    assert set(turn) == {
        "kind", "index", "label", "turn_type", "headland", "clearance_m", "contour_clearance_m",
        "at", "along_m", "allowance_m", "length_m", "time_s", "depth_m", "fits", "problem",
        "words", "outline",
    }  # fmt: skip
    assert turn["kind"] == "turn" and turn["index"] == 0 and turn["headland"] == 2
    assert turn["clearance_m"] == pytest.approx(turn["contour_clearance_m"] - turn["allowance_m"])
    assert turn["depth_m"] > 0.0 and turn["words"] is None and len(turn["outline"]) >= 4
    assert stretches[0]["depth_m"] is None and stretches[0]["turn_type"] is None


def test_a_field_surveyed_as_the_paper_did_is_refused_then_started_over_the_override(server):
    field_id = _upload(server, ISSUE_13, "lote-13")
    route = server.http.get(f"/api/fields/{field_id}/route").json()
    assert route["fits"] is False
    first = route["stretches"][0]
    assert first["label"] == "pass 1" and first["fits"] is False
    assert first["contour_clearance_m"] == pytest.approx(-0.125, abs=0.01)
    assert first["words"].startswith("pass 1 sticks out 0.13 m at (")
    assert route["misfits"][0] == 0
    # The same with the paper's remedy, a boundary margin.
    grown = server.http.get(f"/api/fields/{field_id}/route", params={"boundary_margin_m": 0.3})
    assert grown.json()["stretches"][0]["fits"] is True and grown.json()["margin_m"] == 0.3

    runs_before = len(server.http.get("/api/runs").json())
    r = server.http.post("/api/runs", json={"field_id": field_id}, headers=server.auth)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert set(r.json()) == {"detail"}
    assert detail == "route does not fit: " + route["line"].removeprefix("route: does not fit: ")
    assert detail.startswith("route does not fit: pass 1 sticks out 0.13 m at (")
    assert len(server.http.get("/api/runs").json()) == runs_before  # no run was created
    # allow_misfit is a strict boolean, like every request key.
    bad = server.http.post(
        "/api/runs", json={"field_id": field_id, "allow_misfit": "yes"}, headers=server.auth
    )
    assert bad.status_code == 422 and "allow_misfit" in bad.json()["detail"]

    r = server.http.post(
        "/api/runs", json={"field_id": field_id, "allow_misfit": True}, headers=server.auth
    )
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    got = server.http.get(f"/api/runs/{run_id}").json()
    assert got["settings"]["allow_misfit"] is True
    assert got["settings"]["route_misfit"] == detail.removeprefix("route does not fit: ")
    deadline = time.monotonic() + 10
    while True:
        events = server.http.get(f"/api/runs/{run_id}/events").json()
        logged = [e for e in events if e["kind"] == "mode" and "allow_misfit" in e["reason"]]
        if logged or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert logged, events
    assert logged[0]["reason"] == (
        "run started over a route that does not fit (allow_misfit): "
        + detail.removeprefix("route does not fit: ")
    )
    assert logged[0]["data"] == {"allow_misfit": True, "route": got["settings"]["route_misfit"]}
    server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)

    # With the margin the route fits: the run starts, nothing overridden.
    r = server.http.post(
        "/api/runs", json={"field_id": field_id, "boundary_margin_m": 0.3}, headers=server.auth
    )
    assert r.status_code == 201, r.text
    settings = server.http.get(f"/api/runs/{r.json()['id']}").json()["settings"]
    assert settings["allow_misfit"] is False and settings["route_misfit"] is None
    server.http.post(f"/api/runs/{r.json()['id']}/stop", headers=server.auth)


def test_a_first_turn_towards_the_outside_is_refused_naming_pass_2(server):
    r = server.http.post(
        "/api/runs", json={"field_id": 1, "first_turn": "left"}, headers=server.auth
    )
    assert r.status_code == 422
    assert "; pass 2 sticks out " in r.json()["detail"]


def test_the_first_turn_preview_warns_from_the_route_check(server):
    field_id = _upload(server, ISSUE_13, "lote-13-preview")
    plan = server.http.get(f"/api/fields/{field_id}/first-turn").json()
    assert plan["warning"].startswith(
        "the route to the first turn does not fit: pass 1 sticks out 0.13 m at ("
    )
    assert plan["warning"].endswith(": StopOutsideField will stop the robot")


def test_route_parameters_are_checked(server):
    assert server.http.get("/api/fields/99/route").status_code == 404
    for params in ({"speed_mps": 0}, {"boundary_margin_m": 2.5}, {"passes": 0}):
        r = server.http.get("/api/fields/1/route", params=params)
        assert r.status_code == 422, params
    r = server.http.get("/api/fields/1/route", params={"generator": "paper", "passes": 2})
    got = r.json()
    assert got["generator"] == "paper" and got["pass_count"] == 2
    assert [s["label"] for s in got["stretches"]] == ["pass 1", "turn 1", "pass 2"]
    assert got["stretches"][1]["turn_type"] == "paper"
