"""The server end to end on loopback: fields, runs, telemetry, e-stop, heartbeats, auth."""

from __future__ import annotations

import itertools
import json
import time

import pytest
from websockets.exceptions import InvalidStatus

from .conftest import REPO, TOKEN, Heartbeat, running_server

EXAMPLE = REPO / "fields" / "wageningen-2008"
FOLDER = ["field.txt", "headland1.txt", "headland2.txt", "path.txt", "field.toml"]


def _folder_files(**replace: str) -> list[tuple[str, tuple[str, bytes]]]:
    files = []
    for name in FOLDER:
        text = replace.get(name, (EXAMPLE / name).read_text())
        if text is not None:
            files.append(("files", (name, text.encode())))
    return files


def test_health_and_the_example_field(server):
    r = server.http.get("/api/health")
    assert r.status_code == 200 and r.json()["status"] == "ok"
    assert r.json()["control_rate_hz"] == 10.0
    fields = server.http.get("/api/fields").json()
    assert [f["name"] for f in fields] == ["wageningen-2008"]
    detail = server.http.get(f"/api/fields/{fields[0]['id']}").json()
    assert detail["summary"]["passes"] == 6 and len(detail["pass_plan"]) == 6
    assert detail["geojson"]["type"] == "FeatureCollection"
    assert len(detail["frame"]["headlands"]) == 2


def test_upload_a_folder_and_each_kind_of_file(server, tmp_path):
    r = server.http.post(
        "/api/fields", files=_folder_files(), data={"name": "copy"}, headers=server.auth
    )
    assert r.status_code == 201, r.text
    assert r.json()["passes"] == 6
    assert r.json()["name"] == "copy", "the upload's name wins over field.toml's"
    from rowpilot.field.io import read_definition, render

    defn = read_definition(EXAMPLE)
    for fname, fmt in (("f.geojson", "geojson"), ("f.kml", "kml"), ("TASKDATA.XML", "isoxml")):
        body = render(defn, fmt)
        assert isinstance(body, str)
        r = server.http.post(
            "/api/fields",
            files=[("files", (fname, body.encode()))],
            data={"name": fmt},
            headers=server.auth,
        )
        assert r.status_code == 201, (fname, r.text)
    assert len(server.http.get("/api/fields").json()) == 5
    fid = r.json()["id"]
    assert server.http.delete(f"/api/fields/{fid}", headers=server.auth).status_code == 204
    assert server.http.get(f"/api/fields/{fid}").status_code == 404


def test_a_field_name_taken_already_is_a_conflict_and_stores_nothing(server):
    from rowpilot.field.io import read_definition, render

    body = render(read_definition(EXAMPLE), "geojson")
    assert isinstance(body, str)
    before = server.http.get("/api/fields").json()
    r = server.http.post(
        "/api/fields", files=[("files", ("again.geojson", body.encode()))], headers=server.auth
    )
    assert r.status_code == 409
    assert r.json() == {
        "detail": "a field named 'wageningen-2008' exists already (id 1): give the new one "
        "another name, or delete the old one first"
    }
    assert server.http.get("/api/fields").json() == before


@pytest.mark.parametrize(
    "files, message",
    [
        (
            {"field.txt": "51.98x 5.66\n51.99 5.66\n51.99 5.67\n"},
            "field.txt:1: latitude '51.98x' is not a number",
        ),
        ({"headland2.txt": None}, "headland2.txt: file is missing"),
        (
            {"path.txt": "91.0 5.66\n51.98 5.66\n"},
            "path.txt:1: latitude 91.0 is out of range [-90, 90]",
        ),
        (
            {"field.toml": "working_width_m = -1.5\n"},
            "field.toml:1: working_width_m must be positive, got -1.5",
        ),
    ],
)
def test_folder_validation_errors_come_back_as_422_with_their_message(server, files, message):
    before = server.http.get("/api/fields").json()
    r = server.http.post("/api/fields", files=_folder_files(**files), headers=server.auth)
    assert r.status_code == 422
    assert r.json()["detail"].endswith(message)
    assert server.http.get("/api/fields").json() == before  # nothing stored


