"""A run's worked area (``GET /api/runs/{id}/coverage``): the live loop drives a pass on the
embedded simulator, its samples go through the batched writer into SQLite, and the coverage is
made from them in the worker's read — from the GNSS-measured poses and the simulator's truth."""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path

import pytest

from rowpilot.api import reads
from rowpilot.field.geojson import to_geojson
from rowpilot.field.io import load_field
from rowpilot.live import ControlLoop
from rowpilot.runs.store import RunStore, RunWriter
from rowpilot.vehicle.hitch import HITCH_DOWN_TOLERANCE_M, lowering_s
from rowpilot.vehicle.params import VehicleParams

from .test_missions import _simulator

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"


def test_a_pass_driven_live_is_worked_from_where_it_starts_to_the_field_edge(tmp_path):
    field = load_field(EXAMPLE)
    db = tmp_path / "runs.sqlite"
    store, writer = RunStore(db), RunWriter(db)
    loop = ControlLoop(field, robot_factory=_simulator, store=store, writer=writer)
    speed = 0.8
    try:
        field_id = store.add_field(field.definition.name, to_geojson(field.definition))
        run_id = store.create_run(field_id, {"first_turn": None, "passes": 1}, 1.78e9)
        loop.start_run(run_id, field_id, field, None, speed, 1)
        for _ in range(2000):  # 200 s at most: the pass takes about 70 s
            loop.heartbeat()
            loop.tick()
            if loop.run is None:
                break
        assert loop.run is None, "the one-pass run ended by itself"
        writer.flush(10.0)
    finally:
        loop.stop()
        writer.close()
    assert store.get_run(run_id)["status"] == "completed"
    got = reads.run_coverage(str(db), run_id)
    rows = store.samples(run_id)
    store.close()
    cov = json.loads(got)
    assert cov["run_id"] == run_id and len(cov["passes"]) == 1
    target = cov["target_area_m2"]
    assert target == pytest.approx(cov["passes"][0]["target_area_m2"])
    # The run begins with the hitch up, the hoe 5 cm before the field's edge: the robot stands
    # the 4 s the hitch takes to come down, then works the pass from the edge to the far edge.
    for figs in (cov, cov["true"]):
        assert figs["gaps"]["features"] == [], figs["gaps"]["features"]
        assert figs["fraction"] >= 0.995, figs["fraction"]
    assert rows[0]["hitch_m"] == pytest.approx(VehicleParams().hitch_max_m, abs=0.02)
    below = VehicleParams().hitch_min_m + HITCH_DOWN_TOLERANCE_M
    first_down = next(r for r in rows if r["hitch_m"] is not None and r["hitch_m"] <= below)
    assert first_down["t"] - rows[0]["t"] == pytest.approx(lowering_s(VehicleParams()), abs=0.5)
    assert math.hypot(first_down["x"] - rows[0]["x"], first_down["y"] - rows[0]["y"]) < 0.05
    # The field's coverage over its one run: the same worked area, against all its passes; the
    # passes the run did not reach are not missed, so the field has no gap either.
    whole = json.loads(reads.field_coverage(str(db), field_id))
    assert whole["run_ids"] == [run_id]
    # (a little more: what the hoe swept beyond its pass's strip lies in the next pass's)
    assert cov["worked_area_m2"] <= whole["worked_area_m2"] < cov["worked_area_m2"] * 1.01
    assert whole["target_area_m2"] > 5 * target
    assert whole["gaps"]["features"] == [], whole["gaps"]["features"]
    # "Finish this field": the passes left are the other five; a run finishing it begins at
    # the second pass, the simulator's robot put at its start.
    assert reads.passes_left(str(db), field_id, None) == (1, 5, 0.0)
    # The ISO 11783-10 TimeLog: one record per located sample, the work state from the hitch.
    data = reads.exported(str(db), run_id, "isoxml.zip")
    records = zipfile.ZipFile(io.BytesIO(data)).read("TASKDATA/TLG00001.BIN")
    located = [r for r in rows if r["x"] is not None]
    size = 4 + 2 + 4 + 4 + 1 + 1 + 2 * 5  # time, date, north, east, status, count, 2 values
    assert len(records) == size * len(located)
    states = [records[k * size + 17] for k in range(len(located))]  # after the first index
    below = VehicleParams().hitch_min_m + HITCH_DOWN_TOLERANCE_M
    down = [r["hitch_m"] is not None and r["hitch_m"] <= below for r in located]
    assert states.count(1) == sum(down) > 0.8 * len(located)


def test_the_coverage_route(server):
    assert server.http.get("/api/runs/999/coverage").status_code == 404
    fid = server.http.get("/api/fields").json()[0]["id"]
    r = server.http.post("/api/runs", json={"field_id": fid, "passes": 1}, headers=server.auth)
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
    cov = server.http.get(f"/api/runs/{run_id}/coverage")
    assert cov.status_code == 200, cov.text
    body = cov.json()
    assert body["run_id"] == run_id and body["target_area_m2"] > 50.0
    assert 0.0 <= body["fraction"] < 0.2  # stopped at once: next to nothing worked
    assert body["gaps"]["type"] == "FeatureCollection" and body["passes"][0]["index"] == 0
    # Finishing the field (next to nothing worked): from its first pass.
    r = server.http.post(
        "/api/runs", json={"field_id": fid, "finish": True, "passes": 2}, headers=server.auth
    )
    assert r.status_code == 201, r.text
    finish = r.json()["id"]
    server.http.post(f"/api/runs/{finish}/stop", headers=server.auth)
    st = server.http.get(f"/api/runs/{finish}").json()["settings"]
    assert st["first_pass"] == 1 and st["passes"] == 2
    # Stopped at once: nothing gone past, nothing missed.
    assert body["gaps"]["features"] == []
    field = server.http.get(f"/api/fields/{fid}/coverage")
    assert field.status_code == 200, field.text
    assert (
        run_id in field.json()["run_ids"]
        and field.json()["target_area_m2"] > body["target_area_m2"]
    )
    assert server.http.get("/api/fields/999/coverage").status_code == 404
    geo = server.http.get(f"/api/runs/{run_id}/export.worked.geojson")
    assert geo.status_code == 200 and geo.headers["content-type"] == "application/json"
    assert "run-" in geo.headers["content-disposition"]
    assert all(f["properties"]["run_id"] == run_id for f in geo.json()["features"])
    for kind, inside in (
        ("worked.shp.zip", f"run-{run_id}-worked.shp"),
        ("isoxml.zip", "TASKDATA/TASKDATA.XML"),
    ):
        r = server.http.get(f"/api/runs/{run_id}/export.{kind}")
        assert r.status_code == 200 and r.headers["content-type"] == "application/zip", kind
        assert inside in zipfile.ZipFile(io.BytesIO(r.content)).namelist()
        missing = server.http.get(f"/api/runs/999/export.{kind}")
        assert missing.status_code == 404 and "no run 999" in missing.json()["detail"]


def test_finishing_a_field_drives_its_first_unworked_stretch_and_no_worked_pass_again():
    worked, half, none = 1.0, 0.6, 0.0
    assert reads.first_unworked([worked, none, worked, worked, half, none]) == (1, 1)
    assert reads.first_unworked([worked, worked, worked, worked, half, none]) == (4, 5)
    assert reads.first_unworked([none, none, worked]) == (0, 1)
    assert reads.first_unworked([worked, 0.985, worked]) is None  # 98 % counts as worked
    assert reads.first_unworked([]) is None
