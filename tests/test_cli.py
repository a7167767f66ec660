"""The rowpilot command as users run it: the installed entry point, real files, exit codes."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rowpilot.field.synthetic import EDGE_ROWS, FieldLayout, layout_geopoints, make_field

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
    assert "main field area: 404.8 m²" in out
    assert "headland 1 area: 162.0 m²" in out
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
    assert res.returncode == 1  # the route check: pass 2 lies outside the field


@pytest.mark.parametrize("ext", [".geojson", ".kml", ".xml"])
def test_convert_every_format_and_check_it(tmp_path, ext):
    dst = tmp_path / ("TASKDATA.XML" if ext == ".xml" else f"field{ext}")
    res = run("field", "convert", str(EXAMPLE), str(dst))
    assert res.returncode == 0, res.stderr
    res = run("field", "check", str(dst))
    assert res.returncode == 0, res.stderr
    assert "passes: 6\n" in res.stdout and "main field area: 404.8 m²" in res.stdout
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
    res = run("field", "check", str(tmp_path / "field.gpkg"))
    assert (
        res.returncode == 1
        and res.stderr.startswith("error: ")
        and "unknown field format '.gpkg'" in res.stderr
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


def test_simulate_steers_on_the_fused_pose_unless_told_each_fix(tmp_path):
    figures = {}
    for steer in ("fused", "gnss"):
        report = tmp_path / f"{steer}.json"
        args = ("--passes", "1", "--seed", "3", "--steer-on", steer, "--report", str(report))
        res = run("simulate", str(EXAMPLE), *args)
        assert res.returncode == 0, res.stderr
        assert ("steering on each fix" in res.stdout.splitlines()[0]) == (steer == "gnss")
        r = json.loads(report.read_text())
        assert r["settings"]["steer_on"] == steer and r["passes_completed"] == 1
        figures[steer] = r["passes"][0]["lateral_error_cm"]["std"]
    # Measured to the pose each steers on: the fused pose leaves out the fixes' scatter.
    assert figures["fused"] < 0.6 * figures["gnss"], figures
    res = run("simulate", str(EXAMPLE), "--steer-on", "wheels")
    assert res.returncode == 2 and "invalid choice: 'wheels'" in res.stderr


def test_simulate_a_wrong_first_turn_stops_outside_field(tmp_path):
    # The route check refuses this route (pass 2 lies outside the field); the operator's
    # override drives it, so that StopOutsideField, the safety behaviour, is what stops it.
    report = tmp_path / "r.json"
    res = run(
        "simulate",
        "wageningen-2008",
        "--first-turn",
        "left",
        "--allow-misfit",
        "--report",
        str(report),
        cwd=EXAMPLE.parents[1],
    )
    assert res.returncode == 0, res.stderr
    assert res.stderr.startswith("warning: route does not fit, driven all the same")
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


# A parcel register as QGIS exports it: no roles, names in the attribute table.
REGISTER = """{
"type": "FeatureCollection",
"name": "percelen_2024",
"crs": { "type": "name", "properties": { "name": "urn:ogc:def:crs:OGC:1.3:CRS84" } },
"features": [
{ "type": "Feature", "properties": { "fid": 1, "name": "Achter de schuur", "gewas": "Suikerbieten" }, "geometry": { "type": "MultiPolygon", "coordinates": [ [ [ [ 5.66, 51.987 ], [ 5.662, 51.987 ], [ 5.662, 51.988 ], [ 5.66, 51.988 ], [ 5.66, 51.987 ] ] ] ] } },
{ "type": "Feature", "properties": { "fid": 2, "name": "Dijkstuk", "gewas": "Grasland" }, "geometry": { "type": "Polygon", "coordinates": [ [ [ 5.664, 51.987 ], [ 5.665, 51.987 ], [ 5.665, 51.9875 ], [ 5.664, 51.9875 ], [ 5.664, 51.987 ] ] ] } },
{ "type": "Feature", "properties": { "fid": 3, "name": null, "gewas": "Mais" }, "geometry": { "type": "Polygon", "coordinates": [ [ [ 5.67, 51.99 ], [ 5.672, 51.99 ], [ 5.672, 51.991 ], [ 5.67, 51.991 ], [ 5.67, 51.99 ] ] ] } }
]
}
"""
PICK = "pick one with --feature N|NAME"
LISTING = (
    "   1        1.53 ha  Achter de schuur\n"
    "   2        0.38 ha  Dijkstuk\n"
    "   3        1.53 ha  (no name)\n"
)


def test_field_check_lists_the_fields_of_a_register_and_asks_for_one(tmp_path):
    path = tmp_path / "percelen.geojson"
    path.write_text(REGISTER, encoding="utf-8")
    res = run("field", "check", str(path))
    assert res.returncode == 1
    assert res.stdout == f"fields in {path}:\n{LISTING}"
    assert res.stderr == f"error: {path}: 3 fields in the file: {PICK}\n"
    res = run("field", "check", str(path), "--feature", "4")
    assert (res.returncode, res.stdout) == (1, f"fields in {path}:\n{LISTING}")
    assert res.stderr == (
        f"error: {path}: no field 4 in the file (they are numbered 1 to 3): {PICK}\n"
    )
    res = run("field", "convert", str(path), str(tmp_path / "out"), "--feature", "Wei")
    assert res.returncode == 1 and res.stdout.endswith(LISTING)
    assert res.stderr == f"error: {path}: no field named 'Wei' in the file: {PICK}\n"
    assert not (tmp_path / "out").exists()


def test_a_picked_boundary_alone_says_everything_it_lacks(tmp_path):
    path = tmp_path / "percelen.geojson"
    path.write_text(REGISTER, encoding="utf-8")
    res = run("field", "check", str(path), "--feature", "dijkstuk")
    assert (res.returncode, res.stdout) == (1, "")
    assert res.stderr == (
        f"error: {path}: field 2 of 3 (Dijkstuk), no headlands, no rows: give --headland-width "
        "M (and --row-bearing DEG, or a guidance line) to derive them\n"
    )
    res = run("field", "check", str(path), "--feature", "dijkstuk", "--row-bearing", "10")
    assert (res.returncode, res.stdout) == (1, "")
    assert res.stderr == (
        f"error: {path}: --row-bearing sets the rows of a derived field: give --headland-width "
        "M too\n"
    )
    res = run("field", "check", str(EXAMPLE), "--feature", "1")
    assert res.stderr == (
        f"error: {EXAMPLE}: picking one field of several works in GeoJSON and KML files only\n"
    )


def test_a_boundary_becomes_a_field_with_a_headland_width(tmp_path):
    path = tmp_path / "percelen.geojson"
    path.write_text(REGISTER, encoding="utf-8")
    res = run(
        "field", "check", str(path), "--feature", "dijkstuk", "--headland-width", "12", "--json"
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["headlands"]["headland_width_m"] == 12.0
    assert summary["headlands"]["layout"] in ("end headlands", "headland ring")
    assert summary["passes"] == len(summary["pass_plan"]) >= 2
    text = run("field", "check", str(path), "--feature", "2", "--headland-width", "12")
    assert text.returncode == 0, text.stderr
    line = next(ln for ln in text.stdout.splitlines() if ln.startswith("headlands: "))
    assert line.startswith(
        f"headlands: derived from the boundary, {summary['headlands']['layout']}"
    )
    # convert writes the derived field; it checks again as it is, with the same passes.
    out = tmp_path / "dijkstuk.geojson"
    res = run("field", "convert", str(path), str(out), "--feature", "2", "--headland-width", "12")
    assert res.returncode == 0, res.stderr
    again = json.loads(run("field", "check", str(out), "--json").stdout)
    assert again["passes"] == summary["passes"]
    assert again["headlands"] == summary["headlands"]
    shallow = run("field", "check", str(path), "--feature", "2", "--headland-width", "5")
    assert shallow.returncode == 1
    assert "a headland of 5 m is too shallow for the robot's turns" in shallow.stderr


def _ge(points) -> str:
    return " ".join(f"{p.lon:.8f},{p.lat:.8f},0" for p in points)


def test_a_google_earth_register_with_headlands_and_ab_lines_is_checked_and_converted(tmp_path):
    g = layout_geopoints(FieldLayout())
    far = layout_geopoints(FieldLayout(lat_deg=51.99, lon_deg=5.67))

    def polygon(name: str, pts, *labels: str) -> str:
        ring = _ge([pts[k] for k in (*labels, labels[0])])
        return (
            f"<Placemark><name>{name}</name><styleUrl>#m_ylw-pushpin</styleUrl><Polygon>"
            "<tessellate>1</tessellate><outerBoundaryIs><LinearRing><coordinates>\n"
            f"        {ring}\n      </coordinates></LinearRing></outerBoundaryIs></Polygon>"
            "</Placemark>\n"
        )

    def line(name: str, a, b) -> str:
        return (
            f"<Placemark><name>{name}</name><LineString><tessellate>1</tessellate>"
            f"<coordinates>{_ge([a, b])}</coordinates></LineString></Placemark>\n"
        )

    kml = f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2">
<Document>
  <name>Bedrijf.kml</name>
  <Style id="m_ylw-pushpin"><LineStyle><color>ff00ffff</color></LineStyle></Style>
  <Folder><name>Percelen</name>
{polygon("Kavel 12", far, "P3", "P4", "P6", "P5")}{polygon("Beet 2008", g, "P3", "P4", "P6", "P5")}  </Folder>
  <Folder><name>Kopakkers</name>
{polygon("headland 1", g, "P1", "P2", "P4", "P3")}{polygon("headland 2", g, "P5", "P6", "P8", "P7")}  </Folder>
{line("AB", g["A"], g["B"])}{line("CD", g["C"], g["D"])}</Document>
</kml>
"""
    path = tmp_path / "bedrijf.kml"
    path.write_text(kml, encoding="utf-8")
    res = run("field", "check", str(path))
    assert res.returncode == 1
    assert res.stdout == (
        f"fields in {path}:\n   1        0.04 ha  Kavel 12\n   2        0.04 ha  Beet 2008\n"
    )
    assert res.stderr == f"error: {path}: 2 fields in the file: {PICK}\n"
    # The rows lie as the paper surveyed them, the first 0.75 m from the edge: the robot
    # sticks out 12.5 cm on the edge passes, so the route check wants a boundary margin.
    res = run("field", "check", str(path), "--feature", "2")
    assert res.returncode == 1
    assert "passes: 6\n" in res.stdout and "main field area: 405.0 m²" in res.stdout
    assert "route: does not fit: pass 1 sticks out 0.13 m at" in res.stdout
    res = run("field", "check", str(path), "--feature", "2", "--boundary-margin", "0.3")
    assert res.returncode == 0, res.stdout
    dst = tmp_path / "beet.geojson"
    res = run(
        "field", "convert", str(path), str(dst), "--feature", "beet 2008", "--boundary-margin",
        "0.3",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    res = run("field", "check", str(dst))
    assert res.returncode == 0, res.stdout
    assert "passes: 6\n" in res.stdout
    assert json.loads(dst.read_text())["name"] == "Beet 2008"


def test_a_parcel_with_a_pond_is_checked_in_cells(tmp_path):
    # A parcel as QGIS exports one with a hole for a pond (the hole clockwise, as RFC 7946 has).
    from rowpilot.geometry import FieldFrame

    frame = FieldFrame(52.52, 5.70)

    def lonlat(xy):
        pts = [frame.point_to_wgs84(x, y) for x, y in xy]
        return [[round(p.lon, 9), round(p.lat, 9)] for p in [*pts, pts[0]]]

    pond = [
        (32 + 4 * math.cos(k * math.pi / 12), 45 - 4 * math.sin(k * math.pi / 12))
        for k in range(24)
    ]
    doc = {
        "type": "FeatureCollection",
        "name": "percelen",
        "features": [
            {
                "type": "Feature",
                "properties": {"NAME": "Vijverkamp"},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [lonlat([(0, 0), (64, 0), (64, 90), (0, 90)]), lonlat(pond)],
                },
            }
        ],
    }
    path = tmp_path / "vijver.geojson"
    path.write_text(json.dumps(doc), encoding="utf-8")
    res = run("field", "check", str(path), "--headland-width", "12", "--row-bearing", "0")
    assert res.returncode == 0, res.stderr
    assert "no-go zones: 1 (each with its own headland; outside the field)\n" in res.stdout
    assert "cells: 4 (the main field is worked in parts, one after another, with 2 transit(s)" in (
        res.stdout
    )
    summary = json.loads(
        run(
            "field", "check", str(path), "--headland-width", "12", "--row-bearing", "0", "--json"
        ).stdout
    )
    assert (summary["cells"], summary["transits"], summary["no_go_zones"]) == (4, 2, 1)
    assert summary["passes"] == len(summary["pass_plan"])
    assert sum(1 for p in summary["pass_plan"] if p["transit"]) == 2


