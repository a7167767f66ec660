"""The worked area in farm software's formats (runs/worked_export.py): GeoJSON, a shapefile read
back with pyshp, and an ISO 11783-10 task whose binary TimeLog is read here byte by byte as the
standard lays it out (ISO 11783-10 annex: a record is its time and date, the header's position
values, then a count and index/value pairs), not by the writer's code."""

from __future__ import annotations

import datetime as dt
import io
import itertools
import math
import struct
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
import shapefile
from shapely.geometry import Polygon, shape

from rowpilot.field.io import load_field
from rowpilot.field.isoxml import parse_isoxml, to_isoxml
from rowpilot.planning import plan_passes
from rowpilot.runs.coverage import Hoe, Track, coverage_json
from rowpilot.runs.worked_export import (
    LogPoint,
    task_data_zip,
    worked_geojson,
    worked_shapefile_zip,
)
from rowpilot.sensors.fix import FixQuality

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
HOE = Hoe(width_m=1.5, x_m=-1.4, y_m=0.0, down_below_m=0.07)


def _coverage_json():
    """Pass 1 of the example field driven on its line, the hoe raised over 10 m of it."""
    field = load_field(EXAMPLE)
    plan = plan_passes(field)
    path = list(plan.passes[0].points)
    (x0, y0), (x1, y1) = path[0], path[-1]
    length = math.dist((x0, y0), (x1, y1))
    ux, uy = (x1 - x0) / length, (y1 - y0) / length
    heading = math.atan2(uy, ux)
    t, xs, ys, hs, hm = [], [], [], [], []
    for i in range(int((length + 4.0) / 0.05)):
        s = -2.0 + i * 0.05  # where the hoe is along the pass
        t.append(i * 0.1)
        xs.append(x0 + ux * (s + 1.4))
        ys.append(y0 + uy * (s + 1.4))
        hs.append(heading)
        hm.append(0.45 if 20.0 <= s < 30.0 else 0.05)
    track = Track(t, xs, ys, hs, hm, [0] * len(t))
    return field, coverage_json([path], field.main, field.frame, HOE, track), length


def test_the_geojson_holds_the_worked_area_and_each_gap():
    _, cov, _ = _coverage_json()
    fc = worked_geojson(cov, {"run_id": 7})
    kinds = [f["properties"]["feature"] for f in fc["features"]]
    assert kinds == ["worked", "gap"]
    worked, gap = fc["features"]
    assert worked["properties"]["run_id"] == 7
    assert worked["properties"]["fraction"] == cov["fraction"]
    assert gap["properties"]["width_m"] == pytest.approx(1.5, abs=0.03)  # the edge clips it


def _local(field, ring):
    xs, ys = field.frame.to_local([p[1] for p in ring], [p[0] for p in ring])
    return list(zip(xs.tolist(), ys.tolist(), strict=True))


def test_the_shapefile_reads_back_with_the_worked_area_and_the_gap():
    field, cov, _ = _coverage_json()
    data = worked_shapefile_zip(worked_geojson(cov, {"run_id": 7}), "run-7")
    z = zipfile.ZipFile(io.BytesIO(data))
    names = set(z.namelist())
    for layer in ("worked", "gaps"):
        assert {f"run-7-{layer}.{ext}" for ext in ("shp", "shx", "dbf", "prj", "cpg")} <= names
        assert "WGS_1984" in z.read(f"run-7-{layer}.prj").decode()

    def read(layer):
        return shapefile.Reader(
            shp=io.BytesIO(z.read(f"run-7-{layer}.shp")),
            shx=io.BytesIO(z.read(f"run-7-{layer}.shx")),
            dbf=io.BytesIO(z.read(f"run-7-{layer}.dbf")),
        )

    worked = read("worked")
    assert worked.shapeType == shapefile.POLYGON and len(worked) == 1
    rec = worked.record(0).as_dict()
    assert rec["kind"] == "worked" and rec["run_id"] == 7
    geom = shape(worked.shape(0).__geo_interface__)
    area = sum(
        Polygon(_local(field, p.exterior.coords)).area for p in getattr(geom, "geoms", [geom])
    )
    assert area == pytest.approx(cov["worked_area_m2"], rel=1e-4)
    assert rec["area_m2"] == pytest.approx(cov["worked_area_m2"], abs=1e-3)
    gaps = read("gaps")
    assert len(gaps) == 1
    gap = shape(gaps.shape(0).__geo_interface__)
    assert Polygon(_local(field, gap.exterior.coords)).area == pytest.approx(15.0, rel=0.02)
    # ESRI winds an outer ring clockwise: a positive signed area in (lon, lat) is counter-clockwise.
    pts = gaps.shape(0).points
    signed = sum(a[0] * b[1] - b[0] * a[1] for a, b in itertools.pairwise(pts)) / 2
    assert signed < 0


