"""Runs: start an autonomous run, pause, resume, stop; the stored runs, their decimated samples,
events, and exports (GeoJSON track, CSV, MCAP for Foxglove)."""

from __future__ import annotations

import contextlib
import logging
import time
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, Response
from pydantic import Field as PydField

from rowpilot.api import reads, schemas
from rowpilot.api.deps import MAX_ID, Operator, RunId, Strict, Sys
from rowpilot.api.errors import errors
from rowpilot.api.routes.planning import MIN_SPEED_MPS, with_gnss, with_margin
from rowpilot.events import Event, EventKind
from rowpilot.field.model import TurnDirection
from rowpilot.field.validate import MAX_BOUNDARY_MARGIN_M
from rowpilot.gnss_policy import DegradedMode, policy_from
from rowpilot.live import ControlError
from rowpilot.planning.mission import Mission
from rowpilot.route_check import check_route
from rowpilot.runs.resume import ResumeError, resume_point
from rowpilot.runs.store import StoreError
from rowpilot.runs.writes import RESUMABLE
from rowpilot.supervisor import MissionKind

router = APIRouter(prefix="/api/runs", tags=["runs"])
log = logging.getLogger("rowpilot")


class NewRun(Strict):
    """An autonomous run to start."""

    field_id: int = PydField(ge=1, le=MAX_ID)
    first_turn: TurnDirection | None = None
    speed_mps: float | None = PydField(default=None, ge=MIN_SPEED_MPS, le=2.0)
    passes: int | None = PydField(default=None, ge=1, le=1000)
    mission: MissionKind | None = PydField(
        default=None,
        description="gps (the default): path following by RTK-GPS; map-rows: the same while "
        "mapping the crop rows by camera (the paper's mission); follow-rows: the hoe follows the "
        "rows by camera, GPS for the headland turns",
    )
    boundary_margin_m: float | None = PydField(
        default=None,
        ge=0.0,
        le=MAX_BOUNDARY_MARGIN_M,
        description="how far the robot may reach beyond the field and headlands where no fence "
        "or ditch bounds them (the paper's remedy, §5); default: the field's (else 0)",
    )
    gnss_degraded: DegradedMode | None = PydField(
        default=None,
        description="what the robot does while the fix is below RTK fixed: hold (stand until "
        "RTK has been fixed for the field's gnss_fixed_s), slow (on at gnss_slow_mps, the errors "
        "zeroed), drive (the paper's: on at the set speed, the errors zeroed); default: the "
        "field's (else hold)",
    )
    finish: bool = PydField(
        default=False,
        description="finish the field: work the first stretch of passes its runs have not "
        "worked (each under 98 % of its strip, GET /api/fields/{field_id}/coverage), from its "
        "first pass to its last, the first taken up where its work from its start ends (the "
        "robot driven there along it with the hoe raised); worked passes are not driven again "
        "(a later stretch is the next finishing run's); 409 when every pass is worked",
    )
    allow_misfit: bool = PydField(
        default=False,
        description="start even though the route does not fit the robot (GET "
        "/api/fields/{field_id}/route): the operator's explicit override, stored with the run "
        "and logged as its first event; StopOutsideField still stops the robot where it leaves "
        "the field",
    )


