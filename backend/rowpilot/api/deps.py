"""Dependencies shared by the routers, as ``Annotated`` aliases (tests swap the system)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request
from pydantic import BaseModel, ConfigDict

from rowpilot.api.auth import token_matches
from rowpilot.api.system import System


def get_system(request: Request) -> System:
    """The running system."""
    return request.app.state.system


def require_operator(request: Request) -> None:
    """Refuse a control call without the operator token."""
    system = get_system(request)
    if not token_matches(request.headers.get("authorization"), system.token):
        raise HTTPException(
            status_code=401,
            detail="operator token required: send 'Authorization: Bearer <token>'",
            headers={"WWW-Authenticate": "Bearer"},
        )


#: SQLite's largest integer: ids beyond it cannot exist, and must not reach the database.
MAX_ID = 2**63 - 1

Sys = Annotated[System, Depends(get_system)]
FieldId = Annotated[int, Path(ge=1, le=MAX_ID, description="a stored field's id")]
RunId = Annotated[int, Path(ge=1, le=MAX_ID, description="a stored run's id")]
Operator = Annotated[None, Depends(require_operator)]


class Strict(BaseModel):
    """Request bodies: strict types (no 'false' as a number), no unknown keys."""

    model_config = ConfigDict(strict=True, extra="forbid")
