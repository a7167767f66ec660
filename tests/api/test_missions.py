"""Missions on the live loop and through the API: the mission chosen when a run starts, the row
camera on the embedded simulator (worker thread), the mapped rows stored with the run through
the batched writer, sent as events and exported as GeoJSON."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from rowpilot.field.io import load_field
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.live import ControlError, ControlLoop
from rowpilot.runs.export import mapped_rows_geojson
from rowpilot.runs.store import RunStore, RunWriter
from rowpilot.sensors.gnss_sim import default_gnss
from rowpilot.sim.robot import SimPlatform, SimRobot
from rowpilot.vehicle.params import VehicleParams

from .conftest import Heartbeat

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"


def _simulator(frame: FieldFrame, pose: Pose) -> SimRobot:
    """The embedded simulator called directly (what ``serve --can direct`` chooses)."""
    return SimRobot(SimPlatform(VehicleParams(), frame, default_gnss(), pose))


def test_the_live_loop_maps_rows_into_the_store(tmp_path):
    field = load_field(EXAMPLE)
    db = tmp_path / "runs.sqlite"
    store = RunStore(db)
    writer = RunWriter(db)
    published: list[dict] = []
    loop = ControlLoop(
        field,
        robot_factory=_simulator,
        store=store,
        writer=writer,
        publish=published.append,
        vision="geometric",
    )
    try:
        run_id = store.create_run(None, {"mission": "map-rows"}, 0.0)
        loop.start_run(run_id, 1, field, None, 0.5, 1, mission="map-rows")
        assert loop.robot.row_camera is loop.row_camera is not None
        for _ in range(100):  # 10 s
            loop.heartbeat()
            loop.tick()
            time.sleep(0.002)  # lets the camera's worker thread finish its image
        frame = loop.last_frame
        assert frame["mission"] == "map-rows" and frame["vision"]["images"] > 30
        assert frame["behaviours"]["FollowRow"] == {"released": True, "suppressed": True}
        assert frame["transmitted"] == "FollowPath"  # the paper's mission: GPS drives
        events = [f for f in published if f.get("kind") == "mapped_rows"]
        assert events and all(e["type"] == "event" for e in events)
        points = [p for e in events for p in e["data"]["points"]]
        assert len(points) == loop.run.mapped_points > 40
        assert events[0]["data"]["pass"] == 1
        loop.stop_run()
    finally:
        loop.stop()
        writer.close()
    assert loop.row_camera is None  # the camera goes with the run
    rows = store.mapped_rows(run_id)
    assert len(rows) == len(points) and all(r["lat"] is not None for r in rows)
    assert [[r["x"], r["y"]] for r in rows] == points
    run = store.get_run(run_id)
    assert run["stats"]["vision"]["mapped_points"] == len(points)
    # mapped rows are not stored as events: they have their table
    assert not [e for e in store.events(run_id) if e["kind"] == "mapped_rows"]
    line, points = mapped_rows_geojson(store, run_id)["features"]
    assert line["geometry"]["type"] == "LineString" and line["properties"]["pass"] == 1
    assert points["properties"]["feature"] == "mapped_row_points"
    assert points["properties"]["points"] == len(rows)
    json.dumps(line, allow_nan=False)
    store.close()


def test_an_unknown_mission_is_refused():
    field = load_field(EXAMPLE)
    loop = ControlLoop(field, robot_factory=_simulator)
    with pytest.raises(ControlError, match="unknown mission"):
        loop.start_run(1, 1, field, None, 0.3, mission="camera-only")  # type: ignore[arg-type]


def _frames_until(server, ws, pred, timeout: float) -> list[dict]:
    seen: list[dict] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        seen.append(msg)
        if pred(msg):
            return seen
    raise AssertionError("timed out")


def test_a_map_rows_run_through_the_api(server):
    with Heartbeat(server), server.ws() as ws:
        r = server.http.post(
            "/api/runs",
            json={"field_id": 1, "speed_mps": 0.5, "mission": "map-rows"},
            headers=server.auth,
        )
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        seen = _frames_until(
            server, ws, lambda m: m["type"] == "event" and m["kind"] == "mapped_rows", 10.0
        )
        frames = [m for m in seen if m["type"] == "telemetry" and m["run_id"] == run_id]
        assert frames[-1]["mission"] == "map-rows" and frames[-1]["vision"] is not None
        event = seen[-1]
        assert event["behaviour"] == "FollowRow" and len(event["data"]["points"]) >= 2
        assert all(len(p) == 2 for p in event["data"]["points"])
        # Mapping on until a few more positions are in (the robot stands at the start while
        # the hoe goes down: images then come slowly).
        mapped = [len(event["data"]["points"])]
        _frames_until(
            server,
            ws,
            lambda m: (
                m["type"] == "event"
                and m["kind"] == "mapped_rows"
                and mapped.append(len(m["data"]["points"])) is None
                and sum(mapped) >= 6
            ),
            20.0,
        )
        assert server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth).status_code == 200
    run = server.http.get(f"/api/runs/{run_id}").json()
    assert run["settings"]["mission"] == "map-rows"
    rows = server.http.get(f"/api/runs/{run_id}/export.rows.geojson")
    assert rows.status_code == 200
    line, points = rows.json()["features"]
    assert line["properties"]["feature"] == "mapped_row" and line["properties"]["points"] >= 4
    assert points["geometry"]["type"] == "MultiPoint"
    assert server.http.get("/api/runs/999/export.rows.geojson").status_code == 404


def test_a_follow_rows_run_hands_the_passes_to_follow_row(server):
    with Heartbeat(server), server.ws() as ws:
        r = server.http.post(
            "/api/runs",
            json={"field_id": 1, "speed_mps": 1.0, "mission": "follow-rows"},
            headers=server.auth,
        )
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        seen = _frames_until(
            server, ws, lambda m: m["type"] == "telemetry" and m["transmitted"] == "FollowRow", 15.0
        )
        last = seen[-1]
        assert last["vision"]["row_fitted"] and last["vision"]["line"] is not None
        assert last["behaviours"]["FollowPath"]["suppressed"] is True
        # The real detector's mounting is refined online and shown: the simulated camera is
        # mounted as its camera.toml says, so what it looks through stays the paper's camera.
        mounting = last["vision"]["mounting"]
        assert mounting["tilt_deg"] == pytest.approx(37.0, abs=0.5), mounting
        assert mounting["roll_deg"] == pytest.approx(0.0, abs=0.5), mounting
        assert mounting["height_m"] == pytest.approx(0.9, abs=0.015), mounting
        assert mounting["failed"] == 0 and mounting["adopted"] <= mounting["estimates"]
        server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
    assert server.http.get(f"/api/runs/{run_id}").json()["settings"]["mission"] == "follow-rows"


def test_a_run_without_a_mission_is_a_gps_run_and_a_bad_mission_is_422(server):
    r = server.http.post(
        "/api/runs", json={"field_id": 1, "mission": "vision"}, headers=server.auth
    )
    assert r.status_code == 422
    r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
    assert r.status_code == 201
    run_id = r.json()["id"]
    time.sleep(0.3)
    frame = server.http.get("/api/state").json()
    assert frame["mission"] == "gps" and frame["vision"] is None
    server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
    assert server.http.get(f"/api/runs/{run_id}").json()["settings"]["mission"] == "gps"
    rows = server.http.get(f"/api/runs/{run_id}/export.rows.geojson").json()
    assert rows == {"type": "FeatureCollection", "features": []}


def test_a_run_started_after_the_robot_stood_elsewhere_sees_it_where_it_was_put():
    # Starting a run puts the simulated robot at the first pass: the GNSS readings measured
    # before, still on their way, must not tell navigation it is where it stood (StopOutsideField
    # fired on the first tick and ended the run at once).
    field = load_field(EXAMPLE)
    loop = ControlLoop(field, robot_factory=_simulator)
    for _ in range(20):
        loop.tick()
    loop.place_robot(Pose(5.0, 30.0, 0.0))
    for _ in range(20):
        loop.tick()
    loop.start_run(1, 1, field, "right", 1.0)
    transmitted = []
    for _ in range(15):
        loop.heartbeat()
        transmitted.append(loop.tick()["transmitted"])
    assert "StopOutsideField" not in transmitted
    assert transmitted[-10:] == ["FollowPath"] * 10
    assert loop.run is not None and loop.run.status == "running"