@router.post(
    "",
    status_code=201,
    response_model=schemas.RunStarted,
    responses=errors(
        400,
        401,
        404,
        (
            409,
            "a run is in progress, the emergency stop is engaged, the run store cannot write, "
            "or the stored field no longer passes the checks",
        ),
        413,
        (
            422,
            "invalid request, or the route does not fit the robot: `detail` says `route does "
            "not fit:` and names every pass and turn that does not, where and by how much "
            "(start it all the same with `allow_misfit`)",
        ),
        507,
    ),
)
def start_run(body: NewRun, system: Sys, _: Operator) -> dict[str, Any]:
    """Put the robot at the first pass of the field and drive it autonomously — if the route
    fits the robot (the route check, GET /api/fields/{field_id}/route, with the default turn
    generator at the run's speed), or the operator overrides it with ``allow_misfit``."""
    field = system.field(body.field_id)
    if field is None:
        raise HTTPException(404, detail=f"no field {body.field_id}")
    field = with_gnss(with_margin(field, body.boundary_margin_m), body.gnss_degraded)
    speed = body.speed_mps if body.speed_mps is not None else field.settings.speed_mps
    turn = body.first_turn or field.first_turn
    mission: MissionKind = body.mission or "gps"
    loop = system.loop
    with loop.lock:
        busy = loop.start_refusal()
    if busy:
        raise HTTPException(409, detail=busy)
    passes, first_pass, from_m = body.passes, 0, 0.0
    if body.finish:
        left = reads.passes_left(str(system.settings.db_path), body.field_id, turn)
        if left is None:
            raise HTTPException(409, detail=f"field {body.field_id} is worked whole: no pass left")
        first_pass, last, from_m = left
        passes = last + 1 if passes is None else min(passes, last + 1)
        if first_pass >= passes:
            raise HTTPException(409, detail=f"no pass left within the first {passes}")
    # The route as the served robot drives it: FollowHeadlandPath's default generator (auto).
    fit = check_route(Mission.for_run(field, turn, passes), loop.vehicle, "auto", speed)
    misfit = None if fit.fits else fit.shortfall()
    if misfit is not None and not body.allow_misfit:
        raise HTTPException(422, detail=f"route does not fit: {misfit}")
    settings = {
        "first_turn": turn,
        "speed_mps": speed,
        "passes": passes,
        "first_pass": first_pass + 1,
        "first_pass_from_m": round(from_m, 3),
        "field_name": field.name,
        "mission": mission,
        "boundary_margin_m": field.settings.margin_m,
        "gnss_degraded": policy_from(field.settings.gnss_degraded, None, None).degraded,
        "allow_misfit": body.allow_misfit,
        "route_misfit": misfit,
    }
    # The run row is written outside the loop's lock: the control loop never waits for SQLite.
    try:
        run_id = system.store.create_run(body.field_id, settings, time.time())
    except StoreError as exc:
        raise HTTPException(507, detail=f"the run store cannot write: {exc}") from None
    if system.viewer is not None:
        system.viewer.set_field(field)
    try:
        started = loop.start_run(
            run_id, body.field_id, field, turn, speed, passes, mission, first_pass, from_m
        )
    except ControlError as exc:
        with contextlib.suppress(StoreError):  # the refusal is the answer; the row may stay
            system.store.set_status(run_id, "aborted", outcome=str(exc), ended_at=time.time())
        raise HTTPException(409, detail=str(exc)) from None
    if misfit is not None:
        _log_misfit(system, run_id, started.started_t, misfit)
    return {"id": run_id}


def _log_misfit(system: Any, run_id: int, t_s: float, misfit: str) -> None:
    """The operator's override, as the run's first event: replay shows the run was started
    over a route that does not fit."""
    text = f"run started over a route that does not fit (allow_misfit): {misfit}"
    log.warning("run %d: %s", run_id, text)
    event = Event(t_s, EventKind.MODE, text, None, {"allow_misfit": True, "route": misfit})
    with contextlib.suppress(StoreError):  # a store that cannot write pauses the run anyway
        system.writer.add_event(run_id, event)


#: What stop, pause and resume may answer besides their result.
_NOT_NOW = errors(401, (409, "the run is not in progress, or not in a state that allows it"))


def _control(system: Any, run_id: int, action: str) -> dict[str, Any]:
    loop = system.loop
    try:
        if action == "stop_run":
            done = loop.stop_run(run_id=run_id)
        else:
            done = getattr(loop, action)(run_id)
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"id": run_id, "action": action, **done}


