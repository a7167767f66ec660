"""A real uvicorn server on a free loopback port, with the embedded simulator, per test."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from websockets.sync.client import connect

from rowpilot.api.app import create_app
from rowpilot.api.settings import ServerSettings
from rowpilot.api.system import System, build_system

REPO = Path(__file__).resolve().parents[2]
TOKEN = "test-operator-token"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    """A running server and clients for it."""

    url: str
    system: System
    http: httpx.Client
    auth: dict[str, str]

    @property
    def ws_url(self) -> str:
        return self.url.replace("http://", "ws://") + "/ws/telemetry"

    def ws(self, token: bool = False, **kw):  # type: ignore[no-untyped-def]
        return connect(self.ws_url + (f"?token={TOKEN}" if token else ""), open_timeout=5, **kw)

    def frames(self, ws, n: int, kind: str = "telemetry", timeout: float = 5.0) -> list[dict]:  # type: ignore[no-untyped-def]
        out: list[dict] = []
        deadline = time.monotonic() + timeout
        while len(out) < n:
            msg = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
            if msg["type"] == kind:
                out.append(msg)
        return out

    def frames_until(self, ws, pred, timeout: float = 6.0) -> list[dict]:  # type: ignore[no-untyped-def]
        """Telemetry frames up to and with the first one for which ``pred`` holds."""
        out: list[dict] = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            (f,) = self.frames(ws, 1, timeout=deadline - time.monotonic())
            out.append(f)
            if pred(f):
                return out
        raise AssertionError(f"no such frame in {timeout} s; last: {out[-1] if out else None}")


class Heartbeat:
    """A console's heartbeat, 5 times a second, in the background."""

    def __init__(self, server: Server) -> None:
        self.server = server
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with httpx.Client(base_url=self.server.url, headers=self.server.auth, timeout=5) as c:
            while not self._stop.is_set():
                c.post("/api/heartbeat")
                self._stop.wait(0.2)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


@contextmanager
def running_server(tmp_path: Path, **overrides: Any) -> Iterator[Server]:
    """A uvicorn server on a free loopback port with a fresh store under ``tmp_path``
    (``overrides``: other ServerSettings)."""
    port = free_port()
    defaults: dict[str, Any] = {
        "db_path": tmp_path / "runs.sqlite",
        "token": TOKEN,
        "fields_dir": REPO / "fields",
        "surveys_dir": tmp_path / "surveys",
    }
    settings = ServerSettings(port=port, **{**defaults, **overrides})
    system = build_system(settings)
    config = uvicorn.Config(create_app(system), host="127.0.0.1", port=port, log_level="warning")
    uv = uvicorn.Server(config)
    thread = threading.Thread(target=uv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not uv.started:
        if time.monotonic() > deadline:
            raise RuntimeError("server did not start")
        time.sleep(0.02)
    url = f"http://127.0.0.1:{port}"
    auth = {"Authorization": f"Bearer {TOKEN}"}
    try:
        with httpx.Client(base_url=url, timeout=10) as http:
            yield Server(url, system, http, auth)
    finally:
        uv.should_exit = True
        thread.join(timeout=10)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    with running_server(tmp_path) as s:
        yield s
