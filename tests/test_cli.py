"""The rowpilot command as users run it: the installed entry point, real files, exit codes."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rowpilot.field.synthetic import FieldLayout, layout_geopoints, make_field

from .conftest import EXAMPLE, move_ring, write_folder

ROWPILOT = Path(sys.executable).with_name("rowpilot")


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    exe = [str(ROWPILOT)] if ROWPILOT.exists() else [sys.executable, "-m", "rowpilot"]
    return subprocess.run([*exe, *args], capture_output=True, text=True, cwd=cwd, timeout=60)


def test_field_check_prints_the_summary():
    res = run("field", "check", str(EXAMPLE))
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "passes: 6\n" in out
    assert "main field area: 517.3 m²" in out
    assert "headland 1 area: 206.9 m²" in out
    assert "row bearing: 16.99°" in out
    assert "working width: 1.500 m" in out
    assert "first turn: right at headland 2 (headland 1: left, headland 2: right)" in out


def test_field_check_json_and_first_turn_override():
    res = run("field", "check", str(EXAMPLE), "--json", "--first-turn", "left")
    s = json.loads(res.stdout)
    assert s["passes"] == 1 and s["first_turn"] == "left"
    assert s["first_turn_leads_into_field"] is False
    res = run("field", "check", str(EXAMPLE), "--first-turn", "left")
    assert "warning: first turn left leads out of the field" in res.stdout


@pytest.mark.parametrize("ext", [".geojson", ".kml", ".xml"])
def test_convert_every_format_and_check_it(tmp_path, ext):
    dst = tmp_path / ("TASKDATA.XML" if ext == ".xml" else f"field{ext}")
    res = run("field", "convert", str(EXAMPLE), str(dst))
    assert res.returncode == 0, res.stderr
    res = run("field", "check", str(dst))
    assert res.returncode == 0, res.stderr
    assert "passes: 6\n" in res.stdout and "main field area: 517.3 m²" in res.stdout
    back = tmp_path / "back"
    assert run("field", "convert", str(dst), str(back)).returncode == 0
    assert "passes: 6\n" in run("field", "check", str(back)).stdout


def test_convert_refuses_to_overwrite_without_force(tmp_path):
    dst = tmp_path / "f.geojson"
    assert run("field", "convert", str(EXAMPLE), str(dst)).returncode == 0
    res = run("field", "convert", str(EXAMPLE), str(dst))
    assert (
        res.returncode != 0
        and res.stderr.strip() == f"error: {dst}: already exists (pass overwrite to replace it)"
    )
    assert run("field", "convert", str(EXAMPLE), str(dst), "--force").returncode == 0


@pytest.mark.parametrize(
    "breakage, expected",
    [
        ("missing", "headland2.txt: file is missing"),
        ("number", "field.txt:3: latitude 'x51.98' is not a number"),
        (
            "headland",
            "headland2.txt: headland 2 does not share an edge with the main field (within 0.5 m)",
        ),
    ],
)
def test_bad_field_gives_one_error_line_and_no_traceback(tmp_path, breakage, expected):
    folder = tmp_path / "f"
    if breakage == "headland":
        write_folder(move_ring(make_field(FieldLayout()), "headland2", 0.0, 4.0), folder)
    else:
        shutil.copytree(EXAMPLE, folder)
        if breakage == "missing":
            (folder / "headland2.txt").unlink()
        else:
            lines = (folder / "field.txt").read_text().splitlines()
            lines[2] = "x51.98 5.66"
            (folder / "field.txt").write_text("\n".join(lines) + "\n")
    res = run("field", "check", str(folder))
    assert res.returncode == 1
    assert res.stdout == ""
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and err[0].endswith(expected)
    assert "Traceback" not in res.stderr


def test_unknown_format_and_unreadable_file(tmp_path):
    res = run("field", "check", str(tmp_path / "field.shp"))
    assert (
        res.returncode == 1
        and res.stderr.startswith("error: ")
        and "unknown field format '.shp'" in res.stderr
    )
    (tmp_path / "x.kml").write_bytes(b"\xff\xfe<kml")
    res = run("field", "check", str(tmp_path / "x.kml"))
    assert (
        res.returncode == 1 and res.stderr.startswith("error: ") and "Traceback" not in res.stderr
    )


def test_survey_workflow_from_the_command_line(tmp_path):
    layout = FieldLayout(lat_deg=45.0, lon_deg=-93.0, bearing_deg=95.0)
    surveys = str(tmp_path / "surveys")
    assert run("survey", "new", "north40", "--surveys", surveys).returncode == 0
    res = run(
        "survey",
        "capture",
        "north40",
        "P1",
        "45.0",
        "-93.0",
        "--fix",
        "rtk_float",
        "--surveys",
        surveys,
    )
    assert res.returncode == 1 and "capture refused" in res.stderr
    for label, g in layout_geopoints(layout).items():
        res = run(
            "survey",
            "capture",
            "north40",
            label,
            repr(g.lat),
            repr(g.lon),
            "--samples",
            "20",
            "--surveys",
            surveys,
        )
        assert res.returncode == 0, res.stderr
    assert "survey complete" in res.stdout
    show = run("survey", "show", "north40", "--surveys", surveys).stdout
    assert "missing: none" in show and "20 samples" in show
    fields = tmp_path / "fields"
    res = run("survey", "to-field", "north40", "--surveys", surveys, "--fields", str(fields))
    assert res.returncode == 0, res.stderr
    assert "6 passes" in res.stdout
    assert "passes: 6\n" in run("field", "check", str(fields / "north40")).stdout
    assert run("survey", "list", "--surveys", surveys).stdout.split() == ["north40"]


def test_incomplete_survey_names_the_missing_points(tmp_path):
    surveys = str(tmp_path)
    run("survey", "new", "s", "--surveys", surveys)
    run("survey", "capture", "s", "P1", "51.98", "5.66", "--surveys", surveys)
    res = run("survey", "to-field", "s", "--surveys", surveys, "--fields", str(tmp_path / "f"))
    assert res.returncode == 1
    assert (
        res.stderr.strip()
        == "error: survey 's' is incomplete: missing P2, P3, P4, P5, P6, P7, P8, A, B, C, D"
    )
    assert not (tmp_path / "f").exists()


def test_simulate_prints_the_paper_table_and_writes_the_report(tmp_path):
    report = tmp_path / "r.json"
    res = run("simulate", str(EXAMPLE), "--passes", "2", "--seed", "3", "--report", str(report))
    assert res.returncode == 0, res.stderr
    assert "Straight passes" in res.stdout and "Headland turns" in res.stdout
    assert "passes completed: 2 of 2" in res.stdout
    assert "StopOutsideField events: 0" in res.stdout
    r = json.loads(report.read_text())
    for p in r["passes"]:
        for key in ("lateral_error_cm", "heading_error_rad", "true_lateral_error_cm"):
            assert set(p[key]) == {"std", "mean", "min", "max"}
        assert p["lateral_error_cm"]["std"] <= 2.0
    (turn,) = r["turns"]
    for key in (
        "max_lateral_error_cm",
        "max_heading_error_rad",
        "exit_lateral_error_cm",
        "exit_heading_error_rad",
    ):
        assert isinstance(turn[key], float)
    assert r["stopped_outside_field"] is False and r["passes_completed"] == 2
    assert r["sim_time_s"] > 300.0 and r["wall_time_s"] > 0.0


def test_simulate_a_wrong_first_turn_stops_outside_field(tmp_path):
    report = tmp_path / "r.json"
    res = run(
        "simulate",
        "wageningen-2008",
        "--first-turn",
        "left",
        "--report",
        str(report),
        cwd=EXAMPLE.parents[1],
    )
    assert res.returncode == 0, res.stderr
    r = json.loads(report.read_text())
    assert r["stopped_outside_field"] is True and r["passes_completed"] == 1
    assert "StopOutsideField events: 1" in res.stdout


def test_openapi_schema_names_the_fixed_paths(tmp_path):
    out = tmp_path / "openapi.json"
    res = run("openapi", "--out", str(out))
    assert res.returncode == 0, res.stderr
    schema = json.loads(out.read_text())
    for path in (
        "/api/health",
        "/api/fields",
        "/api/fields/{field_id}",
        "/api/runs",
        "/api/runs/{run_id}/samples",
        "/api/estop",
        "/api/estop/reset",
        "/api/control/drive",
        "/api/surveys/{name}/points/{label}",
    ):
        assert path in schema["paths"], path
    assert set(schema["paths"]["/api/runs"]) == {"get", "post"}