def test_file_validation_errors(server):
    cases = [
        (
            "f.geojson",
            b'{"type": "FeatureCollection",\n "features": [,]}',
            "f.geojson:2: invalid JSON",
        ),
        ("f.kml", b"<kml><Document>", "f.kml:1: malformed XML"),
        ("f.gpkg", b"xx", "unknown field format '.gpkg'"),
        ("headland.txt", b"1 2", "headland.txt: not a file of the field folder"),
    ]
    for fname, data, message in cases:
        r = server.http.post("/api/fields", files=[("files", (fname, data))], headers=server.auth)
        assert r.status_code == 422, fname
        assert message in r.json()["detail"], (fname, r.json())


def test_control_calls_need_the_operator_token(server):
    calls = [
        ("post", "/api/runs", {"field_id": 1}),
        ("post", "/api/runs/1/stop", None),
        ("post", "/api/runs/1/pause", None),
        ("post", "/api/control/drive", {"speed_mps": 0.2, "steer_rad": 0.0}),
        ("post", "/api/heartbeat", None),
        ("post", "/api/estop/reset", None),
        ("post", "/api/surveys", {"name": "s"}),
        ("delete", "/api/fields/1", None),
    ]
    for method, path, body in calls:
        r = server.http.request(method, path, json=body)
        assert r.status_code == 401, path
        assert "operator token required" in r.json()["detail"]
        r = server.http.request(method, path, json=body, headers={"Authorization": "Bearer wrong"})
        assert r.status_code == 401, path
    r = server.http.post("/api/fields", files=_folder_files())
    assert r.status_code == 401


def test_strict_request_bodies(server):
    for body, words in (
        ({"field_id": 1, "speed_mps": False}, "speed_mps"),
        ({"field_id": 1, "first_turn": "up"}, "first_turn"),
        ({"field_id": 1, "speed": 0.3}, "speed"),
        ({"field_id": "1"}, "field_id"),
    ):
        r = server.http.post("/api/runs", json=body, headers=server.auth)
        assert r.status_code == 422 and words in r.json()["detail"], body
    assert (
        server.http.post("/api/runs", json={"field_id": 99}, headers=server.auth).status_code == 404
    )


