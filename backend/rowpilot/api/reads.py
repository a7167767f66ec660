"""The large reads of stored runs, made in the server's worker processes: samples, events and
exports as the bytes of their answers, read from the run store over a connection of the worker's
own (SQLite in WAL mode serves readers in other processes without blocking the writer).

Functions of plain arguments that return bytes, so the server's own interpreter does no more
than pass the bytes on: twenty clients reading an hour-long run cost the control loop nothing.
A run that does not exist is ``None`` (the route answers 404).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from pydantic import TypeAdapter

from rowpilot.api import schemas
from rowpilot.field import Field, FieldError, build_field
from rowpilot.field.choice import FieldChoice, FieldChoiceError
from rowpilot.field.derive import DeriveOptions, outline_of, rederive
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.model import polygon_xy
from rowpilot.field.upload import upload_definition
from rowpilot.planning import plan_passes
from rowpilot.planning.mission import Mission
from rowpilot.planning.route import turn_room
from rowpilot.planning.summary import summarize
from rowpilot.runs import export
from rowpilot.runs.coverage import Hoe, Track, coverage_json
from rowpilot.runs.store import RunStore
from rowpilot.vehicle.params import VehicleParams

_stores: dict[str, RunStore] = {}
_fields: dict[tuple[str, int, float, int, int], Field] = {}
_FIELD: TypeAdapter[schemas.FieldDetail] = TypeAdapter(schemas.FieldDetail)
_SAMPLES: TypeAdapter[list[schemas.Sample]] = TypeAdapter(list[schemas.Sample])
_EVENTS: TypeAdapter[list[schemas.RunEvent]] = TypeAdapter(list[schemas.RunEvent])
_COVERAGE: TypeAdapter[schemas.Coverage] = TypeAdapter(schemas.Coverage)
_GEOJSON: TypeAdapter[schemas.GeoJsonFeatureCollection] = TypeAdapter(
    schemas.GeoJsonFeatureCollection
)


def field_dict(
    field_id: int, field: Field, version: int = 1, lineage: int | None = None
) -> dict[str, Any]:
    """A field's geometry (WGS84 GeoJSON and field frame), pass plan, and what the console's
    editor starts from."""
    plan = plan_passes(field)
    summary = summarize(field, plan)
    d = field.definition.derived
    return {
        "id": field_id,
        "name": field.name,
        "version": version,
        "lineage": field_id if lineage is None else lineage,
        "edit": {
            "outline": outline_of(field.definition, field.frame),
            "headland_width_m": None if d is None else d.headland_width_m,
            "row_bearing_deg": summary["row_bearing_deg"] if d is None else d.row_bearing_deg,
            "guidance": d is not None and d.guidance is not None,
            "no_go": [polygon_xy(z).tolist() for z in field.no_go],
        },
        "summary": {k: v for k, v in summary.items() if k != "pass_plan"},
        "pass_plan": summary["pass_plan"],
        "geojson": _field_geojson(field),
        "frame": {
            "origin": summary["origin"],
            "lat0_deg": field.frame.lat0_deg,
            "lon0_deg": field.frame.lon0_deg,
            "x0_m": field.frame.x0_m,
            "y0_m": field.frame.y0_m,
            "main": polygon_xy(field.main).tolist(),
            "headlands": [polygon_xy(h).tolist() for h in field.headlands],
            "rows": [[list(r.start), list(r.end)] for r in field.rows],
            "row_paths": [[list(q) for q in r.points] for r in field.rows],
            "no_go": [polygon_xy(z).tolist() for z in field.no_go],
        },
    }


def _field_geojson(field: Field) -> dict[str, Any]:
    return json.loads(to_geojson(field.definition))


def field_detail(db: str, field_id: int) -> bytes | None:
    """A stored field's detail (:func:`field_dict`) as JSON; None: no such field."""
    row = _store(db).get_field(field_id)
    if row is None:
        return None
    built = _built(db, field_id, row)
    return _json(_FIELD, field_dict(field_id, built, row["version"], row["lineage"]))