@router.post("/{run_id}/stop", response_model=schemas.RunControlResult, responses=_NOT_NOW)
def stop_run(run_id: RunId, system: Sys, _: Operator) -> dict[str, Any]:
    """End the run; the robot stands still in manual mode."""
    return _control(system, run_id, "stop_run")


@router.post("/{run_id}/pause", response_model=schemas.RunControlResult, responses=_NOT_NOW)
def pause_run(run_id: RunId, system: Sys, _: Operator) -> dict[str, Any]:
    """Hold the robot where it is."""
    return _control(system, run_id, "pause")


@router.post(
    "/{run_id}/resume",
    response_model=schemas.RunControlResult,
    responses=errors(
        401,
        404,
        (
            409,
            "the run is neither paused, stopped nor interrupted, has no work left or no cursor "
            "to resume from, the robot is not where it can join the work, another run is in "
            "progress, or an emergency stop is engaged",
        ),
    ),
)
def resume_run(run_id: RunId, system: Sys, _: Operator) -> dict[str, Any]:
    """Go on after a pause; or take up a stopped or interrupted run (the server stopped or was
    killed while it ran) where its last stored sample left it. The robot goes on from where it
    is: on its pass behind that point it drives on, a little ahead of it (up to 5 m) it backs
    up with the hoe raised until the hoe is there, and it holds until the hoe is down, so that
    it works on from the point where it stopped; anywhere else the resume is refused (409),
    saying where the robot should be. After a server restart the simulator is put back where
    the record says it was (a real robot is where it is)."""
    live = system.loop.run
    if live is not None and live.id == run_id:
        return _control(system, run_id, "resume")
    run = _run(system, run_id)
    if run["status"] not in RESUMABLE:
        raise HTTPException(
            409,
            detail=(
                f"run {run_id} is {run['status']}: "
                "only a paused, stopped or interrupted run resumes"
            ),
        )
    field = system.field(run["field_id"]) if run["field_id"] is not None else None
    if field is None:
        raise HTTPException(404, detail=f"run {run_id}'s field is gone")
    st = run["settings"] or {}
    field = with_gnss(with_margin(field, st.get("boundary_margin_m")), st.get("gnss_degraded"))
    count = Mission.for_run(field, st.get("first_turn"), st.get("passes")).pass_count
    t_last = run["t_last"]
    samples = system.store.samples(run_id, None if t_last is None else t_last - 30.0)
    events = system.store.events(run_id, kinds=[EventKind.HEADLAND_PATH.value])
    try:
        point = resume_point(run_id, count, samples, events)
    except ResumeError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    loop = system.loop
    with loop.lock:
        busy = loop.start_refusal()
    if busy:
        raise HTTPException(409, detail=busy)
    gap_s = max(1.0, time.time() - (run["ended_at"] or time.time()))
    try:
        system.store.reopen_run(run_id)
    except StoreError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    try:
        loop.resume_stored(run_id, run["field_id"], field, st, point, gap_s)
    except ControlError as exc:
        with contextlib.suppress(StoreError):  # as it was: the refusal is the answer
            system.store.set_status(
                run_id, run["status"], outcome=run["outcome"], ended_at=run["ended_at"]
            )
        raise HTTPException(409, detail=str(exc)) from None
    log.info("run %d resumed at pass %d (%d done)", run_id, point.pass_index + 1, point.passes_done)
    return {"id": run_id, "action": "resume", "status": "running", "reason": None, "stored": True}


@router.get("", response_model=list[schemas.Run])
def list_runs(system: Sys) -> list[dict[str, Any]]:
    """Stored runs, newest first."""
    return system.store.list_runs()[::-1]


def _run(system: Any, run_id: int) -> dict[str, Any]:
    run = system.store.get_run(run_id)
    if run is None:
        raise HTTPException(404, detail=f"no run {run_id}")
    return run


