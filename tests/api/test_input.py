"""Bad input against a real server on loopback: non-finite numbers, names, the Authorization
scheme, broken survey files, and answers that carry no server paths."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest

from rowpilot.field.io import read_definition, render

from .conftest import REPO, TOKEN, Server, running_server

EXAMPLE = REPO / "fields" / "wageningen-2008"
FOLDER = ["field.txt", "headland1.txt", "headland2.txt", "path.txt", "field.toml"]


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One server for the module; each test uses names of its own."""
    root = tmp_path_factory.mktemp("input")
    with running_server(root) as server:
        server.root = root  # type: ignore[attr-defined]
        yield server


def _raw(live: Server, method: str, path: str, body: str, auth: bool = True):  # type: ignore[no-untyped-def]
    """Send ``body`` as it is (JSON's non-standard literals included)."""
    headers = {"content-type": "application/json", **(live.auth if auth else {})}
    return live.http.request(method, path, content=body.encode(), headers=headers)


def _no_server_path(live: Server, text: str) -> None:
    assert str(live.root) not in text, text  # type: ignore[attr-defined]
    assert "/tmp" not in text, text


# --- non-finite numbers ----------------------------------------------------------------------

BODIES = [
    ("POST", "/api/surveys", '{{"name": "nf", "working_width_m": {v}}}', "working_width_m"),
    ("POST", "/api/control/drive", '{{"speed_mps": {v}, "steer_rad": 0.0}}', "speed_mps"),
    ("POST", "/api/control/drive", '{{"speed_mps": 0.0, "steer_rad": {v}}}', "steer_rad"),
    ("POST", "/api/runs", '{{"field_id": 1, "speed_mps": {v}}}', "speed_mps"),
    ("POST", "/api/sim/place", '{{"lat": {v}, "lon": 5.66, "heading_rad": 0}}', "lat"),
    ("POST", "/api/sim/place", '{{"lat": 51.98, "lon": 5.66, "heading_rad": {v}}}', "heading_rad"),
    ("PUT", "/api/viewer/replay", '{{"run_id": 1, "t": {v}}}', "t"),
]


@pytest.mark.parametrize("literal", ["Infinity", "-Infinity", "NaN"])
@pytest.mark.parametrize("method, path, template, key", BODIES)
def test_non_finite_numbers_are_refused_with_422(live, method, path, template, key, literal):
    r = _raw(live, method, path, template.format(v=literal))
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail.startswith(f"{key}: "), detail
    assert "finite" in detail, detail


def test_a_refused_survey_writes_nothing(live):
    for literal in ("Infinity", "NaN", "-Infinity", "1e999"):
        r = _raw(live, "POST", "/api/surveys", f'{{"name": "inf", "working_width_m": {literal}}}')
        assert r.status_code == 422, (literal, r.text)
    assert "inf" not in [s["name"] for s in live.http.get("/api/surveys").json()]
    assert not (live.root / "surveys" / "inf.json").exists()


# --- deleting surveys, broken ones too --------------------------------------------------------


def test_a_survey_can_be_deleted(live):
    assert (
        live.http.post("/api/surveys", json={"name": "gone"}, headers=live.auth).status_code == 201
    )
    assert live.http.delete("/api/surveys/gone").status_code == 401
    r = live.http.delete("/api/surveys/gone", headers=live.auth)
    assert r.status_code == 204 and r.content == b""
    assert live.http.get("/api/surveys/gone").status_code == 404
    r = live.http.delete("/api/surveys/gone", headers=live.auth)
    assert r.status_code == 404 and r.json() == {"detail": "no survey 'gone'"}
    assert live.http.delete("/api/surveys/..%2Fruns", headers=live.auth).status_code == 404
    assert (live.root / "runs.sqlite").exists()


def test_a_broken_survey_file_is_listed_as_broken_and_can_be_deleted(live):
    surveys = live.root / "surveys"
    surveys.mkdir(exist_ok=True)
    # What an older server wrote for {"working_width_m": Infinity}, and a torn file.
    (surveys / "old-inf.json").write_text(
        '{"name": "old-inf", "created": "", "settings": {"working_width_m": Infinity}, '
        '"points": {}}\n'
    )
    (surveys / "torn.json").write_text('{"name": "torn", "points": {"P1": {"lat"')
    (surveys / "nul.json").write_bytes(b"\xff\xfe\x00")
    listed = {s["name"]: s["broken"] for s in live.http.get("/api/surveys").json()}
    assert "Infinity is not JSON" in listed["old-inf"]
    assert listed["torn"].startswith("torn.json:1: invalid JSON")
    assert "not UTF-8" in listed["nul"]
    for name in ("old-inf", "torn", "nul"):
        _no_server_path(live, listed[name])
        r = live.http.get(f"/api/surveys/{name}")
        assert r.status_code == 409, r.text
        assert r.json()["detail"].startswith(f"survey '{name}' cannot be read: {name}.json")
        _no_server_path(live, r.text)
        r = live.http.post(f"/api/surveys/{name}/points/P1", json={}, headers=live.auth)
        assert r.status_code == 409, r.text
        assert live.http.delete(f"/api/surveys/{name}", headers=live.auth).status_code == 204
    names = [s["name"] for s in live.http.get("/api/surveys").json()]
    assert not {"old-inf", "torn", "nul"} & set(names)


