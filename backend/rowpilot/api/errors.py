"""Error answers, as the OpenAPI schema documents them.

Every error the server answers is ``{"detail": "<words>"}`` — an ``HTTPException``'s detail,
and the validation errors flattened into one string by the app's handler. Each route lists the
statuses it answers with (``responses=errors(401, 404)``), so the schema, and the console's
types generated from it, say what the server really does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

#: What each error status means in this API; a route may say it more precisely.
DESCRIPTIONS = {
    400: "the body could not be parsed (not UTF-8, or malformed multipart)",
    401: "the operator token is missing or wrong",
    404: "no such resource",
    409: "refused in the robot's or the store's current state",
    413: "the request body is larger than the server accepts",
    422: "invalid request: `detail` names each invalid parameter and why",
    503: "a worker process of the server stopped under the call: try again",
    507: "the run store cannot write (disk full, read-only or failing)",
}

#: What the front door (``api/guard.py``) answers before any route but the e-stop.
GUARD_400 = (
    "the Host is not one this server answers to (see --allowed-host), or a bad Content-Length"
)

_ERROR_REF = "#/components/schemas/Error"


class Error(BaseModel):
    """An error: what went wrong, in words."""

    detail: str = Field(description="what went wrong, in words")


def errors(*statuses: int | tuple[int, str]) -> dict[int | str, dict[str, Any]]:
    """The ``responses=`` of a route answering with these error statuses, each an
    :class:`Error`; a ``(status, description)`` pair says what the status means there."""
    out: dict[int | str, dict[str, Any]] = {}
    for s in statuses:
        status, description = s if isinstance(s, tuple) else (s, DESCRIPTIONS[s])
        out[status] = {"model": Error, "description": description}
    return out


_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"})


def _allow(schema: dict[str, Any], path: str) -> set[str]:
    """The methods the schema documents for a concrete path (HEAD with GET, as served)."""
    methods: set[str] = set()
    for template, operations in schema.get("paths", {}).items():
        if compile_path(template)[0].match(path):
            methods |= {m.upper() for m in operations} & _METHODS
    if "GET" in methods:
        methods.add("HEAD")
    return methods


def _method_not_allowed(request: Request, exc: Exception) -> JSONResponse:
    """A 405 whose ``Allow`` lists every method of the path: FastAPI names only those of the
    one route it matched (``GET`` for ``/api/estop``, not ``POST``)."""
    assert isinstance(exc, StarletteHTTPException)
    methods = _allow(request.app.openapi(), request.scope["path"])
    allow = ", ".join(sorted(methods)) if methods else (exc.headers or {}).get("Allow", "")
    return JSONResponse({"detail": exc.detail}, status_code=405, headers={"Allow": allow})


def _documented_errors(build: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """The schema with every 422 an :class:`Error` (FastAPI documents its own list-of-errors
    model, which the app's handler never sends)."""
    schema = build()
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    if "Error" not in components:
        components["Error"] = Error.model_json_schema()
    for path, operations in schema.get("paths", {}).items():
        for method, operation in operations.items():
            responses = operation.setdefault("responses", {})
            if (method, path) != ("post", "/api/estop"):
                bad = responses.setdefault(
                    "400",
                    {
                        "description": GUARD_400,
                        "content": {"application/json": {"schema": {"$ref": _ERROR_REF}}},
                    },
                )
                if GUARD_400 not in bad["description"]:
                    bad["description"] += f"; or {GUARD_400[0].lower()}{GUARD_400[1:]}"
            response = responses.get("422")
            if response is None:
                continue
            if response.get("description") in (None, "Validation Error"):  # FastAPI's own
                response["description"] = DESCRIPTIONS[422]
            response["content"] = {"application/json": {"schema": {"$ref": _ERROR_REF}}}
    for name in ("HTTPValidationError", "ValidationError"):
        components.pop(name, None)
    return schema


def install(app: FastAPI) -> None:
    """Answer a wrong method with the path's whole ``Allow``, and document every error as an
    :class:`Error`."""
    app.add_exception_handler(405, _method_not_allowed)
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = _documented_errors(build)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
