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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from pydantic import TypeAdapter

from rowpilot.api import schemas
from rowpilot.field import Field, FieldError, build_field
from rowpilot.field.choice import FieldChoice, FieldChoiceError
from rowpilot.field.derive import DeriveOptions, outline_of, rederive
from rowpilot.field.geojson import parse_geojson, to_geojson
from rowpilot.field.isoxml import to_isoxml
from rowpilot.field.model import polygon_xy
from rowpilot.field.upload import upload_definition
from rowpilot.planning import plan_passes
from rowpilot.planning.mission import Mission
from rowpilot.planning.route import turn_room
from rowpilot.planning.summary import summarize
from rowpilot.runs import export, worked_export
from rowpilot.runs.coverage import Coverage as RunsCoverage
from rowpilot.runs.coverage import Hoe, Track, coverage_json, worked_from_start_m
from rowpilot.runs.coverage import field_coverage as runs_coverage
from rowpilot.runs.store import RunStore
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.params import VehicleParams

_stores: dict[str, RunStore] = {}
_fields: dict[tuple[str, int, float, int, int], Field] = {}
_FIELD: TypeAdapter[schemas.FieldDetail] = TypeAdapter(schemas.FieldDetail)
_SAMPLES: TypeAdapter[list[schemas.Sample]] = TypeAdapter(list[schemas.Sample])
_EVENTS: TypeAdapter[list[schemas.RunEvent]] = TypeAdapter(list[schemas.RunEvent])
_COVERAGE: TypeAdapter[schemas.Coverage] = TypeAdapter(schemas.Coverage)
_FIELD_COVERAGE: TypeAdapter[schemas.FieldCoverage] = TypeAdapter(schemas.FieldCoverage)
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


@dataclass(frozen=True)
class _Worked:
    """A stored run as its coverage needs it: the run, its field, its passes in driving order,
    its measured track, and its true one (the simulator's; None on hardware)."""

    run: dict[str, Any]
    field_row: dict[str, Any]
    field: Field
    paths: list[list[tuple[float, float]]]
    measured: Track
    truth: Track | None
    rows: list[dict[str, Any]]


def _mission_paths(field: Field, settings: dict[str, Any]) -> list[list[tuple[float, float]]]:
    """The paths of a run's passes, in the order it drives them."""
    mission = Mission.for_run(
        field, settings.get("first_turn") or field.first_turn, settings.get("passes")
    )
    plan = mission.plan
    return [list(plan.passes[k].points) for k in range(min(mission.pass_count, len(plan.passes)))]


def _worked(
    store: RunStore, db: str, run: dict[str, Any], field: Field | None = None
) -> _Worked | None:
    row = store.get_field(run["field_id"]) if run["field_id"] is not None else None
    if row is None:
        return None
    built = _built(db, run["field_id"], row)
    rows = store.samples(run["id"])

    def column(name: str) -> list[float]:
        return [math.nan if r.get(name) is None else float(r[name]) for r in rows]

    t, hitch = column("t"), column("hitch_m")
    passes = [-1 if r.get("pass_index") is None else int(r["pass_index"]) for r in rows]
    if field is None:
        x, y = column("x"), column("y")
    else:
        # Over several runs, one frame: the field's now, from each sample's WGS84 position.
        lat, lon = column("lat"), column("lon")
        xs, ys = field.frame.to_local(lat, lon)
        x, y = xs.tolist(), ys.tolist()
    fixed = [r.get("gps_quality") in (None, "rtk_fixed") for r in rows]
    measured = Track(t, x, y, column("heading"), hitch, passes, fixed)
    true_x = column("true_x")
    truth = None
    if any(math.isfinite(v) for v in true_x):
        truth = Track(t, true_x, column("true_y"), column("true_heading"), hitch, passes)
    paths = _mission_paths(built, run["settings"] or {})
    return _Worked(run, row, built, paths, measured, truth, rows)


def _hoe(field: Field) -> Hoe:
    return Hoe.of(VehicleParams(), plan_passes(field).working_width_m)


def run_coverage(db: str, run_id: int) -> bytes | None:
    """What a run worked of its planned passes (``runs.coverage``), from its stored samples:
    the measured poses, and the simulator's true ones where it stored them; None: no
    such run (or its field is gone)."""
    out = _run_coverage_json(db, run_id)
    return None if out is None else _json(_COVERAGE, out)


def _run_coverage_json(db: str, run_id: int) -> dict[str, Any] | None:
    store = _store(db)
    run = store.get_run(run_id)
    w = None if run is None else _worked(store, db, run)
    if w is None:
        return None
    f = w.field
    out = coverage_json(w.paths, f.main, f.frame, _hoe(f), w.measured, w.truth)
    return {"run_id": run_id, **out}


