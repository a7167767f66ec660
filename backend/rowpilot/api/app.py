"""The FastAPI application over a System."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from rowpilot import __version__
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

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": _validation_detail(exc)}, status_code=422)

    for router in ROUTERS:
        app.include_router(router)
    console = system.settings.console_dir
    if (console / "index.html").is_file():
        # The built operator console; the API and the WebSocket are matched first.
        app.mount("/", StaticFiles(directory=console, html=True), name="console")
    else:
        app.include_router(health.root_router)
    return app
