"""Safety under bad input and load, against a real server on loopback: the e-stop engages for
any POST, bodies over their limit are refused before they are read, a reset never restarts the
robot, run lifecycle transitions are serialised, reads are paged, hosts are checked."""

from __future__ import annotations

import itertools
import json
import logging
import socket
import subprocess
import threading
import time
from dataclasses import replace
from pathlib import Path

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rowpilot.api.guard import DEFAULT_BODY_LIMIT, UPLOAD_BODY_LIMIT, HostPolicy
from rowpilot.runs.store import RunStore, RunWriter

from .conftest import REPO, TOKEN, Heartbeat, running_server


def _engaged(server) -> bool:  # type: ignore[no-untyped-def]
    return bool(server.system.loop.navigator.stop_emergency.active)


def _reset(server) -> None:  # type: ignore[no-untyped-def]
    r = server.http.post("/api/estop/reset", headers=server.auth)
    assert r.status_code == 200 and r.json()["estop"] is False, r.text


def _raw(port: int, head: bytes, body: bytes = b"", read_timeout: float = 5.0) -> bytes:
    """Send raw HTTP bytes; the answer's bytes (until the server closes or the timeout)."""
    with socket.create_connection(("127.0.0.1", port), timeout=read_timeout) as s:
        s.sendall(head + body)
        data = b""
        try:
            while b"\r\n\r\n" not in data or not _complete(data):
                chunk = s.recv(65536)
                if not chunk:
                    break
                data += chunk
        except TimeoutError:
            pass
    return data


def _complete(data: bytes) -> bool:
    head, _, body = data.partition(b"\r\n\r\n")
    for line in head.split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            return len(body) >= int(line.split(b":")[1])
    return False


def _port(server) -> int:  # type: ignore[no-untyped-def]
    return int(server.url.rsplit(":", 1)[1])


# --- 1: the e-stop engages whatever it is sent -------------------------------------------


@pytest.mark.parametrize(
    ("content", "headers"),
    [
        (json.dumps({"source": "bar"}), {"Content-Type": "application/json"}),
        (json.dumps({"source": "console", "extra": 1}), {"Content-Type": "application/json"}),
        ("{not json", {"Content-Type": "application/json"}),
        ("stop it!", {"Content-Type": "text/plain"}),
        ("source=remote&reason=x", {"Content-Type": "application/x-www-form-urlencoded"}),
        (json.dumps([1, 2, 3]), {"Content-Type": "application/json"}),
        ("", {}),
        ("x" * 3_000_000, {"Content-Type": "application/octet-stream"}),
    ],
    ids=["unknown-source", "extra-key", "malformed", "text", "form", "array", "empty", "3MB"],
)
def test_any_post_to_the_estop_engages_it(server, content, headers, caplog):
    assert not _engaged(server)
    with caplog.at_level(logging.WARNING, logger="rowpilot"):
        r = server.http.post("/api/estop", content=content, headers=headers)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["estop"] is True and body["engaged"] == "console" and "console" in body["sources"]
    assert server.system.loop.navigator.stop_emergency.active["console"].startswith(
        "emergency stop pressed over HTTP at 127.0.0.1"
    )
    assert server.http.get("/api/estop").json()["estop"] is True
    assert any("emergency stop from" in m for m in caplog.messages)
    _reset(server)


def test_an_unknown_source_is_logged_as_given_trimmed(server, caplog):
    with caplog.at_level(logging.WARNING, logger="rowpilot"):
        r = server.http.post(
            "/api/estop", json={"source": "  tractor\n" + "y" * 100, "reason": "a\x00b"}
        )
    got = r.json()
    assert got["source"] == ("tractor " + "y" * 100)[:40] and got["reason"] == "a b"
    assert f"emergency stop from {got['source']} at 127.0.0.1: a b" in caplog.messages
    _reset(server)


def test_the_estop_engages_before_its_body_arrives(server):
    """A client that sends the headers and then nothing: the stop is engaged at once."""
    with socket.create_connection(("127.0.0.1", _port(server)), timeout=5) as s:
        s.sendall(
            b"POST /api/estop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            b"Content-Length: 1000000000\r\n\r\n"
        )
        deadline = time.monotonic() + 0.5
        while not _engaged(server) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert _engaged(server), "engaged before a byte of the body was sent"
        answer = s.recv(4096)  # answered after at most a second of waiting for the body
    assert answer.startswith(b"HTTP/1.1 200")
    _reset(server)


