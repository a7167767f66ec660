"""Manual driving (Listen2RemoteControl), operator heartbeats and the emergency stop.

The emergency stop is accepted from any client that can reach the server — safety beats auth —
and logged with its source address; resetting it needs the operator token.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Request
from pydantic import Field as PydField

from rowpilot.api import schemas
from rowpilot.api.deps import Operator, Strict, Sys
from rowpilot.live import ControlError
from rowpilot.vehicle.kinematics import SteeringMode

router = APIRouter(prefix="/api", tags=["control"])
log = logging.getLogger("rowpilot")


class Drive(Strict):
    """Joystick input."""

    speed_mps: float = PydField(ge=-1.5, le=1.5)
    steer_rad: float = PydField(ge=-math.radians(85.0), le=math.radians(85.0))
    steering_mode: Literal["front", "rear", "opposite", "parallel"] = "opposite"


class EStop(Strict):
    """Who pressed the emergency stop."""

    source: str = PydField(default="console", pattern=r"^(console|remote)$")
    reason: str = PydField(default="", max_length=200)


@router.post("/control/drive", response_model=schemas.Ok)
def drive(body: Drive, system: Sys, _: Operator) -> dict[str, Any]:
    """Drive manually: joystick speed and steering in a steering mode (front, rear, opposite,
    parallel). Taken back to zero unless repeated within 0.5 s."""
    try:
        system.loop.drive(body.speed_mps, body.steer_rad, SteeringMode(body.steering_mode))
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"ok": True}


@router.post("/heartbeat", response_model=schemas.Ok)
def heartbeat(system: Sys, _: Operator) -> dict[str, Any]:
    """An operator is watching; without one for 1 s an autonomous robot stops."""
    system.loop.heartbeat()
    return {"ok": True}


@router.get("/estop", response_model=schemas.EStopState)
def estop_state(system: Sys) -> dict[str, Any]:
    """The active emergency sources."""
    active = system.loop.navigator.stop_emergency.active
    return {"estop": bool(active), "sources": dict(active)}


@router.post("/estop", response_model=schemas.EStopResult)
def estop(request: Request, system: Sys, body: EStop | None = None) -> dict[str, Any]:
    """Engage the emergency stop at once. No token needed."""
    b = body or EStop()
    client = request.client.host if request.client else "unknown"
    reason = f"emergency stop from the {b.source} at {client}" + (
        f": {b.reason}" if b.reason else ""
    )
    log.warning(reason)
    return system.loop.estop(b.source, reason)


@router.post("/estop/reset", response_model=schemas.EStopResult)
def estop_reset(system: Sys, _: Operator) -> dict[str, Any]:
    """Release the emergency sources whose cause is gone; lists those still active."""
    return system.loop.estop_reset()
