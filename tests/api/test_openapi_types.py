"""The OpenAPI schema describes every JSON response precisely (the console's TypeScript types are
generated from it), and the response models drop no key the routes return."""

from __future__ import annotations

import asyncio
import math
import types
import typing
from typing import Any, get_args, get_origin

import httpx
import pytest
from pydantic import BaseModel
from pyproj import CRS, Transformer

from rowpilot.api import schemas
from rowpilot.api.app import create_app
from rowpilot.api.hub import clean
from rowpilot.api.reads import field_dict
from rowpilot.api.settings import ServerSettings
from rowpilot.api.system import build_system
from rowpilot.runs.store import SAMPLE_COLUMNS
from rowpilot.survey import LABELS

from .conftest import REPO, TOKEN, Heartbeat, running_server

#: Sample columns the model declares ahead of the store (they default to null).
NEW_SAMPLE_COLUMNS = {"behaviours", "wheel_fl_rad", "wheel_fr_rad", "wheel_rl_rad", "wheel_rr_rad"}


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """One server with a short run behind it: stopped after an e-stop, so it has events."""
    with running_server(tmp_path_factory.mktemp("openapi")) as server, Heartbeat(server):
        r = server.http.post(
            "/api/runs", json={"field_id": 1, "speed_mps": 0.5}, headers=server.auth
        )
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        with server.ws() as ws:
            frames = [f for f in server.frames(ws, 30) if f["run_id"] == run_id]
        assert frames
        server.http.post("/api/estop", json={"reason": "test"})
        server.http.post("/api/estop/reset", headers=server.auth)
        r = server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
        assert r.status_code == 200, r.text
        server.run_id = run_id  # type: ignore[attr-defined]
        server.run_frames = frames  # type: ignore[attr-defined]
        yield server