def test_the_estop_engages_from_a_host_the_server_does_not_answer(server):
    r = server.http.post("/api/estop", headers={"Host": "evil.example"})
    assert r.status_code == 200 and _engaged(server)
    _reset(server)


# --- 2, 3: bodies over their limit are refused before they are read ----------------------


def test_a_body_over_the_limit_is_refused_from_its_content_length(server):
    port = _port(server)
    for path, limit in (("/api/fields", UPLOAD_BODY_LIMIT), ("/api/heartbeat", DEFAULT_BODY_LIMIT)):
        t0 = time.monotonic()
        answer = _raw(
            port,
            f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {TOKEN}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {10**9}\r\n\r\n".encode(),
        )
        assert time.monotonic() - t0 < 2.0  # not one byte of the gigabyte was needed
        head, _, body = answer.partition(b"\r\n\r\n")
        assert head.startswith(b"HTTP/1.1 413"), answer[:200]
        assert b"connection: close" in head.lower()
        assert json.loads(body)["detail"] == (
            f"request body of 1000000000 bytes is over this call's limit of {limit} bytes"
        )
    # a GET with a body, and a path that does not exist: the same
    answer = _raw(port, b"GET /api/health HTTP/1.1\r\nHost: x\r\nContent-Length: 99999999\r\n\r\n")
    assert answer.startswith(b"HTTP/1.1 400")  # unknown host first
    answer = _raw(
        port, b"GET /api/nope HTTP/1.1\r\nHost: localhost\r\nContent-Length: 99999999\r\n\r\n"
    )
    assert answer.startswith(b"HTTP/1.1 413")


def test_a_streamed_body_is_cut_off_at_the_limit(server):
    sent = 0

    def chunks():  # type: ignore[no-untyped-def]
        nonlocal sent
        yield (
            b'--b\r\nContent-Disposition: form-data; name="files"; filename="big.geojson"\r\n'
            b"Content-Type: application/json\r\n\r\n"
        )
        for _ in range(2000):  # up to 128 MB, never all sent
            sent += 65536
            yield b"x" * 65536

    r = server.http.post(
        "/api/fields",
        content=chunks(),
        headers={**server.auth, "Content-Type": "multipart/form-data; boundary=b"},
    )
    assert r.status_code == 413, r.text
    assert "limit of 5000000 bytes" in r.json()["detail"]
    assert sent < 40 * 1024 * 1024  # the server stopped reading long before the end
    assert len(server.http.get("/api/fields").json()) == 1  # nothing stored

    def json_chunks():  # type: ignore[no-untyped-def]
        yield b'{"field_id": 1, "first_turn": "'
        for _ in range(100):
            yield b"l" * 65536

    r = server.http.post(
        "/api/runs",
        content=json_chunks(),
        headers={**server.auth, "Content-Type": "application/json"},
    )
    assert r.status_code == 413 and "limit of 65536 bytes" in r.json()["detail"]
    assert server.system.loop.run is None


def test_an_unauthenticated_upload_is_refused_before_its_body_is_read(server):
    port = _port(server)
    t0 = time.monotonic()
    answer = _raw(
        port,
        b"POST /api/fields HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        b"Content-Type: multipart/form-data; boundary=b\r\nContent-Length: 4000000\r\n\r\n",
    )
    assert time.monotonic() - t0 < 2.0
    head, _, body = answer.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 401") and b"connection: close" in head.lower()
    assert "operator token required" in json.loads(body)["detail"]
    # chunked, without a length: refused the same way
    answer = _raw(
        port,
        b"POST /api/fields HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n",
    )
    assert answer.startswith(b"HTTP/1.1 401")


def test_a_bad_content_length_is_a_400(server):
    answer = _raw(
        _port(server),
        b"POST /api/heartbeat HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: -5\r\n\r\n",
    )
    assert answer.startswith(b"HTTP/1.1 400")


# --- 4: unbounded reads are paged --------------------------------------------------------


def _one_hour_run(db) -> int:  # type: ignore[no-untyped-def]
    store = RunStore(db)
    run_id = store.create_run(None, {"speed_mps": 0.3, "first_turn": "left"}, 0.0)
    with RunWriter(db, batch_rows=5000) as writer:
        for k in range(36_000):
            writer.add_sample(run_id, {"t": round(0.1 * (k + 1), 1), "x": k * 0.01, "y": 1.0})
    store.set_status(run_id, "completed", outcome="done", ended_at=3600.0)
    store.close()
    return run_id


