"""Dependencies shared by the routers, as ``Annotated`` aliases (tests swap the system)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, HTTPException, Path, Request, Security
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, ConfigDict, field_validator

from rowpilot.api.auth import token_matches
from rowpilot.api.system import System


def get_system(request: Request) -> System:
    """The running system."""
    return request.app.state.system


#: The operator token as the OpenAPI schema declares it (``require_operator`` checks it).
OPERATOR_TOKEN = HTTPBearer(
    scheme_name="operator",
    description="the operator token: `Authorization: Bearer <token>`",
    auto_error=False,
)


def require_operator(
    request: Request,
    _declared: Annotated[HTTPAuthorizationCredentials | None, Security(OPERATOR_TOKEN)],
) -> None:
    """Refuse a control call without the operator token."""
    system = get_system(request)
    if not token_matches(request.headers.get("authorization"), system.token):
        raise HTTPException(
            status_code=401,
            detail="operator token required: send 'Authorization: Bearer <token>'",
            headers={"WWW-Authenticate": "Bearer"},
        )


#: The largest integer a JSON number holds exactly (JavaScript's ``Number.MAX_SAFE_INTEGER``;
#: SQLite's ids stop at 2**63 - 1, which a double rounds up): ids beyond it cannot exist.
MAX_ID = 2**53 - 1

Sys = Annotated[System, Depends(get_system)]
FieldId = Annotated[int, Path(ge=1, le=MAX_ID, description="a stored field's id")]
RunId = Annotated[int, Path(ge=1, le=MAX_ID, description="a stored run's id")]
Operator = Annotated[None, Depends(require_operator)]


class Strict(BaseModel):
    """Request bodies: strict types (no 'false' as a number), no unknown keys, no infinities or
    NaN (Python's JSON reader accepts ``Infinity`` and ``NaN``; JSON has neither)."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _integral_floats(cls, value: Any) -> Any:
        # JSON has one number type and JSON Schema's integer admits 2.0: it is the integer 2
        # (2.5, "2" and true stay refused where an integer is due).
        return int(value) if isinstance(value, float) and value.is_integer() else value