@router.get("/{run_id}", response_model=schemas.RunDetail, responses=errors(404))
def get_run(run_id: RunId, system: Sys) -> dict[str, Any]:
    """Settings, status, outcome and paper-style statistics of a run (and, for the run in
    progress, why it is paused)."""
    out = _run(system, run_id)
    live = system.loop.run
    if live is not None and live.id == run_id:
        # The loop's word: the store may not have the latest transition yet (or cannot write).
        out["status"], out["pause_reason"] = live.status, live.pause_reason
    return out


#: The most samples one call returns: a larger window comes in pages (see ``Link``).
MAX_SAMPLES = 10_000
#: The most events one call returns.
MAX_EVENTS = 10_000

#: A time window's ends (s on the run's clock), finite.
TimeFrom = Annotated[float | None, Query(alias="from", allow_inf_nan=False)]
TimeTo = Annotated[float | None, Query(alias="to", allow_inf_nan=False)]
#: Rows at ``from`` that an earlier page gave already (the ``Link`` header says how many).
Skip = Annotated[int, Query(ge=0, le=10_000_000)]

_PAGED = {
    200: {
        "description": "the rows, in time order",
        "headers": {
            "Link": {
                "description": 'when more rows follow: `<URL>; rel="next"`, the next page',
                "schema": {"type": "string"},
            }
        },
    },
    **errors(404, 503),
}


def _page(request: Request, run_id: int, got: reads.Page | None) -> Response:
    if got is None:
        raise HTTPException(404, detail=f"no run {run_id}")
    body, t_next, same = got
    headers = None
    if t_next is not None:
        url = request.url.include_query_params(**{"from": repr(t_next), "skip": same})
        if not same:
            url = url.remove_query_params("skip")
        headers = {"Link": f'<{url.path}?{url.query}>; rel="next"'}
    return Response(body, media_type="application/json", headers=headers)


async def _export(system: Any, run_id: int, kind: str) -> bytes:
    got = await system.worker.run(reads.exported, str(system.settings.db_path), run_id, kind)
    if got is None:
        gone = "" if kind in ("geojson", "rows.geojson", "csv", "mcap") else " (or its field)"
        raise HTTPException(404, detail=f"no run {run_id}{gone}")
    return bytes(got)


def _zip(description: str) -> dict[int | str, dict[str, Any]]:
    return {
        200: {
            "description": description,
            "content": {"application/zip": {"schema": {"type": "string", "format": "binary"}}},
        },
        **errors(404, 503),
    }


@router.get("/{run_id}/samples", response_model=list[schemas.Sample], responses=_PAGED)
async def get_samples(
    run_id: RunId,
    system: Sys,
    request: Request,
    t_from: TimeFrom = None,
    t_to: TimeTo = None,
    max_points: Annotated[int | None, Query(alias="max", ge=2, le=MAX_SAMPLES)] = None,
    skip: Skip = 0,
) -> Response:
    """Samples in a time window: decimated on the server to at most ``max``; without ``max``
    every sample, at most 10 000 a call, and a ``Link`` header to the next page."""
    db = str(system.settings.db_path)
    got = await system.worker.run(
        reads.samples, db, run_id, t_from, t_to, max_points, MAX_SAMPLES, skip
    )
    return _page(request, run_id, got)


@router.get("/{run_id}/events", response_model=list[schemas.RunEvent], responses=_PAGED)
async def get_events(
    run_id: RunId,
    system: Sys,
    request: Request,
    t_from: TimeFrom = None,
    t_to: TimeTo = None,
    skip: Skip = 0,
) -> Response:
    """Events (behaviour switches, headland paths, stops) in a time window, at most 10 000 a
    call (a ``Link`` header to the next page)."""
    db = str(system.settings.db_path)
    got = await system.worker.run(reads.events, db, run_id, t_from, t_to, MAX_EVENTS, skip)
    return _page(request, run_id, got)


