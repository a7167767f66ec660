"""Fields: upload (the plain-text folder's files, or one GeoJSON/KML/TASKDATA file), list,
show (geometry in WGS84 and the field frame, the pass plan), delete."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, File, Form, HTTPException, Response, UploadFile
from fastapi.responses import JSONResponse
from pydantic import Field as PydField
from starlette.concurrency import run_in_threadpool

from rowpilot.api import reads, schemas
from rowpilot.api.deps import FieldId, Operator, Strict, Sys
from rowpilot.api.errors import errors
from rowpilot.api.reads import ChoiceNeeded, prepare_upload
from rowpilot.field.derive import DeriveOptions
from rowpilot.field.validate import MAX_LOCAL_M, MAX_VERTICES
from rowpilot.planning.route import turn_room
from rowpilot.runs.store import ConflictError

router = APIRouter(prefix="/api/fields", tags=["fields"])


@router.post(
    "",
    status_code=201,
    response_model=schemas.FieldCreated,
    responses={
        **errors(
            400,
            401,
            (409, "a field of that name exists"),
            413,
            503,
        ),
        422: {
            "model": schemas.FieldImportError,
            "description": "not a field: `detail` names the file and line or feature; a file "
            "of several fields also lists them in `choices`, to pick one with the form field "
            "feature",
        },
    },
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
    headland_width_m: Annotated[
        float | None,
        Form(
            gt=0.0,
            le=100.0,
            description="derive the headlands and rows from the file's boundary alone (a farm "
            "export): the headland width in metres, square to the boundary",
        ),
    ] = None,
    row_bearing_deg: Annotated[
        float | None,
        Form(
            ge=0.0,
            le=360.0,
            description="with headland_width_m: the rows' bearing, degrees clockwise from north "
            "(default: the file's guidance line, else the longest boundary edge)",
        ),
    ] = None,
) -> dict[str, Any]:
    """Import a field; validation errors come back as 422 naming file and line or feature.
    A boundary alone (as farm software exports it) becomes a field with ``headland_width_m``."""
    if row_bearing_deg is not None and headland_width_m is None:
        raise HTTPException(
            422,
            detail="row_bearing_deg sets the rows of a derived field: send headland_width_m too",
        )
    derive = (
        None
        if headland_width_m is None
        else DeriveOptions(headland_width_m, row_bearing_deg, turn_room)
    )
    # The guard refused a body over UPLOAD_BODY_LIMIT before it was read; what came is parsed
    # and checked in the worker process, so a large file never holds up the e-stop or the loop.
    got = [(f.filename or "upload", await f.read()) for f in files]
    pick: int | str | None = int(feature) if feature and feature.isdigit() else feature
    prepared = await system.worker.run(prepare_upload, got, name, pick, derive)
    if isinstance(prepared, str):
        raise HTTPException(422, detail=prepared)
    if isinstance(prepared, ChoiceNeeded):
        body = schemas.FieldChoices(
            detail=prepared.message,
            choices=[
                schemas.FieldChoiceItem(
                    index=c.index,
                    name=c.name,
                    area_ha=c.area_ha,
                    inner_rings=c.inner_rings,
                    outline=[list(p) for p in c.outline],
                )
                for c in prepared.choices
            ],
        )
        return JSONResponse(body.model_dump(), status_code=422)  # type: ignore[return-value]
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


@router.get(
    "/{field_id}/coverage",
    response_model=schemas.FieldCoverage,
    responses=errors(404, (409, "the stored field no longer passes the checks"), 503),
)
async def get_field_coverage(field_id: FieldId, system: Sys) -> Response:
    """What the field's runs worked together: the union of their hoe swaths against all the
    field's planned passes, the worked part per pass, and the strips missed (over 5 cm wide)
    where a run went past and none worked them."""
    got = await system.worker.run(reads.field_coverage, str(system.settings.db_path), field_id)
    if got is None:
        raise HTTPException(404, detail=f"no field {field_id}")
    return Response(got, media_type="application/json")


#: A vertex in the edited field's frame (m): finite, and within the distance no field reaches.
_Vertex = Annotated[
    list[Annotated[float, PydField(ge=-MAX_LOCAL_M, le=MAX_LOCAL_M)]],
    PydField(min_length=2, max_length=2),
]


class FieldEdit(Strict):
    """A stored field edited in the console: its whole boundary, and the headland width and row
    bearing its headlands and rows are derived with."""

    outline: list[_Vertex] = PydField(
        min_length=3,
        max_length=MAX_VERTICES,
        description="the whole boundary, vertices in the edited field's frame (m), no closing "
        "vertex",
    )
    no_go: (
        Annotated[
            list[Annotated[list[_Vertex], PydField(min_length=3, max_length=MAX_VERTICES)]],
            PydField(max_length=100),
        ]
        | None
    ) = PydField(
        default=None,
        description="the no-go zones (ponds, poles), each a ring in the edited field's frame; "
        "null: keep the field's",
    )
    headland_width_m: float = PydField(gt=0.0, le=100.0)
    row_bearing_deg: float | None = PydField(
        default=None,
        ge=0.0,
        le=360.0,
        description="null: the field's guidance line if it has one, else its rows' bearing",
    )
    name: str | None = PydField(
        default=None,
        min_length=1,
        max_length=100,
        description="the new version's name (default: the field's, with its version number)",
    )


_EDIT_ERRORS = errors(
    400, 401, (404, "no such field"), (422, "the edit cannot make a field: `detail` says why"), 503
)


@router.post(
    "/{field_id}/preview",
    response_model=schemas.FieldDetail,
    responses=_EDIT_ERRORS,
)
async def preview_field(field_id: FieldId, edit: FieldEdit, system: Sys, _: Operator) -> Response:
    """The field an edit makes (headlands, rows, pass plan), in the edited field's frame, not
    stored: what the console draws while the operator drags a vertex."""
    got = await system.worker.run(
        reads.edited_field, str(system.settings.db_path), field_id, edit.model_dump()
    )
    if got is None:
        raise HTTPException(404, detail=f"no field {field_id}")
    if isinstance(got, str):
        raise HTTPException(422, detail=got)
    return Response(got.detail, media_type="application/json")


@router.post(
    "/{field_id}/versions",
    status_code=201,
    response_model=schemas.FieldVersionCreated,
    responses=errors(
        400,
        401,
        (404, "no such field"),
        (409, "a field of that name exists"),
        (422, "the edit cannot make a field: `detail` says why"),
        503,
    ),
)
async def save_field_version(
    field_id: FieldId, edit: FieldEdit, system: Sys, _: Operator
) -> dict[str, Any]:
    """Store an edit as the next version of the field (a new field: runs keep pointing at the
    version they drove)."""
    row = await run_in_threadpool(system.store.get_field, field_id)
    nxt = await run_in_threadpool(system.store.next_version, field_id)
    if row is None or nxt is None:
        raise HTTPException(404, detail=f"no field {field_id}")
    lineage, version = nxt
    body = edit.model_dump()
    if edit.name is None:
        base = row["name"] if row["version"] == 1 else row["name"].rsplit(" (v", 1)[0]
        body["name"] = f"{base} (v{version})"
    got = await system.worker.run(reads.edited_field, str(system.settings.db_path), field_id, body)
    if got is None:
        raise HTTPException(404, detail=f"no field {field_id}")
    if isinstance(got, str):
        raise HTTPException(422, detail=got)
    try:
        new_id = await run_in_threadpool(system.add_checked, got.name, got.geojson, field_id)
    except ConflictError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    # The store numbered it in its write (an edit stored meanwhile takes the number first).
    stored = await run_in_threadpool(system.store.get_field, new_id)
    return {
        "id": new_id,
        "name": got.name,
        "passes": got.passes,
        "version": stored["version"] if stored else version,
        "lineage": lineage,
    }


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