def test_a_boundary_margin_lets_the_edge_pass_run(tmp_path):
    from rowpilot.field.geojson import to_geojson

    layout = EDGE_ROWS
    path = tmp_path / "lote.geojson"
    path.write_text(to_geojson(make_field(layout)), encoding="utf-8")
    res = run("field", "check", str(path), "--boundary-margin", "0.3")
    assert res.returncode == 0, res.stderr
    assert "boundary margin: 0.30 m (StopOutsideField lets the robot reach this far beyond" in (
        res.stdout
    )
    # Without the margin the route check refuses the route before the start, naming pass 1 and
    # how far it sticks out; overridden, StopOutsideField stops the robot at once.
    refused = run("simulate", str(path), "--passes", "1", "--seed", "1")
    assert (refused.returncode, refused.stdout) == (1, "")
    assert refused.stderr.startswith("error: route does not fit: pass 1 sticks out 0.13 m at (")
    assert refused.stderr.count("\n") == 1
    plain = run("simulate", str(path), "--passes", "1", "--seed", "1", "--allow-misfit")
    assert plain.returncode == 0, plain.stderr
    assert "StopOutsideField events: 1" in plain.stdout
    grown = run("simulate", str(path), "--passes", "1", "--seed", "1", "--boundary-margin", "0.3")
    assert grown.returncode == 0, grown.stderr
    assert "StopOutsideField events: 0" in grown.stdout
    assert "passes completed: 1 of 1" in grown.stdout
    bad = run("field", "check", str(path), "--boundary-margin", "5")
    assert bad.returncode == 1
    assert "boundary_margin_m must be from 0 to 2 m, got 5.0" in bad.stderr


