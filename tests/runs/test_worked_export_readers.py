"""The worked-area exports read by other people's readers, as farm and GIS software read them:
the shapefile and the GeoJSON through GDAL/OGR (``pyogrio``: the library QGIS and most farm GIS
read vector files with), the ISO 11783-10 task through an ISOXML binding generated from the
standard's schemas (``isoxml``, xsdata classes of the v4 XSD), parsed strictly: an element or
attribute the schema does not know fails the test.

Not the real farm management software (none runs here): what these readers accept is what a
schema-true importer accepts; a vendor's own quirks are not covered."""

from __future__ import annotations

import io
import warnings
import zipfile
from pathlib import Path

import isoxml.models.base.v4 as iso
import pyogrio
import pytest
import shapely
from isoxml.converter.shapely_geom import ShapelyConverterV4
from shapely.geometry import Polygon
from xsdata.formats.dataclass.parsers import XmlParser
from xsdata.formats.dataclass.parsers.config import ParserConfig

from rowpilot.field.isoxml import to_isoxml
from rowpilot.runs.worked_export import (
    task_data_zip,
    worked_geojson,
    worked_shapefile_zip,
)

from .test_worked_export import _coverage_json, _local, log_points

STRICT = XmlParser(ParserConfig(fail_on_unknown_properties=True, fail_on_unknown_attributes=True))


def _local_area(field, geom) -> float:  # type: ignore[no-untyped-def]
    parts = getattr(geom, "geoms", [geom])
    return sum(Polygon(_local(field, p.exterior.coords)).area for p in parts)


def test_gdal_reads_the_shapefile_as_wgs84_polygons_with_their_attributes(tmp_path: Path):
    field, cov, _ = _coverage_json()
    path = tmp_path / "run-7.shp.zip"
    path.write_bytes(worked_shapefile_zip(worked_geojson(cov, {"run_id": 7}), "run-7"))
    layers = {name for name, _ in pyogrio.list_layers(f"/vsizip/{path}")}
    assert layers == {"run-7-worked", "run-7-gaps"}
    meta, _, geoms, fields = pyogrio.raw.read(f"/vsizip/{path}", layer="run-7-worked")
    assert meta["crs"] == "EPSG:4326", meta["crs"]
    assert meta["geometry_type"] in ("Polygon", "MultiPolygon")
    names = list(meta["fields"])
    assert {"kind", "run_id", "area_m2"} <= set(names)
    assert fields[names.index("kind")][0] == "worked" and fields[names.index("run_id")][0] == 7
    worked = shapely.from_wkb(geoms[0])
    assert worked.is_valid
    assert _local_area(field, worked) == pytest.approx(cov["worked_area_m2"], rel=1e-4)
    _, _, gap_geoms, _ = pyogrio.raw.read(f"/vsizip/{path}", layer="run-7-gaps")
    (gap,) = (shapely.from_wkb(g) for g in gap_geoms)
    assert _local_area(field, gap) == pytest.approx(15.0, rel=0.02)  # the 10 m hoe-up strip


def test_gdal_reads_the_geojson_as_the_same_worked_area(tmp_path: Path):
    import json

    field, cov, _ = _coverage_json()
    path = tmp_path / "run-7.worked.geojson"
    path.write_text(json.dumps(worked_geojson(cov, {"run_id": 7})))
    meta, _, geoms, fields = pyogrio.raw.read(path)
    assert meta["crs"] == "EPSG:4326"
    kinds = list(fields[list(meta["fields"]).index("feature")])
    shapes = [shapely.from_wkb(g) for g in geoms]
    worked = [s for s, k in zip(shapes, kinds, strict=True) if k == "worked"]
    assert len(worked) == 1 and kinds.count("gap") == 1
    assert _local_area(field, worked[0]) == pytest.approx(cov["worked_area_m2"], rel=1e-4)


def test_the_task_data_parses_strictly_against_the_iso_11783_10_v4_schema():
    field, _, _ = _coverage_json()
    points = log_points()[:6]  # the RTK-fixed ones
    z = zipfile.ZipFile(
        io.BytesIO(task_data_zip(to_isoxml(field.definition), "run 7", points, 1.5))
    )
    td = STRICT.from_bytes(z.read("TASKDATA/TASKDATA.XML"), iso.Iso11783TaskData)
    assert td.version_major is iso.Iso11783TaskDataVersionMajor.VALUE_4
    # From the machine's side: the task controller's data (MICS), not the farm office's plan.
    assert td.data_transfer_origin is iso.Iso11783TaskDataDataTransferOrigin.MICS
    (task,) = td.tasks
    (pfd,) = td.partfields
    assert task.partfield_id_ref == pfd.id and task.status is iso.TaskStatus.Completed
    (log,) = task.time_logs
    assert log.filename == "TLG00001" and log.type is iso.TimeLogType.BinaryTimelogFileType1
    (dvc,) = td.devices
    assert task.device_allocations[0].device_id_ref == dvc.id
    ddis = {int.from_bytes(d.ddi, "big") for d in dvc.process_data}
    assert ddis == {0x008D, 0x0043}  # actual work state, actual working width
    # The partfield's main field and headlands, turned into shapely polygons by the binding's
    # own converter, are the field's.
    convert = ShapelyConverterV4()
    kinds = [p.type for p in pfd.polygons]
    assert kinds == [iso.PolygonType.Mainfield] + [iso.PolygonType.Headland] * 2
    main = _local_area(field, convert.to_shapely_polygon(pfd.polygons[0]))
    assert main == pytest.approx(field.main.area, rel=1e-5)  # 1e-9° rounded
    headlands = [_local_area(field, convert.to_shapely_polygon(p)) for p in pfd.polygons[1:]]
    assert headlands == pytest.approx([h.area for h in field.headlands], rel=1e-5)
    # The TimeLog header is a TIM with one position and the two logged values, their values
    # in the binary file (the empty attributes the standard asks for, which the binding cannot
    # turn into numbers: it warns, and keeps them empty).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tim = STRICT.from_bytes(z.read("TASKDATA/TLG00001.XML"), iso.Time)
    assert len(tim.positions) == 1 and tim.positions[0].north == ""
    assert [int.from_bytes(v.process_data_ddi, "big") for v in tim.data_log_values] == [
        0x008D,
        0x0043,
    ]
    assert all(v.device_element_id_ref.startswith("DET-") for v in tim.data_log_values)
