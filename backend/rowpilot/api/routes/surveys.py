"""Surveys: capture the robot's GNSS position as P1–P8 or A–D, fix points, make a field."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import Field as PydField
from pydantic import field_validator
from pydantic_core import PydanticCustomError

from rowpilot.api import schemas
from rowpilot.api.deps import Operator, Strict, Sys
from rowpilot.api.errors import errors
from rowpilot.field import FieldError
from rowpilot.field.model import FieldSettings, TurnDirection
from rowpilot.live import ControlError
from rowpilot.planning import plan_passes
from rowpilot.runs.store import ConflictError
from rowpilot.survey import (
    LABEL_MEANING,
    LABELS,
    Survey,
    SurveyBroken,
    SurveyError,
    SurveyNotFound,
)
from rowpilot.survey.survey import MAX_NAME_LENGTH, check_name

router = APIRouter(prefix="/api/surveys", tags=["surveys"])


class NewSurvey(Strict):
    """A survey to start."""

    name: str = PydField(
        description="letters, digits, '-', '_' or '.', 1 to 100 characters; trimmed",
        # check_name's rule, for the schema only: the validator's message says it better.
        json_schema_extra={
            "pattern": rf"^ *[A-Za-z0-9][A-Za-z0-9_.-]{{0,{MAX_NAME_LENGTH - 1}}} *$"
        },
    )
    working_width_m: float | None = PydField(default=None, gt=0)
    first_turn: TurnDirection | None = None

    @field_validator("name")
    @classmethod
    def _valid_name(cls, name: str) -> str:
        try:
            return check_name(name)
        except SurveyError as exc:
            raise PydanticCustomError("survey_name", str(exc)) from None


class Capture(Strict):
    """How to capture a point."""

    samples: int = PydField(default=10, ge=1, le=600)
    force: bool = False


def _view(s: Survey) -> dict[str, Any]:
    nxt = s.next_label()
    return {
        "name": s.name,
        "created": s.created,
        "points": {
            k: {
                "lat": p.lat,
                "lon": p.lon,
                "fix": p.fix.value,
                "samples": p.samples,
                "time": p.time,
                "std_m": p.std_m,
            }
            for k, p in s.points.items()
        },
        "missing": s.missing(),
        "next": nxt,
        "next_meaning": LABEL_MEANING[nxt] if nxt else None,
        "labels": {k: LABEL_MEANING[k] for k in LABELS},
    }


#: A survey whose file cannot be read answers 409 (it can only be deleted).
_BROKEN = (409, "the survey's file cannot be read")


def _load(system: Any, name: str) -> Survey:
    try:
        return system.surveys.load(name)
    except SurveyBroken as exc:
        raise HTTPException(409, detail=f"survey {name!r} cannot be read: {exc}") from None
    except SurveyError as exc:  # not found, or a name no survey can have
        raise HTTPException(404, detail=str(exc)) from None


@router.post(
    "",
    status_code=201,
    response_model=schemas.SurveyView,
    responses=errors(400, 401, (409, "a survey of that name exists"), 413),
)
def create_survey(body: NewSurvey, system: Sys, _: Operator) -> dict[str, Any]:
    """Start a survey."""
    try:
        s = system.surveys.create(
            body.name,
            FieldSettings(working_width_m=body.working_width_m, first_turn=body.first_turn),
        )
    except SurveyError as exc:
        raise HTTPException(409 if "exists" in str(exc) else 422, detail=str(exc)) from None
    return _view(s)


@router.get("", response_model=list[schemas.SurveyListItem])
def list_surveys(system: Sys) -> list[dict[str, Any]]:
    """Stored surveys, each with the reason its file cannot be read (``broken``, null when it
    can: a broken survey can only be deleted)."""
    return [{"name": n, "broken": why} for n, why in system.surveys.listing()]


@router.get("/{name}", response_model=schemas.SurveyView, responses=errors(404, _BROKEN))
def get_survey(name: str, system: Sys) -> dict[str, Any]:
    """A survey's points and what is missing."""
    return _view(_load(system, name))


@router.delete("/{name}", status_code=204, responses=errors(401, 404))
def delete_survey(name: str, system: Sys, _: Operator) -> None:
    """Delete a survey, readable or broken."""
    try:
        system.surveys.delete(name)
    except SurveyNotFound as exc:
        raise HTTPException(404, detail=str(exc)) from None


@router.post(
    "/{name}/points/{label}",
    response_model=schemas.SurveyView,
    responses=errors(
        400,
        401,
        404,
        (
            409,
            "no RTK fixed solution (without force), too few GNSS readings, or the survey's "
            "file cannot be read",
        ),
        413,
    ),
)
async def capture_point(
    name: str, label: schemas.SurveyLabel, body: Capture, system: Sys, _: Operator
) -> dict[str, Any]:
    """Capture the robot's current GNSS position, averaged over ``samples`` readings; refused
    without an RTK fixed solution unless ``force``."""
    survey = _load(system, name)
    try:
        point = await asyncio.to_thread(system.loop.capture, body.samples)
        survey = survey.capture(label, point, force=body.force)
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    except SurveyError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    system.surveys.save(survey)
    return _view(survey)


@router.delete(
    "/{name}/points/{label}",
    response_model=schemas.SurveyView,
    responses=errors(401, (404, "no such survey, or its point is not captured"), _BROKEN),
)
def delete_point(name: str, label: schemas.SurveyLabel, system: Sys, _: Operator) -> dict[str, Any]:
    """Delete a captured point (to capture it again)."""
    survey = _load(system, name)
    try:
        survey = survey.remove(label)
    except SurveyError as exc:
        raise HTTPException(404, detail=str(exc)) from None
    system.surveys.save(survey)
    return _view(survey)


@router.post(
    "/{name}/field",
    status_code=201,
    response_model=schemas.FieldCreated,
    responses=errors(
        401,
        404,
        (409, "the survey is incomplete, a field of its name exists, or its file cannot be read"),
        (422, "the survey's points do not make a valid field"),
    ),
)
def survey_to_field(name: str, system: Sys, _: Operator) -> dict[str, Any]:
    """Turn a complete survey into a stored field."""
    survey = _load(system, name)
    try:
        field_id, field = system.add_field(survey.to_definition())
    except SurveyError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    except FieldError as exc:
        raise HTTPException(422, detail=str(exc)) from None
    except ConflictError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"id": field_id, "name": field.name, "passes": len(plan_passes(field).passes)}