def test_samples_without_max_come_in_pages_that_add_up_to_the_run(tmp_path):
    db = tmp_path / "runs.sqlite"
    run_id = _one_hour_run(db)
    with running_server(tmp_path) as server:
        url: str | None = f"/api/runs/{run_id}/samples"
        got: list[float] = []
        pages = 0
        while url:
            r = server.http.get(url)
            assert r.status_code == 200, r.text
            page = r.json()
            assert len(page) <= 10_000
            got.extend(s["t"] for s in page)
            pages += 1
            link = r.headers.get("link")
            url = link.split(";")[0].strip("<>") if link else None
            if url:
                assert 'rel="next"' in link
        assert pages == 4 and len(got) == 36_000 and len(set(got)) == 36_000
        assert got == sorted(got) and got[0] == 0.1 and got[-1] == 3600.0
        # decimated reads stay as they were, up to 10 000 points
        few = server.http.get(f"/api/runs/{run_id}/samples", params={"max": 500}).json()
        assert 2 <= len(few) <= 500 and few[-1]["t"] == 3600.0
        r = server.http.get(f"/api/runs/{run_id}/samples", params={"max": 10_001})
        assert r.status_code == 422
        r = server.http.get(f"/api/runs/{run_id}/samples", params={"from": "inf"})
        assert r.status_code == 422


def test_twenty_parallel_reads_leave_the_estop_fast(tmp_path):
    db = tmp_path / "runs.sqlite"
    run_id = _one_hour_run(db)
    with running_server(tmp_path) as server:
        stop = threading.Event()

        def read() -> None:
            with httpx.Client(base_url=server.url, timeout=30) as c:
                while not stop.is_set():
                    assert c.get(f"/api/runs/{run_id}/samples").status_code == 200

        readers = [threading.Thread(target=read) for _ in range(20)]
        for t in readers:
            t.start()
        try:
            time.sleep(0.5)
            t0 = time.monotonic()
            r = server.http.post("/api/estop")
            answered = time.monotonic() - t0
        finally:
            stop.set()
            for t in readers:
                t.join()
        assert r.status_code == 200 and _engaged(server)
        # Generous for a shared CI machine; bench_estop_under_load.py measures the real figure.
        assert answered < 1.0


# --- 5: a reset never restarts the robot -------------------------------------------------


def _frames_until(ws, pred, timeout: float = 10.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        f = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        if f["type"] == "telemetry" and pred(f):
            return f
    raise AssertionError("no such frame")


def test_a_reset_leaves_the_run_paused_until_the_operator_resumes(server):
    with Heartbeat(server), server.ws() as ws:
        run_id = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth).json()[
            "id"
        ]
        _frames_until(ws, lambda f: f["speed_mps"] > 0.25)
        r = server.http.post("/api/estop", json={"reason": "person in the field"})
        assert r.json()["run_paused"] == run_id
        _reset(server)
        _frames_until(ws, lambda f: not f["estop"], timeout=2)
        # Two seconds after the reset the robot still stands, the run paused with its reason.
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            f = _frames_until(ws, lambda f: True)
            assert f["speed_setpoint_mps"] == 0.0 and not f["estop"]
        assert f["speed_mps"] < 0.01 and f["run_status"] == "paused"
        assert f["pause_reason"].startswith("emergency stop (console)")
        detail = server.http.get(f"/api/runs/{run_id}").json()
        assert detail["status"] == "paused" and detail["pause_reason"] == f["pause_reason"]
        r = server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth)
        assert r.status_code == 200 and r.json()["status"] == "running"
        _frames_until(ws, lambda f: f["speed_mps"] > 0.25)
        kinds = [e["reason"] for e in server.http.get(f"/api/runs/{run_id}/events").json()]
    assert any(k.startswith("run paused: emergency stop (console)") for k in kinds)
    assert "run resumed by the operator" in kinds
    assert any("person in the field" in k for k in kinds)
    # Every transition is an event with its reason, in order: started, the e-stop, the pause it
    # caused, resumed.
    started = [k for k in kinds if k.startswith("run started: gps, ")]
    assert len(started) == 1 and "m/s, first turn " in started[0]
    order = [
        kinds.index(started[0]),
        kinds.index("emergency stop pressed over HTTP at 127.0.0.1"),
        next(i for i, k in enumerate(kinds) if k.startswith("run paused: emergency stop")),
        kinds.index("run resumed by the operator"),
    ]
    assert order == sorted(order), kinds


