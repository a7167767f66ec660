"""What a run worked, in the formats farm software reads: GeoJSON, an ESRI shapefile, and an
ISO 11783-10 task with a TimeLog of position and work state.

* **GeoJSON** (RFC 7946, WGS84 ``[lon, lat]``): the worked area as one MultiPolygon feature and
  each gap as a Polygon feature, ``properties.feature`` naming which.
* **Shapefile** (a zip, as GIS tools and farm portals take it): ``<name>-worked`` and
  ``<name>-gaps`` layers, polygons with their ``.dbf`` attributes (area, width, run), a WGS84
  ``.prj`` in ESRI WKT1 and a ``.cpg`` saying UTF-8. Written with pyshp, which winds outer rings
  clockwise and holes counter-clockwise as ESRI requires.
* **ISO 11783-10 task data** (a zip holding ``TASKDATA/``): ``TASKDATA.XML`` with the field as a
  partfield (its boundary, headlands and rows, the field export's own), the robot as a device
  whose one element logs the *actual work state* (DDI 141, 0x008D: 1 hoe down, 0 up) and the
  *actual working width* (DDI 67, 0x0043, mm), and one completed task with its effective time
  and a binary TimeLog ``TLG00001``: ``TLG00001.XML`` (the header: which values each record
  holds) and ``TLG00001.BIN`` (the records, little-endian: milliseconds since midnight uint32,
  days since 1980-01-01 uint16, north and east int32 in 1e-7 degrees, position status uint8,
  then a uint8 count of logged values and per value its uint8 index in the header and its int32
  value). A task controller logs the position of the device's reference point; Rowpilot logs the
  hoe's middle there, with the element's offsets zero, so that a farm software drawing the
  working width about the logged positions draws the hoe's strip. Times are UTC.

Pure: plain data in, bytes out; the API reads the run and its field and calls these.
"""

from __future__ import annotations

import datetime as dt
import io
import struct
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import shapefile as pyshp

from rowpilot import __version__
from rowpilot.sensors.fix import FixQuality

#: ESRI WKT1 of WGS84 longitude/latitude, as ArcGIS and QGIS write it in a ``.prj``.
WGS84_PRJ = (
    'GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],'
    'PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]]'
)

#: ISO 11783-11 data dictionary: the actual work state (0 off, 1 on).
DDI_ACTUAL_WORK_STATE = 0x008D
#: ISO 11783-11 data dictionary: the actual working width, millimetres.
DDI_ACTUAL_WORKING_WIDTH = 0x0043
#: ISO 11783-10 TimeLog position status per GNSS fix quality.
POSITION_STATUS = {
    FixQuality.NONE: 0,
    FixQuality.GPS: 1,
    FixQuality.DGPS: 2,
    FixQuality.RTK_FIXED: 4,
    FixQuality.RTK_FLOAT: 5,
}
#: Position status "not available".
POSITION_STATUS_NA = 15
TIME_LOG = "TLG00001"
_EPOCH_1980 = dt.date(1980, 1, 1)


# --- GeoJSON -------------------------------------------------------------------------------


def worked_geojson(coverage: Mapping[str, Any], properties: Mapping[str, Any]) -> dict[str, Any]:
    """The worked area and the gaps of a coverage (``runs.coverage``'s JSON) as one GeoJSON
    FeatureCollection: a ``worked`` feature (with ``properties`` and the figures) and a ``gap``
    feature per gap."""
    figures = {
        k: coverage[k] for k in ("target_area_m2", "worked_area_m2", "fraction", "overlap_m2")
    }
    features: list[dict[str, Any]] = []
    for f in coverage["worked"]["features"]:
        features.append(
            {**f, "properties": {"feature": "worked", **properties, **figures, **f["properties"]}}
        )
    for k, f in enumerate(coverage["gaps"]["features"]):
        features.append(
            {**f, "properties": {"feature": "gap", "gap": k, **properties, **f["properties"]}}
        )
    return {"type": "FeatureCollection", "features": features}


# --- shapefile -----------------------------------------------------------------------------


def worked_shapefile_zip(collection: Mapping[str, Any], name: str) -> bytes:
    """A zip of two polygon shapefiles from :func:`worked_geojson`'s collection:
    ``<name>-worked`` (one record: the worked area) and ``<name>-gaps`` (one record a gap),
    each with ``.shp``, ``.shx``, ``.dbf``, ``.prj`` (WGS84) and ``.cpg``."""
    layers: dict[str, list[dict[str, Any]]] = {"worked": [], "gaps": []}
    for f in collection["features"]:
        layers["worked" if f["properties"]["feature"] == "worked" else "gaps"].append(f)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for layer, features in layers.items():
            shp, shx, dbf = io.BytesIO(), io.BytesIO(), io.BytesIO()
            w = pyshp.Writer(shp=shp, shx=shx, dbf=dbf, shapeType=pyshp.POLYGON)
            w.field("kind", "C", size=8)
            w.field("run_id", "N", size=10)
            w.field("area_m2", "N", size=14, decimal=4)
            w.field("width_m", "N", size=10, decimal=4)
            for f in features:
                p = f["properties"]
                w.shape(f["geometry"])
                w.record(
                    "worked" if layer == "worked" else "gap",
                    p.get("run_id"),
                    p.get("area_m2"),
                    p.get("width_m"),
                )
            w.close()
            base = f"{name}-{layer}"
            z.writestr(f"{base}.shp", shp.getvalue())
            z.writestr(f"{base}.shx", shx.getvalue())
            z.writestr(f"{base}.dbf", dbf.getvalue())
            z.writestr(f"{base}.prj", WGS84_PRJ)
            z.writestr(f"{base}.cpg", "UTF-8")
    return buf.getvalue()


