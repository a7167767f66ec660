"""A run started with a boundary margin (a real server on loopback): stored with the run, in the
field's summary, refused out of range."""

from __future__ import annotations


def test_a_run_keeps_the_boundary_margin_it_was_started_with(server):
    detail = server.http.get("/api/fields/1").json()
    assert detail["summary"]["boundary_margin_m"] == 0.3  # the example field's field.toml
    for body, margin in (({}, 0.3), ({"boundary_margin_m": 0.5}, 0.5)):
        r = server.http.post("/api/runs", json={"field_id": 1, **body}, headers=server.auth)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        got = server.http.get(f"/api/runs/{run_id}").json()
        assert got["settings"]["boundary_margin_m"] == margin
        server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
    r = server.http.post(
        "/api/runs", json={"field_id": 1, "boundary_margin_m": 2.5}, headers=server.auth
    )
    assert r.status_code == 422
    assert "boundary_margin_m" in r.text