def _resolve(spec: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    ref = schema.get("$ref")
    if ref is None:
        return schema
    return spec["components"]["schemas"][ref.rsplit("/", 1)[-1]]


def _typed(spec: dict[str, Any], schema: dict[str, Any]) -> bool:
    """A schema that says what is in it: a model with properties, an array of typed items, or
    a primitive."""
    schema = _resolve(spec, schema)
    if schema.get("type") == "array":
        return _typed(spec, schema.get("items", {}))
    if "properties" in schema:
        return bool(schema["properties"])
    return schema.get("type") in ("string", "number", "integer", "boolean")


def test_every_json_get_under_api_has_a_typed_response_schema(live):
    spec = live.http.get("/openapi.json").json()
    checked = []
    for path, operations in spec["paths"].items():
        op = operations.get("get")
        if not path.startswith("/api") or op is None:
            continue
        ok = next(v for k, v in op["responses"].items() if k.startswith("2"))
        content = ok.get("content", {})
        assert content, path
        if "application/json" not in content:
            assert set(content) <= {"text/csv", "application/octet-stream", "application/zip"}, path
            continue
        assert _typed(spec, content["application/json"]["schema"]), path
        checked.append(path)
    assert len(checked) >= 10
    # And every model the responses use says what is in it.
    for name, schema in spec["components"]["schemas"].items():
        if "properties" in schema or schema.get("type") == "object":
            assert schema.get("properties"), name


def test_csv_and_mcap_exports_declare_their_media_type(live):
    paths = live.http.get("/openapi.json").json()["paths"]
    csv = paths["/api/runs/{run_id}/export.csv"]["get"]["responses"]["200"]["content"]
    mcap = paths["/api/runs/{run_id}/export.mcap"]["get"]["responses"]["200"]["content"]
    assert list(csv) == ["text/csv"] and list(mcap) == ["application/octet-stream"]


def _alternatives(annotation: Any) -> list[Any]:
    """The non-null members of a union (``X | None``, ``X | SkipJsonSchema[None]``)."""
    if get_origin(annotation) in (typing.Union, types.UnionType):
        out = []
        for a in get_args(annotation):
            if get_origin(a) is typing.Annotated:
                a = get_args(a)[0]
            if a is not type(None):
                out.append(a)
        return out
    return [annotation]


def _same_keys(value: Any, annotation: Any, where: str) -> None:
    """Every dict in ``value`` has exactly the keys its model declares, all the way down."""
    if value is None:
        return
    for a in _alternatives(annotation):
        if isinstance(a, type) and issubclass(a, BaseModel):
            assert isinstance(value, dict), where
            declared = {f.alias or n: f for n, f in a.model_fields.items()}
            assert set(value) == set(declared), (
                f"{where}: undeclared {sorted(set(value) - set(declared))}, "
                f"never sent {sorted(set(declared) - set(value))}"
            )
            for k, v in value.items():
                _same_keys(v, declared[k].annotation, f"{where}.{k}")
        elif get_origin(a) is list:
            for i, v in enumerate(value):
                _same_keys(v, get_args(a)[0], f"{where}[{i}]")
        elif get_origin(a) is dict:
            for k, v in value.items():
                _same_keys(v, get_args(a)[1], f"{where}[{k!r}]")


def test_the_telemetry_frame_model_has_every_key_of_a_real_frame(live):
    frames = live.run_frames
    assert frames[-1]["pose"] is not None and frames[-1]["true_pose"] is not None
    assert frames[-1]["pass"] == 1 and len(frames[-1]["wheels"]) == 4
    for frame in (frames[0], frames[-1]):
        _same_keys(frame, schemas.TelemetryFrame, "frame")
        model = schemas.TelemetryFrame.model_validate(frame)
        assert model.model_dump(mode="json", by_alias=True, exclude_unset=True) == frame
    state = live.http.get("/api/state").json()
    assert state["type"] == "telemetry"
    _same_keys(state, schemas.TelemetryFrame, "state")


def test_state_is_empty_until_the_loop_ticks_and_partial_after_an_early_estop(tmp_path):
    settings = ServerSettings(
        port=0,
        db_path=tmp_path / "runs.sqlite",
        token=TOKEN,
        fields_dir=REPO / "fields",
        surveys_dir=tmp_path / "surveys",
    )
    system = build_system(settings)

    async def check() -> None:
        # ASGITransport runs no lifespan: the control loop never starts.
        transport = httpx.ASGITransport(app=create_app(system))
        async with httpx.AsyncClient(transport=transport, base_url="http://localhost") as client:
            assert (await client.get("/api/state")).json() == {}
            r = await client.post("/api/estop", json={"reason": "early"})
            assert r.json() == {
                "estop": True,
                "sources": ["console"],
                "engaged": "console",
                "source": None,
                "reason": "early",
                "run_paused": None,
            }
            state = (await client.get("/api/state")).json()
            assert set(state) == {"type", "estop", "emergency_sources", "speed_setpoint_mps"}
            assert state["estop"] is True and "console" in state["emergency_sources"]

    try:
        asyncio.run(check())
    finally:
        system.close()


def _json(http: httpx.Client, path: str) -> Any:
    r = http.get(path)
    assert r.status_code == 200, (path, r.text)
    return r.json()


def test_runs_samples_and_events_lose_no_key_of_the_store(live):
    store, run_id = live.system.store, live.run_id
    runs = _json(live.http, "/api/runs")
    assert runs == clean(store.list_runs())
    _same_keys(runs[0], schemas.Run, "run")
    detail = _json(live.http, f"/api/runs/{run_id}")
    assert detail["pause_reason"] is None  # the live loop's, not the store's
    assert {k: v for k, v in detail.items() if k != "pause_reason"} == clean(store.get_run(run_id))
    _same_keys(detail, schemas.RunDetail, "run detail")

    samples = _json(live.http, f"/api/runs/{run_id}/samples")
    stored = clean(store.samples(run_id))
    assert len(samples) == len(stored) > 0
    for got, want in zip(samples, stored, strict=True):
        assert set(want) == set(SAMPLE_COLUMNS)
        assert set(got) == set(want) | NEW_SAMPLE_COLUMNS
        assert {k: got[k] for k in want} == want
        assert all(got[k] is None for k in NEW_SAMPLE_COLUMNS - set(want))

    events = _json(live.http, f"/api/runs/{run_id}/events")
    assert events == clean(store.events(run_id)) and events
    _same_keys(events[0], schemas.RunEvent, "event")
    track = _json(live.http, f"/api/runs/{run_id}/export.geojson")
    from rowpilot.runs.export import run_geojson

    assert track == clean(run_geojson(store, run_id))


def test_the_sample_model_declares_the_new_columns_as_optional():
    fields = schemas.Sample.model_fields
    assert set(SAMPLE_COLUMNS) | NEW_SAMPLE_COLUMNS <= set(fields)
    for name in NEW_SAMPLE_COLUMNS:
        assert not fields[name].is_required() and fields[name].default is None


def test_fields_surveys_control_and_health_lose_no_key(live):
    system = live.system
    fields = _json(live.http, "/api/fields")
    assert fields == clean(system.store.list_fields())
    detail = _json(live.http, f"/api/fields/{fields[0]['id']}")
    want = clean(field_dict(fields[0]["id"], system.field(fields[0]["id"])))
    assert detail == want
    _same_keys(detail, schemas.FieldDetail, "field")

    created = live.http.post("/api/surveys", json={"name": "typed"}, headers=live.auth)
    assert created.status_code == 201, created.text
    _same_keys(created.json(), schemas.SurveyView, "survey")
    assert created.json()["missing"] == list(LABELS)
    assert _json(live.http, "/api/surveys/typed") == created.json()

    health = _json(live.http, "/api/health")
    _same_keys(health, schemas.Health, "health")
    assert set(_json(live.http, "/api/estop")) == {"estop", "sources"}


def test_survey_labels_are_the_survey_modules_labels():
    assert get_args(schemas.SurveyLabel) == LABELS


def test_field_frame_reproduces_pyprojs_transverse_mercator(live):
    field_id = _json(live.http, "/api/fields")[0]["id"]
    detail = _json(live.http, f"/api/fields/{field_id}")
    frame = detail["frame"]
    crs = CRS.from_proj4(
        f"+proj=tmerc +lat_0={frame['lat0_deg']} +lon_0={frame['lon0_deg']} +k=1 "
        "+ellps=WGS84 +units=m +no_defs"
    )
    to_tm = Transformer.from_crs(CRS.from_epsg(4326), crs, always_xy=True)

    def local(lon: float, lat: float) -> tuple[float, float]:
        x, y = to_tm.transform(lon, lat)
        return x - frame["x0_m"], y - frame["y0_m"]

    ox, oy = local(frame["origin"]["lon"], frame["origin"]["lat"])
    assert math.hypot(ox, oy) < 1e-6
    boundary = next(f for f in detail["geojson"]["features"] if f["properties"]["role"] == "field")
    corners = boundary["geometry"]["coordinates"][0][:-1]
    assert len(corners) >= 3
    for lon, lat in corners:
        x, y = local(lon, lat)
        # The GeoJSON rounds to 1e-10 degrees (~10 µm).
        assert min(math.hypot(x - vx, y - vy) for vx, vy in frame["main"]) < 1e-3, (lon, lat)