def _built(db: str, field_id: int, row: dict[str, Any]) -> Field:
    # An id is used again after a delete (SQLite reuses the highest): the row's time and
    # text tell one field from another.
    key = (db, field_id, row["created_at"], len(row["geojson"]), hash(row["geojson"]))
    built = _fields.get(key)
    if built is None:
        built = _fields[key] = build_field(parse_geojson(row["geojson"], f"field {field_id}"))
    return built


@dataclass(frozen=True)
class EditedField:
    """A field edited in the console, derived and checked: its name, GeoJSON, pass count and
    detail (in the frame of the field it edits)."""

    name: str
    geojson: str
    passes: int
    detail: bytes


def edited_field(db: str, field_id: int, edit: dict[str, Any]) -> EditedField | str | None:
    """Derive a stored field again after an edit (``schemas.FieldEdit`` as a dict): the new
    field, or the problem in words; None when there is no such field."""
    row = _store(db).get_field(field_id)
    if row is None:
        return None
    stored = _built(db, field_id, row)
    opts = DeriveOptions(edit["headland_width_m"], edit.get("row_bearing_deg"), turn_room)
    try:
        defn = rederive(
            stored.definition,
            stored.frame,
            [(float(x), float(y)) for x, y in edit["outline"]],
            opts,
            edit.get("name"),
            None
            if edit.get("no_go") is None
            else [[(float(x), float(y)) for x, y in zone] for zone in edit["no_go"]],
        )
        field = build_field(defn, stored.frame)
        detail = field_dict(field_id, field, row["version"], row["lineage"])
    except FieldError as exc:
        return str(exc)
    return EditedField(
        field.definition.name,
        to_geojson(field.definition),
        len(detail["pass_plan"]),
        _json(_FIELD, detail),
    )


@dataclass(frozen=True)
class PreparedField:
    """A checked upload, ready to store: its name as checked, its GeoJSON, its pass count.

    Only text crosses back from the worker process: unpickling the checked geometry of a
    large field would hold the server's interpreter lock for a fifth of a second.
    """

    name: str
    geojson: str
    passes: int


@dataclass(frozen=True)
class ChoiceNeeded:
    """An upload of several fields with none picked: the problem in words, and the fields to
    pick from (number, name, area, outline in longitude and latitude)."""

    message: str
    choices: tuple[FieldChoice, ...]


def prepare_upload(
    files: list[tuple[str, bytes]],
    name: str | None,
    feature: int | str | None = None,
    derive: DeriveOptions | None = None,
) -> PreparedField | ChoiceNeeded | str:
    """Parse, check and plan an upload: the field ready to store, or the problem in words
    (a string, not an exception: it crosses a process boundary); several fields in one file
    are listed, with how to pick one."""
    try:
        defn = upload_definition(files, name, feature, derive)
        built = build_field(defn)
        passes = len(plan_passes(built).passes)
    except FieldChoiceError as exc:
        listed = "; ".join(" ".join(str(c).split()) for c in exc.choices)
        return ChoiceNeeded(
            f"{exc.where}: {exc.problem}: send the form field feature=N|NAME ({listed})",
            exc.choices,
        )
    except FieldError as exc:
        return str(exc)
    return PreparedField(built.definition.name, to_geojson(built.definition), passes)


def warm_up() -> None:
    """Import what the worker's calls need (run once in each fresh worker process)."""
    from rowpilot.field import upload  # noqa: F401  (the parsers of every format)


def _store(db: str) -> RunStore:
    store = _stores.get(db)
    if store is None:
        store = _stores[db] = RunStore(db)
    return store


def _json(adapter: TypeAdapter[Any], value: Any) -> bytes:
    return adapter.dump_json(adapter.validate_python(value), by_alias=True)


