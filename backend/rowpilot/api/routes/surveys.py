"""Surveys: capture the robot's GNSS position as P1–P8 or A–D, fix points, make a field."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import Field as PydField

from rowpilot.api import schemas
from rowpilot.api.deps import Operator, Strict, Sys
from rowpilot.field import FieldError
from rowpilot.field.model import FieldSettings, TurnDirection
from rowpilot.live import ControlError
from rowpilot.planning import plan_passes
from rowpilot.runs.store import ConflictError
from rowpilot.survey import LABEL_MEANING, LABELS, Survey, SurveyError

router = APIRouter(prefix="/api/surveys", tags=["surveys"])


class NewSurvey(Strict):
    """A survey to start."""

    name: str
    working_width_m: float | None = PydField(default=None, gt=0)
    first_turn: TurnDirection | None = None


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


def _load(system: Any, name: str) -> Survey:
    try:
        return system.surveys.load(name)
    except SurveyError as exc:
        raise HTTPException(404, detail=str(exc)) from None


@router.post("", status_code=201, response_model=schemas.SurveyView)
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


@router.get("")
def list_surveys(system: Sys) -> list[str]:
    """Stored surveys."""
    return system.surveys.names()


@router.get("/{name}", response_model=schemas.SurveyView)
def get_survey(name: str, system: Sys) -> dict[str, Any]:
    """A survey's points and what is missing."""
    return _view(_load(system, name))


@router.post("/{name}/points/{label}", response_model=schemas.SurveyView)
async def capture_point(
    name: str, label: str, body: Capture, system: Sys, _: Operator
) -> dict[str, Any]:
    """Capture the robot's current GNSS position, averaged over ``samples`` readings; refused
    without an RTK fixed solution unless ``force``."""
    survey = _load(system, name)
    if label not in LABELS:
        raise HTTPException(422, detail=f"unknown survey point {label!r} (use {', '.join(LABELS)})")
    try:
        point = await asyncio.to_thread(system.loop.capture, body.samples)
        survey = survey.capture(label, point, force=body.force)
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    except SurveyError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    system.surveys.save(survey)
    return _view(survey)


@router.delete("/{name}/points/{label}", response_model=schemas.SurveyView)
def delete_point(name: str, label: str, system: Sys, _: Operator) -> dict[str, Any]:
    """Delete a captured point (to capture it again)."""
    survey = _load(system, name)
    try:
        survey = survey.remove(label)
    except SurveyError as exc:
        raise HTTPException(404, detail=str(exc)) from None
    system.surveys.save(survey)
    return _view(survey)


@router.post("/{name}/field", status_code=201, response_model=schemas.FieldCreated)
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
