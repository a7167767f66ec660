"""Fields: upload (the plain-text folder's files, or one GeoJSON/KML/TASKDATA file), list,
show (geometry in WGS84 and the field frame, the pass plan), delete."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, File, Form, HTTPException, Response, UploadFile
from starlette.concurrency import run_in_threadpool

from rowpilot.api import reads, schemas
from rowpilot.api.deps import FieldId, Operator, Sys
from rowpilot.api.errors import errors
from rowpilot.field.upload import prepare_upload
from rowpilot.runs.store import ConflictError

router = APIRouter(prefix="/api/fields", tags=["fields"])


@router.post(
    "",
    status_code=201,
    response_model=schemas.FieldCreated,
    responses=errors(
        400,
        401,
        (409, "a field of that name exists"),
        413,
        (422, "not a field: `detail` names the file and line or feature"),
        503,
    ),
)
async def upload_field(
    system: Sys,
    _: Operator,
    files: Annotated[
        list[UploadFile], File(description="the folder's files, or one file", min_length=1)
    ],
    name: Annotated[str | None, Form()] = None,
    feature: Annotated[
        str | None,
        Form(
            max_length=200,
            description="which field of several in a GeoJSON or KML file: its number (from 1) "
            "or its name",
        ),
    ] = None,
) -> dict[str, Any]:
    """Import a field; validation errors come back as 422 naming file and line or feature."""
    # The guard refused a body over UPLOAD_BODY_LIMIT before it was read; what came is parsed
    # and checked in the worker process, so a large file never holds up the e-stop or the loop.
    got = [(f.filename or "upload", await f.read()) for f in files]
    pick: int | str | None = int(feature) if feature and feature.isdigit() else feature
    prepared = await system.worker.run(prepare_upload, got, name, pick)
    if isinstance(prepared, str):
        raise HTTPException(422, detail=prepared)
    try:
        field_id = await run_in_threadpool(system.add_checked, prepared.name, prepared.geojson)
    except ConflictError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"id": field_id, "name": prepared.name, "passes": prepared.passes}


@router.get("", response_model=list[schemas.FieldListItem])
def list_fields(system: Sys) -> list[dict[str, Any]]:
    """Stored fields."""
    return system.store.list_fields()


@router.get(
    "/{field_id}",
    response_model=schemas.FieldDetail,
    responses=errors(404, (409, "the stored field no longer passes the checks"), 503),
)
async def get_field(field_id: FieldId, system: Sys) -> Response:
    """A field's geometry and pass plan (made in a worker process: a large field's plan takes
    a while)."""
    got = await system.worker.run(reads.field_detail, str(system.settings.db_path), field_id)
    if got is None:
        raise HTTPException(404, detail=f"no field {field_id}")
    return Response(got, media_type="application/json")


@router.delete(
    "/{field_id}",
    status_code=204,
    responses=errors(401, 404, (409, "a run in progress uses the field")),
)
def delete_field(field_id: FieldId, system: Sys, _: Operator) -> None:
    """Delete a field (runs that drove it stay in the history)."""
    run = system.loop.run
    if run is not None and run.field_id == field_id:
        raise HTTPException(409, detail=f"field {field_id} is being driven by run {run.id}")
    try:
        deleted = system.store.delete_field(field_id)
    except ConflictError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    if not deleted:
        raise HTTPException(404, detail=f"no field {field_id}")
    system.fields.pop(field_id, None)