def samples(
    db: str,
    run_id: int,
    t_from: float | None,
    t_to: float | None,
    max_points: int | None,
    page: int,
    skip: int = 0,
) -> Page | None:
    """A run's samples as JSON: decimated to ``max_points``, or (None) one page of the window
    (after ``skip`` rows at ``t_from``) and where the next starts."""
    store = _store(db)
    if store.get_run(run_id) is None:
        return None
    if max_points is not None:
        return _json(_SAMPLES, store.samples(run_id, t_from, t_to, max_points)), None, 0
    rows = store.samples(run_id, t_from, t_to, limit=skip + page + 1)
    body, t_next, same = _paged(rows, page, skip)
    return _json(_SAMPLES, body), t_next, same


def events(
    db: str, run_id: int, t_from: float | None, t_to: float | None, page: int, skip: int = 0
) -> Page | None:
    """A run's events as JSON, one page (after ``skip`` events at ``t_from``), and where the
    next starts."""
    store = _store(db)
    if store.get_run(run_id) is None:
        return None
    rows = store.events(run_id, t_from, t_to, limit=skip + page + 1)
    body, t_next, same = _paged(rows, page, skip)
    return _json(_EVENTS, body), t_next, same


#: A page's JSON, the ``t`` the next page starts at (None: no more), and how many rows at that
#: ``t`` this page and those before it hold (the next page skips them: rows share a ``t``).
Page = tuple[bytes, float | None, int]


def _paged(
    rows: list[dict[str, Any]], page: int, skip: int
) -> tuple[list[dict[str, Any]], float | None, int]:
    """One page of rows in time order after ``skip`` of them; the next page's ``t`` and the
    rows at that ``t`` already given (the skipped ones included, when it is the same ``t``)."""
    body = rows[skip : skip + page]
    if len(rows) <= skip + page:
        return body, None, 0
    t_next = rows[skip + page]["t"]
    return body, t_next, sum(1 for r in rows[: skip + page] if r["t"] == t_next)


def run_coverage(db: str, run_id: int) -> bytes | None:
    """What a run worked of its planned passes (``runs.coverage``), from its stored samples:
    the GNSS-measured poses, and the simulator's true ones where it stored them; None: no
    such run."""
    store = _store(db)
    run = store.get_run(run_id)
    if run is None:
        return None
    row = store.get_field(run["field_id"])
    if row is None:
        return None
    field = _built(db, run["field_id"], row)
    st = run["settings"] or {}
    mission = Mission.for_run(field, st.get("first_turn") or field.first_turn, st.get("passes"))
    plan = mission.plan
    paths = [plan.passes[k].points for k in range(min(mission.pass_count, len(plan.passes)))]
    rows = store.samples(run_id)

    def column(name: str) -> list[float]:
        return [math.nan if r.get(name) is None else float(r[name]) for r in rows]

    t, hitch = column("t"), column("hitch_m")
    measured = Track(t, column("x"), column("y"), column("heading"), hitch)
    true_x = column("true_x")
    truth = None
    if any(math.isfinite(v) for v in true_x):
        truth = Track(t, true_x, column("true_y"), column("true_heading"), hitch)
    hoe = Hoe.of(VehicleParams(), plan.working_width_m)
    out = coverage_json(paths, field.main, field.frame, hoe, measured, truth)
    return _json(_COVERAGE, {"run_id": run_id, **out})


def exported(db: str, run_id: int, kind: str) -> bytes | None:
    """A run's export: ``geojson`` (the track), ``rows.geojson`` (the mapped rows), ``csv``,
    ``mcap``."""
    store = _store(db)
    if store.get_run(run_id) is None:
        return None
    if kind == "geojson":
        return _json(_GEOJSON, export.run_geojson(store, run_id))
    if kind == "rows.geojson":
        return _json(_GEOJSON, export.mapped_rows_geojson(store, run_id))
    if kind == "csv":
        return export.run_csv(store, run_id).encode()
    if kind == "mcap":
        return export.run_mcap(store, run_id)
    raise ValueError(f"no export {kind!r}")