def test_resume_is_refused_while_the_estop_is_engaged(server):
    with Heartbeat(server):
        run_id = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth).json()[
            "id"
        ]
        server.http.post("/api/estop")
        r = server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth)
        assert r.status_code == 409
        assert r.json()["detail"] == "emergency stop active (console): reset it first"


def test_a_link_loss_stop_pauses_the_run_and_its_reset_does_not_restart(server):
    run_id = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth).json()["id"]
    with server.ws() as ws:
        f = _frames_until(ws, lambda f: f["estop"], timeout=5)
        assert "link" in f["emergency_sources"]
        f = _frames_until(ws, lambda f: f["run_status"] == "paused", timeout=2)
        assert f["pause_reason"].startswith("emergency stop (link): remote control out of range")
        with Heartbeat(server):
            time.sleep(0.3)
            _reset(server)
            f = _frames_until(ws, lambda f: not f["estop"], timeout=2)
            time.sleep(1.0)
            f = _frames_until(ws, lambda f: True)
            assert f["run_status"] == "paused" and f["speed_setpoint_mps"] == 0.0
            assert server.system.loop.run.id == run_id


def test_drive_is_refused_during_an_estop(server):
    server.http.post("/api/estop")
    r = server.http.post(
        "/api/control/drive", json={"speed_mps": 0.5, "steer_rad": 0.0}, headers=server.auth
    )
    assert r.status_code == 409
    assert r.json()["detail"] == "emergency stop active (console): reset it first"
    _reset(server)
    r = server.http.post(
        "/api/control/drive", json={"speed_mps": 0.5, "steer_rad": 0.0}, headers=server.auth
    )
    assert r.status_code == 200


def test_a_reset_in_manual_mode_does_not_replay_the_last_joystick_command(server):
    """The joystick's last command before an e-stop is void: within its 0.5 s deadman a reset
    must not bring it back."""
    r = server.http.post(
        "/api/control/drive", json={"speed_mps": 0.8, "steer_rad": 0.0}, headers=server.auth
    )
    assert r.status_code == 200
    server.http.post("/api/estop")
    _reset(server)  # well within 0.5 s of the drive command
    with server.ws() as ws:
        frames = server.frames(ws, 5)
    assert all(f["speed_setpoint_mps"] == 0.0 for f in frames), [
        f["speed_setpoint_mps"] for f in frames
    ]


def test_the_joystick_deadman_takes_a_lone_command_back_to_zero(server):
    with server.ws() as ws:
        r = server.http.post(
            "/api/control/drive", json={"speed_mps": 0.8, "steer_rad": 0.0}, headers=server.auth
        )
        assert r.status_code == 200
        setpoints = [f["speed_setpoint_mps"] for f in server.frames(ws, 15)]  # 1.5 s
    assert any(abs(sp - 0.8) < 1e-9 for sp in setpoints[:5]), setpoints  # it drove
    # no further command: the 0.5 s deadman takes it back to zero, and it stays there
    assert setpoints[-5:] == [0.0] * 5 and setpoints.count(0.0) >= 7, setpoints


