"""Runs: start an autonomous run, pause, resume, stop; the stored runs, their decimated samples,
events, and exports (GeoJSON track, CSV, MCAP for Foxglove)."""

from __future__ import annotations

import time
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Response
from pydantic import Field as PydField

from rowpilot.api import schemas
from rowpilot.api.deps import MAX_ID, Operator, RunId, Strict, Sys
from rowpilot.field.model import TurnDirection
from rowpilot.live import ControlError
from rowpilot.runs import export
from rowpilot.supervisor import MissionKind

router = APIRouter(prefix="/api/runs", tags=["runs"])


class NewRun(Strict):
    """An autonomous run to start."""

    field_id: int = PydField(ge=1, le=MAX_ID)
    first_turn: TurnDirection | None = None
    speed_mps: float | None = PydField(default=None, gt=0.0, le=2.0)
    passes: int | None = PydField(default=None, ge=1, le=1000)
    mission: MissionKind | None = PydField(
        default=None,
        description="gps (the default): path following by RTK-GPS; map-rows: the same while "
        "mapping the crop rows by camera (the paper's mission); follow-rows: the hoe follows the "
        "rows by camera, GPS for the headland turns",
    )


@router.post("", status_code=201, response_model=schemas.RunStarted)
def start_run(body: NewRun, system: Sys, _: Operator) -> dict[str, Any]:
    """Put the robot at the first pass of the field and drive it autonomously."""
    field = system.field(body.field_id)
    if field is None:
        raise HTTPException(404, detail=f"no field {body.field_id}")
    speed = body.speed_mps if body.speed_mps is not None else field.settings.speed_mps
    turn = body.first_turn or field.first_turn
    mission: MissionKind = body.mission or "gps"
    loop = system.loop
    busy = _busy(loop)
    if busy:
        raise HTTPException(409, detail=busy)
    settings = {
        "first_turn": turn,
        "speed_mps": speed,
        "passes": body.passes,
        "field_name": field.name,
        "mission": mission,
    }
    # The run row is written outside the loop's lock: the control loop never waits for SQLite.
    run_id = system.store.create_run(body.field_id, settings, time.time())
    if system.viewer is not None:
        system.viewer.set_field(field)
    try:
        loop.start_run(run_id, body.field_id, field, turn, speed, body.passes, mission)
    except ControlError as exc:
        system.store.set_status(run_id, "aborted", outcome=str(exc), ended_at=time.time())
        raise HTTPException(409, detail=str(exc)) from None
    return {"id": run_id}


def _busy(loop: Any) -> str | None:
    """Why a run cannot start now, or None."""
    with loop.lock:
        if loop.run is not None:
            return f"run {loop.run.id} is in progress: stop it first"
        active = loop.navigator.stop_emergency.active
        if active:
            return f"emergency stop active ({', '.join(sorted(active))}): reset it first"
    return None


def _control(system: Any, run_id: int, action: str) -> dict[str, Any]:
    loop = system.loop
    run = loop.run
    if run is None or run.id != run_id:
        raise HTTPException(409, detail=f"run {run_id} is not in progress")
    try:
        getattr(loop, action)()
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"id": run_id, "action": action}


@router.post("/{run_id}/stop", response_model=schemas.RunControlResult)
def stop_run(run_id: RunId, system: Sys, _: Operator) -> dict[str, Any]:
    """End the run; the robot stands still in manual mode."""
    return _control(system, run_id, "stop_run")


@router.post("/{run_id}/pause", response_model=schemas.RunControlResult)
def pause_run(run_id: RunId, system: Sys, _: Operator) -> dict[str, Any]:
    """Hold the robot where it is."""
    return _control(system, run_id, "pause")


@router.post("/{run_id}/resume", response_model=schemas.RunControlResult)
def resume_run(run_id: RunId, system: Sys, _: Operator) -> dict[str, Any]:
    """Go on after a pause."""
    return _control(system, run_id, "resume")


@router.get("", response_model=list[schemas.Run])
def list_runs(system: Sys) -> list[dict[str, Any]]:
    """Stored runs, newest first."""
    return system.store.list_runs()


def _run(system: Any, run_id: int) -> dict[str, Any]:
    run = system.store.get_run(run_id)
    if run is None:
        raise HTTPException(404, detail=f"no run {run_id}")
    return run


@router.get("/{run_id}", response_model=schemas.RunDetail)
def get_run(run_id: RunId, system: Sys) -> dict[str, Any]:
    """Settings, status, outcome and paper-style statistics of a run."""
    return _run(system, run_id)


@router.get("/{run_id}/samples", response_model=list[schemas.Sample])
def get_samples(
    run_id: RunId,
    system: Sys,
    t_from: Annotated[float | None, Query(alias="from")] = None,
    t_to: Annotated[float | None, Query(alias="to")] = None,
    max_points: Annotated[int | None, Query(alias="max", ge=2, le=100_000)] = None,
) -> list[dict[str, Any]]:
    """Samples in a time window, decimated on the server to at most ``max``."""
    _run(system, run_id)
    return system.store.samples(run_id, t_from, t_to, max_points)


@router.get("/{run_id}/events", response_model=list[schemas.RunEvent])
def get_events(
    run_id: RunId,
    system: Sys,
    t_from: Annotated[float | None, Query(alias="from")] = None,
    t_to: Annotated[float | None, Query(alias="to")] = None,
) -> list[dict[str, Any]]:
    """Events (behaviour switches, headland paths, stops) in a time window."""
    _run(system, run_id)
    return system.store.events(run_id, t_from, t_to)


@router.get("/{run_id}/export.geojson", response_model=schemas.GeoJsonFeatureCollection)
def export_geojson(run_id: RunId, system: Sys) -> dict[str, Any]:
    """The driven track as GeoJSON."""
    _run(system, run_id)
    return export.run_geojson(system.store, run_id)


@router.get("/{run_id}/export.rows.geojson", response_model=schemas.GeoJsonFeatureCollection)
def export_rows_geojson(run_id: RunId, system: Sys) -> dict[str, Any]:
    """The crop rows mapped in the run (map-rows and follow-rows missions) as GeoJSON: per
    pass the row map (``mapped_row``: a LineString of the positions fused, vertices every
    10 cm) and the positions as mapped (``mapped_row_points``: a MultiPoint)."""
    _run(system, run_id)
    return export.mapped_rows_geojson(system.store, run_id)


@router.get(
    "/{run_id}/export.csv",
    response_class=Response,
    responses={
        200: {
            "description": "every sample, one row each, with a header row",
            "content": {"text/csv": {"schema": {"type": "string"}}},
        }
    },
)
def export_csv(run_id: RunId, system: Sys) -> Response:
    """Every sample as CSV."""
    _run(system, run_id)
    return Response(
        export.run_csv(system.store, run_id),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.csv"'},
    )


@router.get(
    "/{run_id}/export.mcap",
    response_class=Response,
    responses={
        200: {
            "description": "an MCAP file",
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
        }
    },
)
def export_mcap(run_id: RunId, system: Sys) -> Response:
    """The run as MCAP (JSON channels /telemetry and /events; opens in Foxglove)."""
    _run(system, run_id)
    return Response(
        export.run_mcap(system.store, run_id),
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.mcap"'},
    )