@router.get("/{run_id}/coverage", response_model=schemas.Coverage, responses=errors(404, 503))
async def get_coverage(run_id: RunId, system: Sys) -> Response:
    """What the run worked: the hoe's swath (working width, at the hoe, while the hitch is
    down) against the planned passes' strips in the main field — target and worked area, the
    worked part per pass, the area worked twice, and the gaps over 5 cm wide as GeoJSON; from
    the GNSS-measured poses, and from the simulator's true ones under ``true``."""
    db = str(system.settings.db_path)
    got = await system.worker.run(reads.run_coverage, db, run_id)
    if got is None:
        raise HTTPException(404, detail=f"no run {run_id}")
    return Response(bytes(got), media_type="application/json")


@router.get(
    "/{run_id}/export.geojson",
    response_model=schemas.GeoJsonFeatureCollection,
    responses=errors(404, 503),
)
async def export_geojson(run_id: RunId, system: Sys) -> Response:
    """The driven track as GeoJSON."""
    return Response(await _export(system, run_id, "geojson"), media_type="application/json")


@router.get(
    "/{run_id}/export.rows.geojson",
    response_model=schemas.GeoJsonFeatureCollection,
    responses=errors(404, 503),
)
async def export_rows_geojson(run_id: RunId, system: Sys) -> Response:
    """The crop rows mapped in the run (map-rows and follow-rows missions) as GeoJSON: per
    pass the row map (``mapped_row``: a LineString of the positions fused, vertices every
    10 cm) and the positions as mapped (``mapped_row_points``: a MultiPoint)."""
    body = await _export(system, run_id, "rows.geojson")
    return Response(body, media_type="application/json")


@router.get(
    "/{run_id}/export.worked.geojson",
    response_model=schemas.GeoJsonFeatureCollection,
    responses=errors(404, 503),
)
async def export_worked_geojson(run_id: RunId, system: Sys) -> Response:
    """The worked area as GeoJSON: a ``worked`` feature (a MultiPolygon, with the run, the
    field, the working width and the figures) and a ``gap`` feature per strip missed."""
    body = await _export(system, run_id, "worked.geojson")
    return Response(
        body,
        media_type="application/json",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}-worked.geojson"'},
    )


@router.get(
    "/{run_id}/export.worked.shp.zip",
    response_class=Response,
    responses=_zip("two polygon shapefiles, the worked area and the gaps, WGS84"),
)
async def export_worked_shapefile(run_id: RunId, system: Sys) -> Response:
    """The worked area as an ESRI shapefile: a zip of ``run-N-worked`` and ``run-N-gaps``
    (``.shp``, ``.shx``, ``.dbf``, ``.prj`` WGS84, ``.cpg``)."""
    return Response(
        await _export(system, run_id, "worked.shp.zip"),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}-worked.zip"'},
    )


@router.get(
    "/{run_id}/export.isoxml.zip",
    response_class=Response,
    responses=_zip("ISO 11783-10 task data: TASKDATA/TASKDATA.XML, TLG00001.XML, TLG00001.BIN"),
)
async def export_isoxml(run_id: RunId, system: Sys) -> Response:
    """The run as an ISO 11783-10 task for farm software: the field as a partfield, the robot
    as a device logging its work state (DDI 141) and working width (DDI 67), and a TimeLog of
    the hoe's position and state per sample."""
    return Response(
        await _export(system, run_id, "isoxml.zip"),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}-taskdata.zip"'},
    )


@router.get(
    "/{run_id}/export.csv",
    response_class=Response,
    responses={
        200: {
            "description": "every sample, one row each, with a header row",
            "content": {"text/csv": {"schema": {"type": "string"}}},
        },
        **errors(404, 503),
    },
)
async def export_csv(run_id: RunId, system: Sys) -> Response:
    """Every sample as CSV."""
    return Response(
        await _export(system, run_id, "csv"),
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
        },
        **errors(404, 503),
    },
)
async def export_mcap(run_id: RunId, system: Sys) -> Response:
    """The run as MCAP (JSON channels /telemetry and /events; opens in Foxglove)."""
    return Response(
        await _export(system, run_id, "mcap"),
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.mcap"'},
    )