def test_run_telemetry_estop_reset_and_replay(server):
    with Heartbeat(server), server.ws() as ws:
        r = server.http.post(
            "/api/runs",
            json={"field_id": 1, "first_turn": "right", "speed_mps": 0.3},
            headers=server.auth,
        )
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        # The run starts with the hoe up and holds until it is down (about 4 s in the simulator).
        held = server.frames_until(ws, lambda f: f["speed_setpoint_mps"] > 0.0, timeout=10.0)
        held = [f for f in held[:-1] if f["run_id"] == run_id]
        assert held and all(f["speed_setpoint_mps"] == 0.0 for f in held)
        assert held[0]["hitch"]["height_m"] > 0.4 and held[-1]["hitch"]["height_m"] < 0.1
        frames = server.frames(ws, 20)
        last = frames[-1]
        for key in (
            "t",
            "mode",
            "estop",
            "pose",
            "speed_setpoint_mps",
            "speed_mps",
            "lateral_error_m",
            "heading_error_rad",
            "gps_quality",
            "behaviours",
            "perception",
            "lamps",
            "hitch",
            "wheels",
        ):
            assert key in last, key
        assert last["mode"] == "autonomous" and last["run_id"] == run_id
        assert last["speed_setpoint_mps"] == pytest.approx(0.3)
        assert set(last["pose"]) == {"x", "y", "heading", "lat", "lon"}
        assert last["behaviours"]["FollowPath"] == {"released": True, "suppressed": False}
        assert last["perception"]["Autonomous"] is True
        ts = [f["t"] for f in frames]
        assert all(abs((b - a) - 0.1) < 1e-6 for a, b in itertools.pairwise(ts))  # every tick

        last_t = server.frames(ws, 1)[0]["t"]
        sent = time.monotonic()
        r = server.http.post("/api/estop", json={"source": "console", "reason": "test"})
        assert r.status_code == 200 and r.json()["estop"] is True
        while True:
            f = json.loads(ws.recv(timeout=2))
            if f["type"] != "telemetry":
                continue
            if f["estop"]:
                break
            last_t = f["t"]
        # Within one control period: the e-stop frame is published at once, not a tick later.
        assert f["t"] <= last_t + 0.1 + 1e-9
        assert time.monotonic() - sent < 0.5
        assert f["speed_setpoint_mps"] == 0.0 and "console" in f["emergency_sources"]
        after = server.frames(ws, 5)
        assert all(x["estop"] and x["speed_setpoint_mps"] == 0.0 for x in after)
        assert last["lamps"]["emergency"] is False
        assert all(x["lamps"]["emergency"] for x in after), "the red lamp shows the e-stop"
        assert (
            server.http.get("/api/estop")
            .json()["sources"]["console"]
            .startswith("emergency stop pressed over HTTP at 127.0.0.1")
        )
        assert after[-1]["run_status"] == "paused"
        assert after[-1]["pause_reason"].startswith("emergency stop (console)")

        r = server.http.post("/api/estop/reset", headers=server.auth)
        assert r.json() == {"estop": False, "sources": []}
        # A reset allows a restart, it does not restart: the run stays paused, with its reason.
        reset = server.frames(ws, 10)
        assert not reset[-1]["estop"] and reset[-1]["speed_setpoint_mps"] == 0.0
        assert reset[-1]["run_status"] == "paused" and reset[-1]["paused"]
        r = server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth)
        assert r.status_code == 200 and r.json()["status"] == "running", r.text
        resumed = server.frames(ws, 10)
        assert resumed[-1]["speed_setpoint_mps"] == pytest.approx(0.3)

        assert server.http.post(f"/api/runs/{run_id}/pause", headers=server.auth).status_code == 200
        paused = server.frames(ws, 5)
        assert paused[-1]["speed_setpoint_mps"] == 0.0 and paused[-1]["paused"]
        assert (
            server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth).status_code == 200
        )
        assert server.frames(ws, 3)[-1]["speed_setpoint_mps"] == pytest.approx(0.3)
        assert server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth).status_code == 200

    run = server.http.get(f"/api/runs/{run_id}").json()
    assert run["status"] == "stopped" and run["outcome"] == "stopped by the operator"
    assert run["stats"]["pass_count"] == 6
    samples = server.http.get(f"/api/runs/{run_id}/samples").json()
    assert len(samples) >= 40 and samples[0]["t"] < samples[-1]["t"]
    few = server.http.get(f"/api/runs/{run_id}/samples", params={"max": 10}).json()
    assert (
        2 <= len(few) <= 10 and few[0]["t"] == samples[0]["t"] and few[-1]["t"] == samples[-1]["t"]
    )
    window = server.http.get(
        f"/api/runs/{run_id}/samples", params={"from": samples[5]["t"], "to": samples[9]["t"]}
    ).json()
    assert [s["t"] for s in window] == [s["t"] for s in samples[5:10]]
    kinds = {e["kind"] for e in server.http.get(f"/api/runs/{run_id}/events").json()}
    assert {"emergency", "emergency_cleared", "pass_started"} <= kinds
    assert (
        server.http.get(f"/api/runs/{run_id}/export.geojson").json()["type"] == "FeatureCollection"
    )
    csv = server.http.get(f"/api/runs/{run_id}/export.csv").text.splitlines()
    assert len(csv) == len(samples) + 1
    assert server.http.get(f"/api/runs/{run_id}/export.mcap").content[:8] == b"\x89MCAP0\r\n"