def _read_time_log(header: bytes, records: bytes) -> list[dict]:
    """The TimeLog as the standard defines it, for a header whose TIM and PTN values are all in
    the records (the empty attributes) and whose DLVs are indexed in header order."""
    tim = ET.fromstring(header)
    assert tim.tag == "TIM" and tim.get("A") == "" and tim.get("D") == "4"
    ptn = tim.find("PTN")
    present = [a for a in "ABCDEFGHI" if ptn.get(a) == ""]
    layout = {
        "A": "i",
        "B": "i",
        "C": "i",
        "D": "B",
        "E": "H",
        "F": "H",
        "G": "B",
        "H": "I",
        "I": "H",
    }
    ddis = [int(d.get("A"), 16) for d in tim.findall("DLV")]
    out, at = [], 0
    while at < len(records):
        ms, days = struct.unpack_from("<IH", records, at)
        at += 6
        rec = {"when": dt.datetime(1980, 1, 1) + dt.timedelta(days=days, milliseconds=ms)}
        for a in present:
            (rec[a],) = struct.unpack_from("<" + layout[a], records, at)
            at += struct.calcsize(layout[a])
        (n,) = struct.unpack_from("<B", records, at)
        at += 1
        for _ in range(n):
            k, v = struct.unpack_from("<Bi", records, at)
            at += 5
            rec[ddis[k]] = v
        out.append(rec)
    return out


def log_points() -> list[LogPoint]:
    """Six RTK-fixed points 0.1 s apart from 2026-05-14 09:30 UTC, the hoe down from the fourth,
    then one float point with the hoe up."""
    t0 = dt.datetime(2026, 5, 14, 9, 30, 0, tzinfo=dt.UTC).timestamp()
    return [
        LogPoint(t0 + 0.1 * i, 51.98 + 1e-6 * i, 5.66 - 2e-6 * i, FixQuality.RTK_FIXED, i >= 3)
        for i in range(6)
    ] + [LogPoint(t0 + 0.6, 51.98, 5.66, FixQuality.RTK_FLOAT, False)]


def test_the_task_data_carries_the_field_the_device_and_a_time_log_of_position_and_state():
    field, _, _ = _coverage_json()
    points = log_points()
    data = task_data_zip(to_isoxml(field.definition), "run 7: example", points, 1.5)
    z = zipfile.ZipFile(io.BytesIO(data))
    assert sorted(z.namelist()) == [
        "TASKDATA/TASKDATA.XML",
        "TASKDATA/TLG00001.BIN",
        "TASKDATA/TLG00001.XML",
    ]
    taskdata = z.read("TASKDATA/TASKDATA.XML")
    root = ET.fromstring(taskdata)
    assert root.tag == "ISO11783_TaskData" and root.get("VersionMajor") == "4"
    assert root.get("DataTransferOrigin") == "2"
    (tsk,) = root.findall("TSK")
    assert tsk.get("E") == "PFD1" and tsk.get("G") == "4"  # the partfield; completed
    assert tsk.find("TLG").get("A") == "TLG00001" and tsk.find("TLG").get("C") == "1"
    tim = tsk.find("TIM")
    assert (tim.get("A"), tim.get("B"), tim.get("D")) == (
        "2026-05-14T09:30:00",
        "2026-05-14T09:30:00",
        "4",
    )
    dvc = root.find("DVC")
    ddis = {int(d.get("B"), 16) for d in dvc.findall("DPD")}
    assert ddis == {0x008D, 0x0043}  # actual work state, actual working width
    assert len(dvc.get("D")) == 16 and len(dvc.get("F")) == 14 and len(dvc.get("G")) == 14
    # The field reads back through the ISOXML import as the field it was.
    again = parse_isoxml(taskdata, "TASKDATA.XML")
    assert again.name == field.definition.name
    assert len(again.boundary.points) == len(field.definition.boundary.points)
    assert len(again.rows) == len(field.definition.rows)

    log = _read_time_log(z.read("TASKDATA/TLG00001.XML"), z.read("TASKDATA/TLG00001.BIN"))
    assert len(log) == len(points)
    assert [r[0x008D] for r in log] == [0, 0, 0, 1, 1, 1, 0]
    assert {r[0x0043] for r in log} == {1500}
    assert [r["D"] for r in log] == [4] * 6 + [5]  # RTK fixed, then float
    assert log[5]["A"] == round((51.98 + 5e-6) * 1e7) and log[5]["B"] == round((5.66 - 1e-5) * 1e7)
    assert log[0]["when"] == dt.datetime(2026, 5, 14, 9, 30, 0)
    assert log[4]["when"] == dt.datetime(2026, 5, 14, 9, 30, 0, 400000)