def test_pages_do_not_repeat_or_lose_rows_that_share_a_time(tmp_path):
    """Samples two by two at the same t, 25 001 of them: the pages' Link (from=, skip=) gives
    every row exactly once, in order."""
    db = tmp_path / "runs.sqlite"
    store = RunStore(db)
    run_id = store.create_run(None, {"speed_mps": 0.3}, 0.0)
    with RunWriter(db, batch_rows=5000) as writer:
        for k in range(25_001):
            writer.add_sample(run_id, {"t": 0.1 * ((k + 1) // 2), "x": float(k)})
    store.close()
    with running_server(tmp_path) as server:
        url: str | None = f"/api/runs/{run_id}/samples"
        xs: list[float] = []
        links = []
        while url:
            r = server.http.get(url)
            assert r.status_code == 200, r.text
            xs.extend(s["x"] for s in r.json())
            link = r.headers.get("link")
            url = link.split(";")[0].strip("<>") if link else None
            links.append(url)
    assert xs == [float(k) for k in range(25_001)]
    assert len(links) == 3 and "skip=1" in links[0]  # the 10 000th row shares its t


# --- 7: the run lifecycle is one serialised state machine --------------------------------


ACTIONS = st.sampled_from(["pause", "resume", "stop", "estop", "reset"])


@given(actions=st.lists(ACTIONS, min_size=2, max_size=10))
@settings(
    max_examples=12,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
def test_lifecycle_transitions_fired_in_parallel_leave_one_consistent_run(server, actions):
    """Pause, resume, stop, e-stop and reset fired at once from as many clients: the loop
    applies them one at a time, so a stop wins once for each life of the run (a resume takes
    a stopped run up again); the store's status, once written, is the loop's; an e-stop
    without a reset leaves the run paused (never running); the field can be deleted once the
    run is over."""
    _reset(server)
    run_id = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth).json()["id"]
    barrier = threading.Barrier(len(actions))
    answers: list[tuple[str, int]] = []

    def fire(action: str) -> None:
        with httpx.Client(base_url=server.url, headers=server.auth, timeout=30) as c:
            path = {
                "estop": "/api/estop",
                "reset": "/api/estop/reset",
            }.get(action, f"/api/runs/{run_id}/{action}")
            barrier.wait()
            answers.append((action, c.post(path).status_code))

    threads = [threading.Thread(target=fire, args=(a,)) for a in actions]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(code in (200, 409) for _, code in answers), answers
    stops = [a for a, c in answers if a == "stop" and c == 200]
    resumes = [a for a, c in answers if a == "resume" and c == 200]
    if "stop" in actions:  # the first stop finds the run going; later ones a resumed one
        assert 1 <= len(stops) <= 1 + len(resumes), answers
    else:
        assert stops == []
    loop = server.system.loop
    server.system.writer.flush()
    stored = server.http.get(f"/api/runs/{run_id}").json()
    if loop.run is None:
        assert stops, answers  # only a stop ends it
        assert stored["status"] == "stopped" and stored["outcome"] == "stopped by the operator"
    else:
        assert loop.run.id == run_id
        assert stored["status"] == loop.run.status, (stored["status"], loop.run.status, answers)
        assert stored["outcome"] is None
        if "estop" in actions and "reset" not in actions:
            assert loop.run.status == "paused" and loop.run.pause_reason
        r = server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
        assert r.status_code == 200
    assert server.http.get(f"/api/runs/{run_id}").json()["status"] == "stopped"
    _reset(server)


def test_runs_are_listed_newest_first_and_an_ended_run_frees_its_field(server):
    ids = []
    for _ in range(3):
        ids.append(
            server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth).json()["id"]
        )
        assert server.http.post(f"/api/runs/{ids[-1]}/stop", headers=server.auth).status_code == 200
    assert [r["id"] for r in server.http.get("/api/runs").json()] == ids[::-1]
    assert server.http.delete("/api/fields/1", headers=server.auth).status_code == 204


# --- 9: hosts ------------------------------------------------------------------------------


def test_a_foreign_host_is_refused_on_rest_and_websocket(server):
    r = server.http.get("/api/health", headers={"Host": "rebind.example:8000"})
    assert r.status_code == 400 and "--allowed-host" in r.json()["detail"]
    handshake = (
        b"GET /ws/telemetry HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n"
        b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        b"Sec-WebSocket-Version: 13\r\n\r\n"
    )
    answer = _raw(_port(server), handshake.replace(b"{host}", b"rebind.example"), read_timeout=2)
    assert answer.startswith(b"HTTP/1.1 403"), answer[:100]
    answer = _raw(_port(server), handshake.replace(b"{host}", b"localhost"), read_timeout=1)
    assert answer.startswith(b"HTTP/1.1 101")
    assert server.http.get("/api/health", headers={"Host": "localhost:1234"}).status_code == 200


def test_allowed_hosts_are_answered(tmp_path):
    with running_server(tmp_path, allowed_hosts=("robot.farm",)) as server:
        r = server.http.get("/api/health", headers={"Host": "robot.farm:8000"})
        assert r.status_code == 200
        assert server.http.get("/api/health", headers={"Host": "other.farm"}).status_code == 400


def test_the_host_policy():
    p = HostPolicy((), "0.0.0.0")
    assert p.allows("127.0.0.1:8000") and p.allows("localhost") and p.allows("[::1]:80")
    assert not p.allows("example.com") and not p.allows(None) and not p.allows("203.0.113.9")
    q = HostPolicy((), "127.0.0.1")
    assert not q.allows("10.255.255.1")
    assert HostPolicy(("*",), "127.0.0.1").allows("anything")


# --- 6: a store that cannot write is an alarm ----------------------------------------------


@pytest.fixture
def small_disk(tmp_path):  # type: ignore[no-untyped-def]
    """A real 16 MB filesystem (tmpfs) of its own, removed after."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(mnt)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(folder) -> Path:  # type: ignore[no-untyped-def]
    filler = folder / "filler"
    # Unbuffered: a write the full disk refuses leaves nothing behind for close() to flush (a
    # buffered file raised ENOSPC again at the end of the ``with``, now and then).
    with open(filler, "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
        except OSError:
            pass
    return Path(filler)


def test_a_full_disk_pauses_the_run_with_its_reason_and_loses_nothing(tmp_path, small_disk):
    with running_server(tmp_path, db_path=small_disk / "runs.sqlite") as server:
        with Heartbeat(server), server.ws() as ws:
            run_id = server.http.post(
                "/api/runs", json={"field_id": 1}, headers=server.auth
            ).json()["id"]
            _frames_until(ws, lambda f: f["speed_mps"] > 0.25)
            filler = _fill(small_disk)
            f = _frames_until(ws, lambda f: f["run_status"] == "paused", timeout=10)
            assert f["store"]["ok"] is False
            assert f["pause_reason"].startswith("the run store cannot write: runs.sqlite: ")
            assert "full" in f["pause_reason"]
            health = server.http.get("/api/health").json()
            assert health["status"] == "degraded"
            assert health["problems"][0].startswith("the run store cannot write: runs.sqlite")
            # resuming or starting is refused while it lasts; stopping is not
            r = server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth)
            assert r.status_code == 409 and "cannot write" in r.json()["detail"]
            time.sleep(1.0)  # samples keep coming while the disk is full
            r = server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
            assert r.status_code == 200 and r.json()["stored"] is False
            r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
            assert r.status_code in (409, 507) and "cannot write" in r.json()["detail"]
            filler.unlink()
            deadline = time.monotonic() + 15
            while server.http.get("/api/health").json()["status"] != "ok":
                assert time.monotonic() < deadline, "the store did not recover"
                time.sleep(0.2)
        run = server.http.get(f"/api/runs/{run_id}").json()
        assert run["status"] == "stopped" and run["outcome"] == "stopped by the operator"
        assert run["stats"]["pass_count"] == 6
        ts = [s["t"] for s in server.http.get(f"/api/runs/{run_id}/samples").json()]
        assert run["sample_count"] == len(ts) > 10
        gaps = [b - a for a, b in itertools.pairwise(ts)]
        assert max(gaps) < 0.1 + 1e-6, "a sample of every tick is stored, full disk or not"
        events = server.http.get(f"/api/runs/{run_id}/events").json()
        paused = [e for e in events if e["reason"].startswith("run paused: the run store cannot")]
        assert len(paused) == 1
        # the second the robot stood paused on a full disk is stored, tick by tick
        assert ts[-1] - paused[0]["t"] > 0.9


def test_a_stored_field_that_no_longer_passes_the_checks_is_a_409_not_a_500(tmp_path):
    """A field stored before names were checked (a newline in its name): shown as a 409 with
    the reason, on every call that builds it, and it can still be deleted."""
    from rowpilot.field.geojson import to_geojson
    from rowpilot.field.io import read_definition

    defn = read_definition(REPO / "fields" / "wageningen-2008")
    store = RunStore(tmp_path / "runs.sqlite")
    bad = store.add_field("old\nname", to_geojson(replace(defn, name="old\nname")))
    store.close()
    with running_server(tmp_path) as server:
        for r in (
            server.http.get(f"/api/fields/{bad}"),
            server.http.post("/api/runs", json={"field_id": bad}, headers=server.auth),
            server.http.get(f"/api/fields/{bad}/first-turn"),
        ):
            assert r.status_code == 409, r.text
            assert r.json()["detail"].startswith("the stored field no longer passes the checks")
        assert server.http.delete(f"/api/fields/{bad}", headers=server.auth).status_code == 204