# --- ISO 11783-10 --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LogPoint:
    """One TimeLog record: when, where the hoe was, the fix, and whether it worked.

    Attributes:
        time_s: seconds since the epoch (UTC).
        lat, lon: the hoe's middle, WGS84 degrees.
        quality: the GNSS fix (None: not known).
        working: the hoe down.
    """

    time_s: float
    lat: float
    lon: float
    quality: FixQuality | None
    working: bool


def _iso_time(time_s: float) -> str:
    return dt.datetime.fromtimestamp(time_s, dt.UTC).replace(tzinfo=None).isoformat("T", "seconds")


def _time_log_header() -> bytes:
    """``TLG00001.XML``: every record holds its time, north, east and status (the empty
    attributes), and the values of the two logged data (by their header index 0 and 1)."""
    tim = ET.Element("TIM", A="", D="4")
    ET.SubElement(tim, "PTN", A="", B="", D="")
    ET.SubElement(tim, "DLV", A=f"{DDI_ACTUAL_WORK_STATE:04X}", B="", C="DET-1")
    ET.SubElement(tim, "DLV", A=f"{DDI_ACTUAL_WORKING_WIDTH:04X}", B="", C="DET-1")
    ET.indent(tim, space=" ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(tim) + b"\n"


def time_log_records(points: Sequence[LogPoint], width_m: float) -> bytes:
    """``TLG00001.BIN``: one record per point, both values in each."""
    out = bytearray()
    width_mm = round(width_m * 1000.0)
    for p in points:
        when = dt.datetime.fromtimestamp(p.time_s, dt.UTC)
        midnight = when.replace(hour=0, minute=0, second=0, microsecond=0)
        ms = round((when - midnight).total_seconds() * 1000.0)
        days = (when.date() - _EPOCH_1980).days
        if days < 0:
            raise ValueError(f"a TimeLog counts days from 1980-01-01: {when:%Y-%m-%d} is before")
        status = POSITION_STATUS_NA if p.quality is None else POSITION_STATUS[p.quality]
        out += struct.pack("<IHiiBB", ms, days, round(p.lat * 1e7), round(p.lon * 1e7), status, 2)
        out += struct.pack("<BiBi", 0, 1 if p.working else 0, 1, width_mm)
    return bytes(out)


def task_data_zip(
    partfield_taskdata: str,
    task_name: str,
    points: Sequence[LogPoint],
    width_m: float,
) -> bytes:
    """An ISO 11783-10 task data zip (``TASKDATA/TASKDATA.XML``, ``TLG00001.XML``,
    ``TLG00001.BIN``).

    Args:
        partfield_taskdata: a ``TASKDATA.XML`` holding the field as partfield ``PFD1`` (the
            field's own ISOXML export): the device, the task and its TimeLog are added to it.
        task_name: the task's designator (the run).
        points: the TimeLog's records in time order (those with a position).
        width_m: the hoe's working width.
    """
    root = ET.fromstring(partfield_taskdata.encode())
    root.set("DataTransferOrigin", "2")  # from the task controller (the robot) to the FMIS
    root.set("TaskControllerManufacturer", "Rowpilot")
    root.set("TaskControllerVersion", __version__)
    dvc = ET.SubElement(
        root,
        "DVC",
        A="DVC-1",
        B="Rowpilot hoe",
        C=__version__,
        D="A00086000A000001",
        E="1",
        F="00000000000001",
        G="FF000000006E65",
    )
    det = ET.SubElement(dvc, "DET", A="DET-1", B="1", C="1", D="hoe", E="0", F="0")
    ET.SubElement(det, "DOR", A="2")
    ET.SubElement(det, "DOR", A="3")
    ET.SubElement(dvc, "DPD", A="2", B=f"{DDI_ACTUAL_WORK_STATE:04X}", C="1", D="8", E="Work")
    ET.SubElement(
        dvc, "DPD", A="3", B=f"{DDI_ACTUAL_WORKING_WIDTH:04X}", C="1", D="8", E="Width", F="4"
    )
    ET.SubElement(dvc, "DVP", A="4", B="0", C="0.001", D="3", E="m")
    tsk = ET.SubElement(root, "TSK", A="TSK1", B=task_name[:32], E="PFD1", G="4")
    if points:
        ET.SubElement(
            tsk, "TIM", A=_iso_time(points[0].time_s), B=_iso_time(points[-1].time_s), D="4"
        )
    ET.SubElement(tsk, "DAN", A="A00086000A000001", C="DVC-1")
    ET.SubElement(tsk, "TLG", A=TIME_LOG, C="1")
    ET.indent(root, space=" ")
    taskdata = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root) + b"\n"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("TASKDATA/TASKDATA.XML", taskdata)
        z.writestr(f"TASKDATA/{TIME_LOG}.XML", _time_log_header())
        z.writestr(f"TASKDATA/{TIME_LOG}.BIN", time_log_records(points, width_m))
    return buf.getvalue()


__all__ = [
    "DDI_ACTUAL_WORKING_WIDTH",
    "DDI_ACTUAL_WORK_STATE",
    "POSITION_STATUS",
    "WGS84_PRJ",
    "LogPoint",
    "task_data_zip",
    "time_log_records",
    "worked_geojson",
    "worked_shapefile_zip",
]
