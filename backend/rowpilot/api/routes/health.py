"""Health and the latest state."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from rowpilot import __version__
from rowpilot.api import schemas
from rowpilot.api.deps import Sys
from rowpilot.api.hub import clean

router = APIRouter(prefix="/api", tags=["health"])

#: The control loop's timing in health covers this much of the latest past (s).
LATENESS_WINDOW_S = 30.0
root_router = APIRouter()


@router.get("/health", response_model=schemas.Health)
def health(system: Sys) -> dict[str, Any]:
    """Whether the server and its control loop are alive."""
    loop = system.loop
    frame = loop.last_frame or {}
    store = system.writer.health
    problems = [] if store.ok else [f"the run store cannot write: {store.reason}"]
    window = max(10, round(LATENESS_WINDOW_S / loop.control_dt))
    late = sorted(max(0.0, p - loop.control_dt) * 1e3 for p in list(loop.period_s)[-window:])
    return {
        "status": "degraded" if problems else "ok",
        "problems": problems,
        "version": __version__,
        "robot": "simulator" if system.settings.embedded_simulator else "hardware",
        "robot_description": system.robot_description,
        "control_rate_hz": 1.0 / loop.control_dt,
        "t": frame.get("t"),
        "mode": frame.get("mode"),
        "estop": frame.get("estop"),
        "telemetry_clients": system.hub.client_count,
        "control_late_p99_ms": late[int(0.99 * (len(late) - 1))] if len(late) >= 10 else None,
        "control_late_max_ms": late[-1] if len(late) >= 10 else None,
    }


@router.get("/state", response_model=schemas.TelemetryFrame, response_model_exclude_unset=True)
def state(system: Sys) -> dict[str, Any]:
    """The latest telemetry frame (what the WebSocket last sent)."""
    return clean(system.loop.last_frame or {})


@root_router.get("/", include_in_schema=False)
def root(request: Request, system: Sys) -> dict[str, Any]:
    """Until the operator console is built (frontend/), the root points at the API and the 3D
    view."""
    viewer = None
    if system.viewer is not None:
        host = request.url.hostname or "127.0.0.1"
        viewer = f"http://{host}:{system.viewer.port}/"
    return {
        "name": "Rowpilot",
        "console": "not built: run `npm run build` (make run does) to serve it here",
        "api_docs": "/docs",
        "telemetry": "/ws/telemetry",
        "viewer_3d": viewer,
    }