def _field_worked(
    db: str, field_id: int, first_turn: str | None
) -> tuple[Field, RunsCoverage, list[_Worked], list[list[tuple[float, float]]]] | None:
    """A field, what its runs worked together of its passes (in the order a run with
    ``first_turn`` drives them), the runs, and those passes' paths; None: no such field."""
    store = _store(db)
    row = store.get_field(field_id)
    if row is None:
        return None
    field = _built(db, field_id, row)
    runs = [r for r in store.list_runs() if r["field_id"] == field_id]
    worked = [w for r in runs if (w := _worked(store, db, r, field)) is not None]
    paths = _mission_paths(field, {"first_turn": first_turn})
    cov = runs_coverage(paths, field.main, [(w.measured, w.paths) for w in worked], _hoe(field))
    return field, cov, worked, paths


#: A pass worked at least this much is done: a run that finishes a field leaves it out.
PASS_DONE = 0.98


#: A pass worked from its start at least this far is taken up from there by a finishing run
#: (the robot driven along it with the hoe raised); less, it is worked again from its start.
TAKE_UP_FROM_M = 1.0


def passes_left(db: str, field_id: int, first_turn: str | None) -> tuple[int, int, float] | None:
    """The first stretch of passes (0-based, first and last, in the order a run with
    ``first_turn`` drives them) that the field's runs have not worked yet (each under
    :data:`PASS_DONE` of its strip), and how far the first of them is worked from its start
    (0 under :data:`TAKE_UP_FROM_M`); None: every pass is worked, or no such field."""
    got = _field_worked(db, field_id, first_turn)
    if got is None:
        return None
    field, cov, _, paths = got
    stretch = first_unworked(cov.pass_fractions())
    if stretch is None:
        return None
    k, last = stretch
    far = worked_from_start_m(paths[k], cov.pass_targets[k], cov.worked, _hoe(field).width_m)
    return k, last, far if far >= TAKE_UP_FROM_M else 0.0


def first_unworked(fractions: Sequence[float]) -> tuple[int, int] | None:
    """The first stretch of consecutive passes worked under :data:`PASS_DONE`: a run finishing
    a field drives only those (the passes after it that are worked are not driven again; the
    next stretch is the next run's)."""
    left = [k for k, f in enumerate(fractions) if f < PASS_DONE]
    if not left:
        return None
    last = left[0]
    while last + 1 < len(fractions) and fractions[last + 1] < PASS_DONE:
        last += 1
    return left[0], last


def field_coverage(db: str, field_id: int) -> bytes | None:
    """What the runs of a field worked of all its planned passes together (the union of their
    swaths; a strip is missed where a run went past it and none worked it); None: no such
    field."""
    got = _field_worked(db, field_id, None)
    if got is None:
        return None
    field, cov, worked, _ = got
    body = {
        "field_id": field_id,
        "run_ids": [w.run["id"] for w in worked],
        **cov.to_json(field.frame),
    }
    return _json(_FIELD_COVERAGE, body)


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
    if kind in _WORKED_EXPORTS:
        return _worked_export(db, run_id, kind)
    raise ValueError(f"no export {kind!r}")


#: The worked-area exports: GeoJSON, an ESRI shapefile (zip), an ISO 11783-10 task (zip).
_WORKED_EXPORTS = frozenset({"worked.geojson", "worked.shp.zip", "isoxml.zip"})


def _worked_export(db: str, run_id: int, kind: str) -> bytes | None:
    """A run's worked area for farm software; None: the run or its field is gone."""
    store = _store(db)
    run = store.get_run(run_id)
    w = None if run is None else _worked(store, db, run)
    if w is None:
        return None
    f, hoe = w.field, _hoe(w.field)
    props = {"run_id": run_id, "field_name": f.name, "working_width_m": hoe.width_m}
    cov = coverage_json(w.paths, f.main, f.frame, hoe, w.measured)
    collection = worked_export.worked_geojson(cov, props)
    if kind == "worked.geojson":
        return _json(_GEOJSON, collection)
    if kind == "worked.shp.zip":
        return worked_export.worked_shapefile_zip(collection, f"run-{run_id}")
    return worked_export.task_data_zip(
        to_isoxml(parse_geojson(w.field_row["geojson"], f"field {w.run['field_id']}")),
        f"run {run_id}: {f.name}",
        _log_points(w, hoe),
        hoe.width_m,
    )


def _log_points(w: _Worked, hoe: Hoe) -> list[worked_export.LogPoint]:
    """The TimeLog of a run: where the hoe was (WGS84) and whether it worked, per sample with
    a position, on the wall clock (the run's start plus the samples' time)."""
    m = w.measured
    if not m.t:
        return []
    t0, start = m.t[0], float(w.run["started_at"])
    out: list[worked_export.LogPoint] = []
    for k, row in enumerate(w.rows):
        x, y, h = m.x[k], m.y[k], m.heading[k]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(h)):
            continue
        hx, hy = hoe.at(x, y, h)
        lat, lon = w.field.frame.to_wgs84(hx, hy)
        q = row.get("gps_quality")
        hitch = m.hitch_m[k]
        out.append(
            worked_export.LogPoint(
                start + (m.t[k] - t0),
                float(lat),
                float(lon),
                FixQuality(q) if q in _QUALITIES else None,
                math.isfinite(hitch) and hitch <= hoe.down_below_m,
            )
        )
    return out


_QUALITIES = frozenset(q.value for q in FixQuality)
