"""Manual driving (Listen2RemoteControl), operator heartbeats and the emergency stop.

The emergency stop is accepted from any client that can reach the server — safety beats auth —
and logged with its source address; resetting it needs the operator token.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Request, Response
from pydantic import Field as PydField
from starlette.requests import ClientDisconnect

from rowpilot.api import schemas
from rowpilot.api.deps import Operator, Strict, Sys
from rowpilot.api.errors import errors
from rowpilot.api.guard import ESTOP_BODY_LIMIT
from rowpilot.api.system import System
from rowpilot.live import ControlError
from rowpilot.vehicle.kinematics import SteeringMode

router = APIRouter(prefix="/api", tags=["control"])
log = logging.getLogger("rowpilot")


class Drive(Strict):
    """Joystick input."""

    speed_mps: float = PydField(ge=-1.5, le=1.5)
    steer_rad: float = PydField(ge=-math.radians(85.0), le=math.radians(85.0))
    steering_mode: Literal["front", "rear", "opposite", "parallel"] = "opposite"


@router.post(
    "/control/drive",
    response_model=schemas.Ok,
    responses=errors(
        400, 401, (409, "the emergency stop is engaged, or a run is in progress"), 413
    ),
)
def drive(body: Drive, system: Sys, _: Operator) -> dict[str, Any]:
    """Drive manually: joystick speed and steering in a steering mode (front, rear, opposite,
    parallel). Taken back to zero unless repeated within 0.5 s."""
    try:
        system.loop.drive(body.speed_mps, body.steer_rad, SteeringMode(body.steering_mode))
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"ok": True}


@router.post("/heartbeat", response_model=schemas.Ok, responses=errors(401))
def heartbeat(system: Sys, _: Operator) -> dict[str, Any]:
    """An operator is watching; without one for 1 s an autonomous robot stops."""
    system.loop.heartbeat()
    return {"ok": True}


@router.get("/estop", response_model=schemas.EStopState)
def estop_state(system: Sys) -> dict[str, Any]:
    """The active emergency sources."""
    active = system.loop.navigator.stop_emergency.active
    return {"estop": bool(active), "sources": dict(active)}


#: What the e-stop's body may say: metadata for the log, never a reason to refuse the stop.
ESTOP_BODY_SCHEMA = {
    "type": "object",
    "properties": {
        "source": {"type": "string", "description": "who pressed it (console, remote, ...)"},
        "reason": {"type": "string", "description": "why, in the operator's words"},
    },
    "description": "optional metadata for the log; any body (or none) engages the stop",
}


async def _estop_metadata(request: Request) -> tuple[str, str, bool]:
    """``source`` and ``reason`` from whatever the e-stop's body holds (read after the stop is
    engaged: at most a few KiB, for at most a second), trimmed for the log; and whether the
    body was read to its end."""
    data = b""
    complete = False
    try:
        async with asyncio.timeout(1.0):
            async for chunk in request.stream():
                data += chunk
                if len(data) >= ESTOP_BODY_LIMIT:
                    break
            else:
                complete = True
    except (TimeoutError, ClientDisconnect):
        pass
    source, reason = "", ""
    try:
        body = json.loads(data[:ESTOP_BODY_LIMIT].decode("utf-8", "replace")) if data else {}
    except ValueError:
        body = {"reason": data[:ESTOP_BODY_LIMIT].decode("utf-8", "replace")}
    if isinstance(body, dict):
        source, reason = body.get("source", ""), body.get("reason", "")
    return _printable(source, 40), _printable(reason, 200), complete


def _printable(value: Any, limit: int) -> str:
    """A body value as a one-line string for the log: control characters out, trimmed."""
    text = value if isinstance(value, str) else ("" if value is None else json.dumps(value))
    text = "".join(ch if ch.isprintable() else " " for ch in text).strip()
    return text[:limit]


@router.post(
    "/estop",
    response_model=schemas.EStopPressed,
    openapi_extra={
        "requestBody": {
            "required": False,
            "content": {"application/json": {"schema": ESTOP_BODY_SCHEMA}},
        }
    },
)
async def estop(request: Request, response: Response) -> dict[str, Any]:
    """Engage the emergency stop at once, whatever the body says (no token needed; the body's
    ``source`` and ``reason`` are only logged). Every HTTP e-stop latches as ``console``."""
    system: System = request.app.state.system
    client = request.client.host if request.client else "unknown"
    # Engage first, before a byte of the body is read: nothing the client sends can delay it.
    result = system.loop.estop("console", f"emergency stop pressed over HTTP at {client}")
    source, reason, complete = await _estop_metadata(request)
    if not complete:
        response.headers["Connection"] = "close"  # not read to its end: the rest is not wanted
    text = f"emergency stop from {source or 'the console'} at {client}" + (
        f": {reason}" if reason else ""
    )
    log.warning(text)
    system.loop.note_estop(text)
    return {**result, "engaged": "console", "source": source or None, "reason": reason or None}


@router.post("/estop/reset", response_model=schemas.EStopResult, responses=errors(401))
def estop_reset(system: Sys, _: Operator) -> dict[str, Any]:
    """Release the emergency sources whose cause is gone; lists those still active."""
    return system.loop.estop_reset()
