"""Shapefiles as farm software writes them, for the reader's tests: through pyshp's Writer, and
byte by byte after the ESRI Shapefile Technical Description (July 1998) and dBASE III, so that
the reader is not tested against its own library's writer only.
"""

from __future__ import annotations

import io
import struct
import zipfile
from collections.abc import Sequence

import shapefile as pyshp

XY = tuple[float, float]
Part = list[XY]

# The .prj files ArcGIS and QGIS write: ESRI WKT1 on one line, parameters as in EPSG's
# definitions (EPSG:4326; EPSG:25832, UTM zone 32N on GRS 1980; EPSG:28992, the oblique
# stereographic Rijksdriehoeksstelsel on Bessel 1841).
WGS84_PRJ = (
    'GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],'
    'PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]]'
)
UTM32N_PRJ = (
    'PROJCS["ETRS_1989_UTM_Zone_32N",GEOGCS["GCS_ETRS_1989",DATUM["D_ETRS_1989",'
    'SPHEROID["GRS_1980",6378137.0,298.257222101]],PRIMEM["Greenwich",0.0],'
    'UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],'
    'PARAMETER["False_Easting",500000.0],PARAMETER["False_Northing",0.0],'
    'PARAMETER["Central_Meridian",9.0],PARAMETER["Scale_Factor",0.9996],'
    'PARAMETER["Latitude_Of_Origin",0.0],UNIT["Meter",1.0]]'
)
RD_NEW_PRJ = (
    'PROJCS["Amersfoort_RD_New",GEOGCS["GCS_Amersfoort",DATUM["D_Amersfoort",'
    'SPHEROID["Bessel_1841",6377397.155,299.1528128]],PRIMEM["Greenwich",0.0],'
    'UNIT["Degree",0.0174532925199433]],PROJECTION["Double_Stereographic"],'
    'PARAMETER["False_Easting",155000.0],PARAMETER["False_Northing",463000.0],'
    'PARAMETER["Central_Meridian",5.38763888888889],PARAMETER["Scale_Factor",0.9999079],'
    'PARAMETER["Latitude_Of_Origin",52.15616055555555],UNIT["Meter",1.0]]'
)

POLYLINE, POLYGON = 3, 5


def rectangle(x: float, y: float, w: float, h: float) -> Part:
    """A closed rectangle ring, clockwise (an outer ring in ESRI's winding)."""
    return [(x, y), (x, y + h), (x + w, y + h), (x + w, y), (x, y)]


def reversed_ring(ring: Part) -> Part:
    """The ring the other way round (counter-clockwise: a hole in ESRI's winding)."""
    return ring[::-1]


# --- pyshp's Writer ----------------------------------------------------------------------------


def pyshp_files(
    stem: str,
    shape_type: int,
    shapes: Sequence[Sequence[Part] | None],
    fields: Sequence[tuple[str, str, int, int]],
    records: Sequence[Sequence[object]],
    *,
    prj: str | None = None,
    cpg: str | None = None,
    encoding: str = "utf-8",
) -> dict[str, bytes]:
    """A shapefile's files written by pyshp (``None`` in ``shapes`` writes a Null shape)."""
    shp, shx, dbf = io.BytesIO(), io.BytesIO(), io.BytesIO()
    writer = pyshp.Writer(shp=shp, shx=shx, dbf=dbf, shapeType=shape_type, encoding=encoding)
    for field in fields:
        writer.field(*field)
    for parts, record in zip(shapes, records, strict=True):
        if parts is None:
            writer.null()
        elif shape_type == POLYGON:
            writer.poly([list(p) for p in parts])
        elif shape_type == 15:
            writer.polyz([[(x, y, 42.0) for x, y in p] for p in parts])
        elif shape_type == POLYLINE:
            writer.line([list(p) for p in parts])
        elif shape_type == 1:
            writer.point(*parts[0][0])
        elif shape_type == 31:
            writer.multipatch([[(x, y, 0.0) for x, y in p] for p in parts], [pyshp.OUTER_RING])
        writer.record(*record)
    writer.close()
    files = {f"{stem}.shp": shp.getvalue(), f"{stem}.shx": shx.getvalue()}
    files[f"{stem}.dbf"] = dbf.getvalue()
    if prj is not None:
        files[f"{stem}.prj"] = prj.encode("ascii")
    if cpg is not None:
        files[f"{stem}.cpg"] = cpg.encode("ascii")
    return files


# --- byte by byte, after the ESRI Shapefile Technical Description --------------------------------