def test_field_check_sweeps_the_route_and_says_whether_it_fits(tmp_path):
    # The example field: every pass and turn listed, then the route line, exit 0.
    res = run("field", "check", str(EXAMPLE))
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    route = [ln for ln in lines if ln.startswith(("  pass ", "  turn "))]
    assert [ln.split(":")[0].split(" (")[0].strip() for ln in route] == [
        "pass 1", "turn 1", "pass 2", "turn 2", "pass 3", "turn 3", "pass 4", "turn 4",
        "pass 5", "turn 5", "pass 6",
    ]  # fmt: skip
    assert lines[-1].startswith("route: fits, smallest clearance ") and lines[-2] == route[-1]
    # Every summary line is still there, before them.
    assert lines.index("passes: 6") < lines.index(route[0])
    # A field surveyed as the paper did (the first row 0.75 m from the edge): exit 1, and the
    # JSON says the same.
    path = tmp_path / "beet.geojson"
    from rowpilot.field.geojson import to_geojson

    path.write_text(to_geojson(make_field(FieldLayout())), encoding="utf-8")
    res = run("field", "check", str(path), "--generator", "paper", "--speed", "0.5")
    assert res.returncode == 1 and res.stderr == ""
    last = res.stdout.splitlines()[-1]
    assert last.startswith("route: does not fit: pass 1 sticks out 0.13 m at (")
    assert "  pass 1: clearance -0.19 m at " in res.stdout and ", does not fit\n" in res.stdout
    assert "  turn 1 (paper, headland 2): clearance " in res.stdout
    j = run("field", "check", str(path), "--json")
    assert j.returncode == 1
    got = json.loads(j.stdout)["route"]
    assert got["fits"] is False and got["line"].startswith("route: does not fit: pass 1 ")
    assert got["stretches"][0]["label"] == "pass 1" and got["misfits"][0] == 0
    assert got["stretches"][0]["contour_clearance_m"] == pytest.approx(-0.125, abs=0.01)
    # With the margin the route fits.
    res = run("field", "check", str(path), "--boundary-margin", "0.3")
    assert res.returncode == 0, res.stdout
    assert res.stdout.splitlines()[-1].startswith("route: fits, smallest clearance ")
    bad = run("field", "check", str(path), "--speed", "0")
    assert (bad.returncode, bad.stderr) == (1, "error: --speed must be at least 0.01 m/s\n")
    bad = run("simulate", str(path), "--speed", "1e-320")
    assert (bad.returncode, bad.stderr) == (1, "error: --speed must be at least 0.01 m/s\n")
