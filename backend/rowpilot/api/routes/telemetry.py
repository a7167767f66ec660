"""The telemetry WebSocket: JSON frames at the control rate, plus event frames.

Readable without the operator token. A console that holds the token may send
``{"type": "heartbeat"}`` frames, which count as the operator's presence, once the connection
is an operator's: authenticated by its first message, ``{"type": "auth", "token": "<operator
token>"}`` (answered with one frame ``{"type": "auth", "operator": true}``, or ``false`` for a
wrong token; a later auth message decides anew), or by ``?token=<operator token>`` in the URL
(kept for tools; the message keeps the token out of the request line and the server's logs).
Browser connections from another origin than the server's own (or one allowed with
--allow-origin) are refused.
"""

from __future__ import annotations

import asyncio
import json
from urllib.parse import urlsplit

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from rowpilot.api.auth import token_matches
from rowpilot.api.system import System

router = APIRouter(tags=["telemetry"])


def origin_allowed(origin: str | None, host: str | None, allowed: tuple[str, ...]) -> bool:
    """Same-origin (or no Origin: not a browser) or explicitly allowed."""
    if origin is None:
        return True
    if origin in allowed:
        return True
    return host is not None and urlsplit(origin).netloc == host


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket) -> None:
    """Stream telemetry; receive heartbeats from authenticated consoles."""
    system: System = ws.app.state.system
    if not origin_allowed(
        ws.headers.get("origin"), ws.headers.get("host"), system.settings.allowed_origins
    ):
        await ws.close(code=1008, reason="origin not allowed")
        return
    token = ws.query_params.get("token")
    operator = token is not None and token_matches(f"Bearer {token}", system.token)
    await ws.accept()
    hub = system.hub
    q = hub.subscribe()
    sending = asyncio.Lock()  # the auth reply and the frames: one message at a time

    async def send() -> None:
        while True:
            text = await q.get()
            async with sending:
                await ws.send_text(text)

    async def receive() -> None:
        nonlocal operator
        while True:
            text = await ws.receive_text()
            try:
                msg = json.loads(text)
            except ValueError:
                continue
            if not isinstance(msg, dict):
                continue
            kind = msg.get("type")
            if kind == "auth":
                given = msg.get("token")
                operator = isinstance(given, str) and token_matches(f"Bearer {given}", system.token)
                async with sending:
                    await ws.send_text(json.dumps({"type": "auth", "operator": operator}))
            elif operator and kind == "heartbeat":
                system.loop.heartbeat()

    tasks = [asyncio.create_task(send()), asyncio.create_task(receive())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    except WebSocketDisconnect:
        pass
    finally:
        for t in tasks:
            t.cancel()
        hub.unsubscribe(q)