def _main_header(length_bytes: int, shape_type: int, box: tuple[float, ...]) -> bytes:
    """The 100-byte header of a .shp or .shx: file code 9994 and the length in 16-bit words
    big-endian, version 1000, shape type and bounding box little-endian (Z and M unused: 0)."""
    head = struct.pack(">7i", 9994, 0, 0, 0, 0, 0, length_bytes // 2)
    head += struct.pack("<2i", 1000, shape_type)
    head += struct.pack("<8d", *box, 0.0, 0.0, 0.0, 0.0)
    assert len(head) == 100
    return head


def _box(points: Sequence[XY]) -> tuple[float, float, float, float]:
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return (min(xs), min(ys), max(xs), max(ys))


def esri_shp_shx(shape_type: int, shapes: Sequence[Sequence[Part]]) -> tuple[bytes, bytes]:
    """A PolyLine (3) or Polygon (5) .shp and its .shx index.

    Each record: its number (from 1) and content length in 16-bit words, big-endian; then the
    content, little-endian: shape type, box (Xmin, Ymin, Xmax, Ymax), NumParts, NumPoints,
    the index of each part's first point, the points as X, Y doubles.
    """
    records, index = [], []
    offset = 100
    for number, parts in enumerate(shapes, start=1):
        points = [p for part in parts for p in part]
        starts = [sum(len(p) for p in parts[:k]) for k in range(len(parts))]
        content = struct.pack("<i4d2i", shape_type, *_box(points), len(parts), len(points))
        content += struct.pack(f"<{len(parts)}i", *starts)
        content += b"".join(struct.pack("<2d", x, y) for x, y in points)
        records.append(struct.pack(">2i", number, len(content) // 2) + content)
        index.append(struct.pack(">2i", offset // 2, len(content) // 2))
        offset += 8 + len(content)
    box = _box([p for parts in shapes for part in parts for p in part])
    shp = _main_header(offset, shape_type, box) + b"".join(records)
    shx = _main_header(100 + 8 * len(index), shape_type, box) + b"".join(index)
    return shp, shx


def dbase3(
    fields: Sequence[tuple[str, str, int, int]],
    rows: Sequence[Sequence[object]],
    *,
    encoding: str,
    deleted: Sequence[int] = (),
    language_driver: int = 0x57,
) -> bytes:
    """A dBASE III table as ArcGIS writes one beside a shapefile.

    Header (32 bytes, little-endian): version 3, date of last update (YY since 1900, MM, DD),
    number of records, header length, record length, reserved bytes with the language driver
    at byte 29 (0x57: ANSI). A 32-byte descriptor per field (name in 11 NUL-padded bytes, type,
    4 reserved, length, decimal count, 14 reserved), then 0x0D. Each record: a deletion flag
    (space, or ``*`` for a record deleted), the values (C left-aligned, N right-aligned, padded
    with spaces); 0x1A ends the file. ``deleted`` holds the 0-based rows flagged deleted.
    """
    header_len = 32 + 32 * len(fields) + 1
    record_len = 1 + sum(size for _, _, size, _ in fields)
    head = struct.pack(
        "<4BIHH17xB2x", 3, 124, 3, 14, len(rows), header_len, record_len, language_driver
    )
    for name, kind, size, decimals in fields:
        head += name.encode("ascii").ljust(11, b"\0") + kind.encode("ascii") + bytes(4)
        head += bytes([size, decimals]) + bytes(14)
    head += b"\r"
    body = b""
    for k, row in enumerate(rows):
        body += b"*" if k in deleted else b" "
        for (_, kind, size, decimals), value in zip(fields, row, strict=True):
            if kind == "N":
                text = f"{value:.{decimals}f}" if decimals else str(value)
                body += text.encode("ascii").rjust(size)
            else:
                body += str(value).encode(encoding).ljust(size)[:size]
    assert len(head) == header_len and len(body) == record_len * len(rows)
    return head + body + b"\x1a"


def esri_files(
    stem: str,
    shape_type: int,
    shapes: Sequence[Sequence[Part]],
    fields: Sequence[tuple[str, str, int, int]],
    rows: Sequence[Sequence[object]],
    *,
    prj: str | None,
    cpg: str | None = None,
    encoding: str = "cp1252",
    deleted: Sequence[int] = (),
) -> dict[str, bytes]:
    """A shapefile's files written byte by byte (.shp, .shx, .dbf, and .prj and .cpg)."""
    shp, shx = esri_shp_shx(shape_type, shapes)
    files = {f"{stem}.shp": shp, f"{stem}.shx": shx}
    files[f"{stem}.dbf"] = dbase3(fields, rows, encoding=encoding, deleted=deleted)
    if prj is not None:
        files[f"{stem}.prj"] = prj.encode("ascii")
    if cpg is not None:
        files[f"{stem}.cpg"] = cpg.encode("ascii")
    return files


def zipped(files: dict[str, bytes], folder: str = "") -> bytes:
    """The files in a zip, as a farm portal or QGIS packs them (in ``folder``, if given)."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        if folder:
            archive.writestr(zipfile.ZipInfo(folder + "/"), b"")
        for name, data in files.items():
            archive.writestr(f"{folder}/{name}" if folder else name, data)
    return out.getvalue()
