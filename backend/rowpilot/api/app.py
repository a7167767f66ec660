"""The FastAPI application over a System."""

from __future__ import annotations

import asyncio
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.routing import Match, Mount
from starlette.types import ASGIApp, Scope

from rowpilot import __version__
from rowpilot.api import errors
from rowpilot.api.auth import token_matches
from rowpilot.api.deps import require_operator
from rowpilot.api.guard import UPLOAD_BODY_LIMIT, HostPolicy, RequestGuard, route_rules
from rowpilot.api.routes import (
    control,
    fields,
    health,
    planning,
    robot,
    runs,
    sim,
    surveys,
    telemetry,
    viewer,
)
from rowpilot.api.system import System
from rowpilot.api.worker import WorkerError
from rowpilot.field import FieldError

#: How long a thread may hold the interpreter lock while another waits for it (s).
SWITCH_INTERVAL_S = 0.001

#: Every router of the API, in the order they are mounted.
ROUTERS = (
    health.router,
    fields.router,
    surveys.router,
    runs.router,
    control.router,
    telemetry.router,
    planning.router,
    robot.router,
    sim.router,
    viewer.router,
)


class ConsoleMount(Mount):
    """The built console at ``/``: its files, for GET and HEAD, outside ``/api`` and ``/ws`` — so
    a wrong method on an API path is the API's 405, and an unknown API path its 404."""

    def __init__(self, app: ASGIApp) -> None:
        super().__init__("/", app=app, name="console")

    def matches(self, scope: Scope) -> tuple[Match, Scope]:
        top = scope.get("path", "/").lstrip("/").split("/", 1)[0]
        if (
            scope["type"] != "http"
            or scope["method"] not in ("GET", "HEAD")
            or top in ("api", "ws")
        ):
            return Match.NONE, {}
        return super().matches(scope)


#: Body limits above the guard's default, by (method, path).
BODY_LIMITS = {
    ("POST", "/api/fields"): UPLOAD_BODY_LIMIT,
    # An edit carries a boundary of up to 5 000 vertices, and its no-go zones, as JSON.
    ("POST", "/api/fields/{field_id}/preview"): UPLOAD_BODY_LIMIT,
    ("POST", "/api/fields/{field_id}/versions"): UPLOAD_BODY_LIMIT,
}


def needs_operator(route: Any) -> bool:
    """Whether a route depends on the operator token (anywhere in its dependencies)."""
    pending = [getattr(route, "dependant", None)]
    while pending:
        dep = pending.pop()
        if dep is None:
            continue
        if dep.call is require_operator:
            return True
        pending.extend(dep.dependencies)
    return False


def _validation_detail(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors():
        loc = ".".join(str(x) for x in err.get("loc", ()) if x != "body") or "body"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    return "; ".join(parts)


def create_app(system: System) -> FastAPI:
    """The application; the system's control loop runs while the app is up."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # The e-stop, telemetry and the control loop must get the interpreter lock within a
        # millisecond when a request thread computes (Python's default waits 5 ms per turn).
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        system.hub.bind(asyncio.get_running_loop())
        system.start()
        try:
            yield
        finally:
            system.close()

    app = FastAPI(
        title="Rowpilot",
        version=__version__,
        description="Navigation system and operator console of an autonomous weeding robot.",
        lifespan=lifespan,
    )
    app.state.system = system

    @app.exception_handler(FieldError)
    async def stored_field_invalid(request: Request, exc: FieldError) -> JSONResponse:
        # Only a stored field gets here (uploads are checked first): one that today's checks
        # refuse, e.g. a name stored before names were checked. It can still be deleted.
        return JSONResponse(
            {"detail": f"the stored field no longer passes the checks: {exc}"}, status_code=409
        )

    @app.exception_handler(WorkerError)
    async def worker_died(request: Request, exc: WorkerError) -> JSONResponse:
        return JSONResponse({"detail": f"{exc}; try again"}, status_code=503)

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": _validation_detail(exc)}, status_code=422)

    for router in ROUTERS:
        app.include_router(router)
    settings = system.settings
    app.add_middleware(
        RequestGuard,
        rules=lambda: route_rules(
            (r for router in ROUTERS for r in router.routes), needs_operator, BODY_LIMITS
        ),
        hosts=HostPolicy(settings.allowed_hosts, settings.host),
        token_ok=lambda header: token_matches(header, system.token),
    )
    errors.install(app)
    console = system.settings.console_dir
    if (console / "index.html").is_file():
        # The built operator console; the API and the WebSocket are matched first.
        app.router.routes.append(ConsoleMount(StaticFiles(directory=console, html=True)))
    else:
        app.include_router(health.root_router)
    return app
