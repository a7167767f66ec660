"""Telemetry fan-out: the control thread publishes frames; every WebSocket client has its own
bounded queue, so a slow console loses its oldest frames and never slows the loop or the others.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from typing import Any

#: Frames a client may fall behind before its oldest are dropped (10 s at 10 Hz).
CLIENT_QUEUE = 100


class TelemetryHub:
    """Broadcasts JSON frames from any thread to asyncio WebSocket clients."""

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._clients: set[asyncio.Queue[str]] = set()

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """Attach to the server's event loop (at start-up)."""
        self._loop = loop

    @property
    def client_count(self) -> int:
        """Connected clients."""
        return len(self._clients)

    def subscribe(self) -> asyncio.Queue[str]:
        """A new client's queue (call from the event loop)."""
        q: asyncio.Queue[str] = asyncio.Queue(maxsize=CLIENT_QUEUE)
        self._clients.add(q)
        return q

    def unsubscribe(self, q: asyncio.Queue[str]) -> None:
        """Forget a client."""
        self._clients.discard(q)

    def publish(self, frame: dict[str, Any]) -> None:
        """Hand a frame to every client (thread-safe, never blocks)."""
        loop = self._loop
        if loop is None or loop.is_closed() or not self._clients:
            return
        text = dumps(frame)
        with contextlib.suppress(RuntimeError):  # the event loop is shutting down
            loop.call_soon_threadsafe(self._fan_out, text)

    def _fan_out(self, text: str) -> None:
        for q in list(self._clients):
            if q.full():
                q.get_nowait()  # drop the oldest frame for this slow client
            q.put_nowait(text)


def clean(value: Any) -> Any:
    """JSON-ready: non-finite floats (no position, no figure yet) become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


def dumps(frame: dict[str, Any]) -> str:
    """A frame as strict JSON text."""
    return json.dumps(clean(frame), allow_nan=False, separators=(",", ":"))