def test_heartbeat_loss_stops_the_robot(server):
    with server.ws() as ws:
        started = time.monotonic()  # before the run starts: the link counts from its start
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201
        while True:
            f = json.loads(ws.recv(timeout=3))
            if f["type"] == "telemetry" and f["estop"]:
                break
        waited = time.monotonic() - started
    assert 1.0 < waited < 2.5  # the 1 s link timeout, plus a tick and scheduling
    assert "link" in f["emergency_sources"] and f["speed_setpoint_mps"] == 0.0
    assert "remote control out of range" in f["emergency_sources"]["link"]


def test_heartbeats_over_the_websocket_keep_an_autonomous_robot_going(server):
    with server.ws(token=True) as ws:
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            ws.send(json.dumps({"type": "heartbeat"}))
            f = json.loads(ws.recv(timeout=2))
        assert f["type"] in ("telemetry", "event")
        assert not server.system.loop.navigator.stop_emergency.engaged


def _auth(server, ws, token: str) -> dict:  # type: ignore[no-untyped-def]
    ws.send(json.dumps({"type": "auth", "token": token}))
    (reply,) = server.frames(ws, 1, kind="auth")
    return reply


def test_heartbeats_after_an_auth_message_keep_an_autonomous_robot_going(server):
    # The token in the first message, not in the URL (the console's way: no token in a
    # request line).
    with server.ws() as ws:
        assert _auth(server, ws, TOKEN) == {"type": "auth", "operator": True}
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201
        t_end = time.monotonic() + 2.5  # well past the 1 s link timeout
        while time.monotonic() < t_end:
            ws.send(json.dumps({"type": "heartbeat"}))
            f = json.loads(ws.recv(timeout=2))
            assert f["type"] != "telemetry" or "link" not in f["emergency_sources"], f
        assert not server.system.loop.navigator.stop_emergency.engaged


def test_heartbeats_after_a_wrong_auth_message_do_not_count(server):
    with server.ws() as ws:
        for wrong in ("not-the-token", TOKEN + "x", ""):
            assert _auth(server, ws, wrong) == {"type": "auth", "operator": False}
        ws.send(json.dumps({"type": "auth", "token": 42}))
        assert server.frames(ws, 1, kind="auth")[0]["operator"] is False
        started = time.monotonic()
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201
        while True:
            ws.send(json.dumps({"type": "heartbeat"}))
            f = json.loads(ws.recv(timeout=3))
            if f["type"] == "telemetry" and f["estop"]:
                break
            assert time.monotonic() - started < 3.0, "the heartbeats kept the robot going"
    assert "link" in f["emergency_sources"] and f["speed_setpoint_mps"] == 0.0


def test_concurrent_consoles_and_the_origin_check(server):
    clients = [server.ws() for _ in range(5)]
    try:
        got = [server.frames(ws, 5) for ws in clients]
        assert all(len(g) == 5 for g in got)
        assert server.http.get("/api/health").json()["telemetry_clients"] == 5
    finally:
        for ws in clients:
            ws.close()
    with pytest.raises(InvalidStatus) as refused:
        server.ws(additional_headers={"Origin": "http://evil.example"})
    assert refused.value.response.status_code == 403
    with server.ws(additional_headers={"Origin": server.url}) as ws:
        assert server.frames(ws, 1)