def test_a_survey_stored_under_a_name_now_refused_can_still_be_deleted(live):
    surveys = live.root / "surveys"
    surveys.mkdir(exist_ok=True)
    (surveys / "late\n.json").write_text('{"name": "late\\n", "points": {}}\n')
    listed = {s["name"]: s["broken"] for s in live.http.get("/api/surveys").json()}
    assert "invalid survey name" in listed["late\n"]
    assert live.http.delete("/api/surveys/late%0A", headers=live.auth).status_code == 204
    assert not (surveys / "late\n.json").exists()


# --- names ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name",
    ["z\n", "\tz", "a\x00b", "tab\tname", "", " ", "x" * 101, "../up", "<b>", "-dash-first"],
)
def test_bad_survey_names_are_a_422_naming_the_key(live, name):
    r = live.http.post("/api/surveys", json={"name": name}, headers=live.auth)
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("name: invalid survey name"), r.text


def test_survey_names_are_trimmed_and_may_be_100_characters(live):
    r = live.http.post("/api/surveys", json={"name": "  spaced  "}, headers=live.auth)
    assert r.status_code == 201 and r.json()["name"] == "spaced"
    assert live.http.get("/api/surveys/spaced").status_code == 200
    long = "L" * 100
    assert live.http.post("/api/surveys", json={"name": long}, headers=live.auth).status_code == 201


def _upload(live: Server, files: list[tuple[str, bytes]], name: str | None = None):  # type: ignore[no-untyped-def]
    return live.http.post(
        "/api/fields",
        files=[("files", f) for f in files],
        data={} if name is None else {"name": name},
        headers=live.auth,
    )


def _geojson(name: str | None = None) -> bytes:
    doc = json.loads(str(render(read_definition(EXAMPLE), "geojson")))
    if name is not None:
        doc["name"] = name
        for feature in doc["features"]:
            if feature["properties"].get("role") == "field":
                feature["properties"]["name"] = name
    return json.dumps(doc).encode()


BAD_FIELD_NAMES = [
    ("a\x00b", "control character (U+0000)"),
    ("two\nlines", "control character (U+000A)"),
    ("tab\there", "control character (U+0009)"),
    ("sep\u2028x", "control character (U+2028)"),
    ("x" * 10_000, "10000 characters long, at most 100"),
    ("x" * 101, "101 characters long, at most 100"),
]


@pytest.mark.parametrize("name, why", BAD_FIELD_NAMES)
def test_a_bad_field_name_in_the_upload_form_is_a_422(live, name, why):
    before = live.http.get("/api/fields").json()
    r = _upload(live, [("f.geojson", _geojson())], name=name)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail.startswith("f.geojson: name: the field name") and why in detail, detail
    assert len(detail) < 300
    assert live.http.get("/api/fields").json() == before


@pytest.mark.parametrize("name, why", BAD_FIELD_NAMES[:3])
def test_a_bad_field_name_inside_the_file_is_a_422(live, name, why):
    r = _upload(live, [("inside.geojson", _geojson(name))])
    assert r.status_code == 422 and why in r.json()["detail"], r.text
    toml = f"name = {json.dumps(name)}\n".encode()
    files = [(f, toml if f == "field.toml" else (EXAMPLE / f).read_bytes()) for f in FOLDER]
    r = _upload(live, files)
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("field.txt: name: the field name") and why in r.text


def test_field_names_are_trimmed_and_html_is_kept_as_text(live):
    r = _upload(live, [("t.geojson", _geojson())], name="  trimmed field  ")
    assert r.status_code == 201 and r.json()["name"] == "trimmed field", r.text
    names = [f["name"] for f in live.http.get("/api/fields").json()]
    assert "trimmed field" in names
    r = _upload(live, [("h.geojson", _geojson())], name="<img src=x onerror=alert(1)>")
    assert r.status_code == 201  # stored as text; the console escapes it
    r = _upload(live, [("blank.geojson", _geojson())], name="   ")
    assert (
        r.status_code == 422
        and r.json()["detail"] == "blank.geojson: name: the field name is empty"
    )


# --- the Authorization scheme -----------------------------------------------------------------


@pytest.mark.parametrize("scheme", ["Bearer", "bearer", "BEARER", "bEaReR"])
def test_the_bearer_scheme_is_case_insensitive(live, scheme):
    for header in (f"{scheme} {TOKEN}", f"{scheme}   {TOKEN}"):
        r = live.http.post("/api/heartbeat", headers={"Authorization": header})
        assert r.status_code == 200, (header, r.text)


@pytest.mark.parametrize(
    "header",
    [
        "Basic " + TOKEN,
        TOKEN,
        "Bearer",
        "Bearer wrong",
        f"Bearer {TOKEN}x",
        "Bearer é".encode("latin-1"),
    ],
)
def test_other_authorization_headers_are_refused(live, header):
    r = live.http.post("/api/heartbeat", headers={"Authorization": header})
    assert r.status_code == 401, r.text


# --- no server paths in answers ---------------------------------------------------------------


def test_not_found_answers_carry_no_server_path(live):
    for method, path in (
        ("GET", "/api/surveys/nowhere"),
        ("DELETE", "/api/surveys/nowhere"),
        ("POST", "/api/surveys/nowhere/field"),
        ("DELETE", "/api/surveys/nowhere/points/P1"),
        ("GET", "/api/surveys/..%2F..%2Fetc"),
    ):
        r = live.http.request(method, path, headers=live.auth)
        assert r.status_code == 404, (path, r.text)
        _no_server_path(live, r.text)
    assert live.http.get("/api/surveys/nowhere").json() == {"detail": "no survey 'nowhere'"}
