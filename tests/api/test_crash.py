"""A server killed with SIGKILL mid-run loses at most the last second, and the run replays."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

from .conftest import REPO, TOKEN, free_port

AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _serve(db: Path, port: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rowpilot",
            "serve",
            "--port",
            str(port),
            "--db",
            str(db),
            "--token",
            TOKEN,
            "--fields",
            str(REPO / "fields"),
            "--surveys",
            str(db.parent / "s"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


def _wait_up(url: str, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        try:
            if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise RuntimeError("server did not come up")


@contextmanager
def _served(db: Path, port: int) -> Iterator[subprocess.Popen[bytes]]:
    """``rowpilot serve`` on ``db`` and ``port``, up; stopped on leaving unless killed already."""
    proc = _serve(db, port)
    try:
        _wait_up(f"http://127.0.0.1:{port}", proc)
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()


def _kill_9(proc: subprocess.Popen[bytes]) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


def test_kill_9_mid_run_loses_at_most_the_last_second(tmp_path):
    db = tmp_path / "runs.sqlite"
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    with _served(db, port) as proc:
        run_id = httpx.post(url + "/api/runs", json={"field_id": 1}, headers=AUTH).json()["id"]
        last_t = None
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:
            httpx.post(url + "/api/heartbeat", headers=AUTH)
            last_t = httpx.get(url + "/api/state").json()["t"]
            time.sleep(0.15)
        _kill_9(proc)
    # The token file was not needed (--token), and the store survived the kill.
    with _served(db, port):
        run = httpx.get(f"{url}/api/runs/{run_id}").json()
        assert run["status"] == "interrupted"
        samples = httpx.get(f"{url}/api/runs/{run_id}/samples").json()
        assert last_t is not None
        assert samples[-1]["t"] >= last_t - 1.0  # at most the last second lost
        ts = [s["t"] for s in samples]
        assert ts == sorted(ts) and len(ts) >= 10 * (ts[-1] - ts[0])  # every tick, in order
        assert httpx.get(f"{url}/api/runs/{run_id}/export.csv").status_code == 200


def test_serve_refuses_a_taken_port_with_one_error_line(tmp_path):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "rowpilot",
                "serve",
                "--port",
                str(port),
                "--db",
                str(tmp_path / "d.sqlite"),
                "--fields",
                str(REPO / "fields"),
            ],
            capture_output=True,
            text=True,
            timeout=30,
        )
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.strip() == f"error: cannot listen on 127.0.0.1:{port}: Address already in use"


def test_serve_refuses_an_unknown_field(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "rowpilot",
            "serve",
            "--field",
            "nowhere",
            "--db",
            str(tmp_path / "d.sqlite"),
            "--fields",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert (
        res.returncode == 1
        and res.stderr.strip() == f"error: {tmp_path / 'nowhere'}: is not a field folder"
    )


def _heartbeat_until(url: str, done, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        httpx.post(url + "/api/heartbeat", headers=AUTH)
        got = done()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError("timed out")


def test_kill_9_mid_pass_then_restart_and_resume_completes_the_run_without_a_gap(tmp_path):
    db = tmp_path / "runs.sqlite"
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    with _served(db, port) as proc:
        body = {"field_id": 1, "passes": 1, "speed_mps": 1.0, "first_turn": "right"}
        r = httpx.post(url + "/api/runs", json=body, headers=AUTH)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        # Mid-pass: the hoe down and working, some 15 m into the 46 m pass.
        _heartbeat_until(url, lambda: (httpx.get(url + "/api/state").json()["t"] or 0) > 20.0, 40)
        _kill_9(proc)
    with _served(db, port):
        run = httpx.get(f"{url}/api/runs/{run_id}").json()
        assert run["status"] == "interrupted", run
        assert run["outcome"].startswith("interrupted: the server stopped")
        # The simulator's robot stands where the run's record left it, not at the field's start.
        last = httpx.get(f"{url}/api/runs/{run_id}/samples").json()[-1]
        pose = _heartbeat_until(url, lambda: httpx.get(url + "/api/state").json()["pose"], 10)
        assert math.hypot(pose["x"] - last["x"], pose["y"] - last["y"]) < 0.1, (pose, last)
        r = httpx.post(f"{url}/api/runs/{run_id}/resume", headers=AUTH)
        assert r.status_code == 200, r.text
        assert r.json()["status"] == "running"
        again = httpx.post(f"{url}/api/runs/{run_id}/resume", headers=AUTH)
        assert again.status_code == 409  # running: nothing to resume
        _heartbeat_until(
            url,
            lambda: httpx.get(f"{url}/api/runs/{run_id}").json()["status"] == "completed",
            90,
        )
        cov = httpx.get(f"{url}/api/runs/{run_id}/coverage").json()
        assert cov["true"]["fraction"] >= 0.98 and cov["fraction"] >= 0.98, cov["fraction"]
        for figs in (cov, cov["true"]):
            assert figs["gaps"]["features"] == [], figs["gaps"]["features"]
        events = httpx.get(f"{url}/api/runs/{run_id}/events").json()
        assert sum(1 for e in events if (e.get("data") or {}).get("resumed")) == 1
        done = httpx.post(f"{url}/api/runs/{run_id}/resume", headers=AUTH)
        assert (
            done.status_code == 409
            and "only a paused, stopped or interrupted run resumes" in done.text
        )
