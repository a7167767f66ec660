"""Fields: upload (the plain-text folder's files, or one GeoJSON/KML/TASKDATA file), list,
show (geometry in WGS84 and the field frame, the pass plan), delete."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, HTTPException, UploadFile

from rowpilot.api import schemas
from rowpilot.api.deps import FieldId, Operator, Sys
from rowpilot.field import FieldError
from rowpilot.field.errors import Where
from rowpilot.field.geojson import to_geojson
from rowpilot.field.io import format_of, parse_file
from rowpilot.field.model import Field, FieldDefinition, polygon_xy
from rowpilot.field.textdir import (
    FIELD_FILE,
    HEADLAND_FILES,
    PATH_FILE,
    SETTINGS_FILE,
    definition_from_texts,
)
from rowpilot.planning import plan_passes
from rowpilot.planning.summary import summarize
from rowpilot.runs.store import ConflictError

router = APIRouter(prefix="/api/fields", tags=["fields"])

FOLDER_FILES = (FIELD_FILE, *HEADLAND_FILES, PATH_FILE, SETTINGS_FILE)
MAX_UPLOAD_BYTES = 5_000_000


def _definition(files: list[tuple[str, bytes]], name: str | None) -> FieldDefinition:
    if not files:
        raise FieldError(Where("upload"), "no file uploaded")
    names = [n for n, _ in files]
    documents = (".geojson", ".json", ".kml", ".xml")
    if len(files) == 1 and not names[0].lower().endswith((".txt", ".toml")):
        fname, data = files[0]
        if not fname.lower().endswith(documents):
            format_of(Path(fname))  # raises: names the format it does not know
        defn = parse_file(data, fname, format_of(Path(fname)))
        if name or defn.name in ("", "field"):
            defn = FieldDefinition(
                name or Path(fname).stem, defn.boundary, defn.headlands, defn.rows, defn.settings
            )
        return defn
    unknown = [n for n in names if n not in FOLDER_FILES]
    if unknown:
        raise FieldError(
            Where(unknown[0]),
            "not a file of the field folder (field.txt, headland1.txt, headland2.txt, path.txt, "
            "field.toml) — upload either the folder's files or one GeoJSON/KML/TASKDATA file",
        )
    texts = {}
    for fname, data in files:
        try:
            texts[fname] = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise FieldError(Where(fname), f"not UTF-8 text ({exc.reason})") from None
    defn = definition_from_texts(texts, name or "field")
    if name and defn.name != name:  # the upload's name wins over field.toml's
        defn = FieldDefinition(name, defn.boundary, defn.headlands, defn.rows, defn.settings)
    return defn


def field_detail(field_id: int, field: Field) -> dict[str, Any]:
    """A field's geometry (WGS84 GeoJSON and field frame) and pass plan."""
    plan = plan_passes(field)
    summary = summarize(field, plan)
    return {
        "id": field_id,
        "name": field.name,
        "summary": {k: v for k, v in summary.items() if k != "pass_plan"},
        "pass_plan": summary["pass_plan"],
        "geojson": _geojson(field),
        "frame": {
            "origin": summary["origin"],
            "lat0_deg": field.frame.lat0_deg,
            "lon0_deg": field.frame.lon0_deg,
            "x0_m": field.frame.x0_m,
            "y0_m": field.frame.y0_m,
            "main": polygon_xy(field.main).tolist(),
            "headlands": [polygon_xy(h).tolist() for h in field.headlands],
            "rows": [[list(r.start), list(r.end)] for r in field.rows],
        },
    }


def _geojson(field: Field) -> dict[str, Any]:
    return json.loads(to_geojson(field.definition))


@router.post("", status_code=201, response_model=schemas.FieldCreated)
async def upload_field(
    system: Sys,
    _: Operator,
    files: Annotated[list[UploadFile], File(description="the folder's files, or one file")],
    name: Annotated[str | None, Form()] = None,
) -> dict[str, Any]:
    """Import a field; validation errors come back as 422 naming file and line or feature."""
    got = []
    total = 0
    for f in files:
        data = await f.read()
        total += len(data)
        if total > MAX_UPLOAD_BYTES:
            raise HTTPException(413, detail=f"upload larger than {MAX_UPLOAD_BYTES} bytes")
        got.append((f.filename or "upload", data))
    try:
        defn = _definition(got, name)
        field_id, field = system.add_field(defn)
    except FieldError as exc:
        raise HTTPException(422, detail=str(exc)) from None
    except ConflictError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return {"id": field_id, "name": field.name, "passes": len(plan_passes(field).passes)}


@router.get("", response_model=list[schemas.FieldListItem])
def list_fields(system: Sys) -> list[dict[str, Any]]:
    """Stored fields."""
    return system.store.list_fields()


@router.get("/{field_id}", response_model=schemas.FieldDetail)
def get_field(field_id: FieldId, system: Sys) -> dict[str, Any]:
    """A field's geometry and pass plan."""
    field = system.field(field_id)
    if field is None:
        raise HTTPException(404, detail=f"no field {field_id}")
    return field_detail(field_id, field)


@router.delete("/{field_id}", status_code=204)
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