def test_manual_driving_and_survey_capture(server):
    r = server.http.post(
        "/api/control/drive",
        json={"speed_mps": 0.5, "steer_rad": 0.0, "steering_mode": "parallel"},
        headers=server.auth,
    )
    assert r.status_code == 200
    with server.ws() as ws:
        for _ in range(6):
            server.http.post(
                "/api/control/drive",
                json={"speed_mps": 0.5, "steer_rad": 0.2, "steering_mode": "parallel"},
                headers=server.auth,
            )
            f = server.frames(ws, 1)[0]
        assert f["mode"] == "manual" and f["transmitted"] == "Listen2RemoteControl"
        assert f["speed_setpoint_mps"] == pytest.approx(0.5)
        # Parallel steering: all four wheel setpoints at the same angle.
        angles = [w["angle_setpoint_rad"] for w in f["wheels"]]
        assert max(angles) - min(angles) < 1e-9 and angles[0] == pytest.approx(0.2)
    r = server.http.post("/api/surveys", json={"name": "north"}, headers=server.auth)
    assert r.status_code == 201 and r.json()["next"] == "P1"
    r = server.http.post("/api/surveys/north/points/P1", json={"samples": 3}, headers=server.auth)
    assert r.status_code == 200, r.text
    p1 = r.json()["points"]["P1"]
    assert p1["fix"] == "rtk_fixed" and p1["samples"] == 3 and 51.9 < p1["lat"] < 52.0
    assert r.json()["next"] == "P2"
    r = server.http.post("/api/surveys/north/field", headers=server.auth)
    assert r.status_code == 409 and "missing P2" in r.json()["detail"]
    r = server.http.delete("/api/surveys/north/points/P1", headers=server.auth)
    assert r.json()["next"] == "P1"


def _synthetic_files(defn) -> list[tuple[str, tuple[str, bytes]]]:
    from rowpilot.field import textdir

    return [("files", (n, t.encode())) for n, t in textdir.folder_files(defn).items()]


def test_geometric_validation_errors_through_the_upload(server):
    from dataclasses import replace as dc_replace

    from rowpilot.field.synthetic import FieldLayout, make_field

    from ..conftest import move_ring, shifted

    good = make_field(FieldLayout(bearing_deg=0.0, width_m=11.5, first_row_offset_m=2.0), "g")
    row = good.rows[1]
    bowtie = dc_replace(
        good,
        boundary=dc_replace(
            good.boundary,
            points=(
                good.boundary.points[0],
                good.boundary.points[2],
                good.boundary.points[1],
                good.boundary.points[3],
            ),
        ),
    )
    cases = [
        (
            move_ring(good, "headland2", 0.0, 4.0),
            "headland2.txt: headland 2 does not share an edge with the main field (within 0.5 m)",
        ),
        (
            dc_replace(good, rows=(good.rows[0], dc_replace(row, end=shifted(row.end, 6.0, 0.0)))),
            "row 2 is not parallel to row 1",
        ),
        (bowtie, "main field ring intersects itself"),
    ]
    for defn, message in cases:
        r = server.http.post("/api/fields", files=_synthetic_files(defn), headers=server.auth)
        assert r.status_code == 422, message
        assert message in r.json()["detail"], r.json()
    assert (
        server.http.post(
            "/api/fields", files=_synthetic_files(good), headers=server.auth
        ).status_code
        == 201
    )


def test_ids_beyond_sqlite_integers_are_a_422_not_a_500(server):
    # Found by fuzzing the OpenAPI schema with schemathesis: such ids overflowed sqlite3.
    huge = 2**64
    for path in (f"/api/fields/{huge}", f"/api/runs/{huge}", f"/api/runs/{huge}/samples"):
        r = server.http.get(path)
        assert r.status_code == 422 and "less than or equal" in r.json()["detail"], path
    r = server.http.post("/api/runs", json={"field_id": huge}, headers=server.auth)
    assert r.status_code == 422


def test_the_served_robot_steers_on_what_serve_was_told(server, tmp_path):
    # The default: the fixes fused with the wheels' odometry (behaviours/tracking.py).
    body = {"field_id": 1, "first_turn": "right", "speed_mps": 0.3}
    r = server.http.post("/api/runs", json=body, headers=server.auth)
    assert r.status_code == 201, r.text
    nav = server.system.loop.navigator
    assert nav.follow_path.steer_on == nav.follow_headland.steer_on == "fused"
    server.http.post(f"/api/runs/{r.json()['id']}/stop", headers=server.auth)
    with running_server(tmp_path, steer_on="gnss") as paper:
        r = paper.http.post("/api/runs", json=body, headers=paper.auth)
        assert r.status_code == 201, r.text
        nav = paper.system.loop.navigator
        assert nav.follow_path.steer_on == nav.follow_headland.steer_on == "gnss"
