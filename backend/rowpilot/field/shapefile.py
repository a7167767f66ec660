"""ESRI shapefiles as farm portals, QGIS and ArcGIS export them: a ``.zip``, or the ``.shp``
(geometry) with its ``.dbf`` (attribute table), ``.prj`` (coordinate system), ``.shx`` (index)
and ``.cpg`` (the table's text encoding) side by side.

Read with pyshp. The ``.prj``'s WKT (ESRI WKT1 as ArcGIS and QGIS write it, or OGC WKT) is
parsed by pyproj, and every coordinate is converted from it to WGS84; without a ``.prj`` the
coordinates are taken as WGS84 longitude and latitude only if they all are in range. Each
Polygon record (PolygonZ and PolygonM too) is a field boundary, named by the first attribute of
``NAME_ATTRIBUTES`` the table has, its holes (a pond) the field's no-go zones; each PolyLine
record is a guidance line (a row A→B, or a curve through its points); Points are ignored,
MultiPatches refused. A shapefile holds one kind of shape and has no roles, so it supplies no
headlands. Several polygons make a farm register, from which one is picked
(``FieldFile.pick``). Of a zip with several layers, the one of polygons is read.
"""

from __future__ import annotations

import codecs
import io
import math
import struct
import warnings
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import date
from pathlib import PurePosixPath

import shapefile as pyshp
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError, ProjError
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from rowpilot.field.choice import Boundary, FieldFile, Supplies
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import Ring, Row
from rowpilot.field.validate import check_lat_lon
from rowpilot.geometry import GeoPoint

#: The files of one shapefile that are read, by extension (others, .sbn or .qmd, are ignored).
MEMBERS = (".shp", ".shx", ".dbf", ".prj", ".cpg")
#: Attributes that name a parcel, first found first (compared case-insensitively): English,
#: and the German portals' Feldname, Schlag(name) and Feldblock identifier (FLIK).
NAME_ATTRIBUTES = ("NAME", "FIELD_NAME", "FELDNAME", "SCHLAG", "SCHLAGNAME", "FLIK", "PARCEL")
#: The most a zip's shapefiles may unpack to (a farm's export is kilobytes; a zip bomb is not).
MAX_UNPACKED_BYTES = 100_000_000
SUPPLIES = Supplies(
    boundary="a Polygon record",
    headland="a shapefile has no roles to mark them",
    row="a PolyLine record, which a Polygon shapefile cannot hold",
)

#: The ESRI Shapefile Technical Description (1998): the file code and header length of .shp/.shx.
FILE_CODE = 9994
HEADER_BYTES = 100
SHAPE_TYPES = {
    0: "Null",
    1: "Point",
    3: "PolyLine",
    5: "Polygon",
    8: "MultiPoint",
    11: "PointZ",
    13: "PolyLineZ",
    15: "PolygonZ",
    18: "MultiPointZ",
    21: "PointM",
    23: "PolyLineM",
    25: "PolygonM",
    28: "MultiPointM",
    31: "MultiPatch",
}
POLYGONS = (5, 15, 25)
POLYLINES = (3, 13, 23)
MULTIPATCH = 31
#: Content bytes of a PolyLine or Polygon record before its part indices: type, box, counts.
_PARTS_AT, _PARTS_HEADER = 36, 44
_WGS84 = CRS.from_epsg(4326)
#: What pyshp raises on a table or record it cannot read.
_READ_ERRORS = (pyshp.ShapefileException, struct.error, ValueError, IndexError, KeyError)

XY = tuple[float, float]


@dataclass(frozen=True, slots=True)
class _Layer:
    """The files of one shapefile: its path without extension and its members by extension."""

    stem: str
    members: dict[str, str]

    def member(self, ext: str) -> str:
        """The member's name, or the name it would have (for a message saying it is missing)."""
        return self.members.get(ext, self.stem + ext)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _listing(names: Sequence[str], most: int = 5) -> str:
    shown = ", ".join(names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


def _junk(name: str) -> bool:
    """A macOS resource fork or Finder folder, as zips made on a Mac carry."""
    path = PurePosixPath(name)
    return path.parts[:1] == ("__MACOSX",) or path.name.startswith("._")


def _layers(names: Sequence[str]) -> list[_Layer]:
    """The shapefiles among file names, grouped by stem (extensions in any case)."""
    groups: dict[str, _Layer] = {}
    for name in names:
        ext = PurePosixPath(name).suffix.lower()
        if ext not in MEMBERS or _junk(name):
            continue
        stem = name[: -len(ext)]
        layer = groups.setdefault(stem.casefold(), _Layer(stem, {}))
        layer.members.setdefault(ext, name)
    return [layer for layer in groups.values() if ".shp" in layer.members]


def _shape_type(shp: bytes) -> int | None:
    """The shape type in a .shp header, or None when it has none."""
    if len(shp) < HEADER_BYTES or struct.unpack_from(">i", shp, 0)[0] != FILE_CODE:
        return None
    return int(struct.unpack_from("<i", shp, 32)[0])


def _pick_layer(files: dict[str, bytes], display: str, among: str) -> _Layer:
    """The one shapefile in ``files``, or the one of polygons of several."""
    names = [n for n in files if not _junk(n)]
    layers = _layers(names)
    if not layers:
        held = _listing(names) if names else "it is empty"
        raise FieldError(
            Where(display),
            f"no .shp file {among} ({held}): a shapefile is a .shp with its .dbf, .shx and .prj",
        )
    if len(layers) == 1:
        return layers[0]
    kinds = {layer.stem: _shape_type(files[layer.members[".shp"]]) for layer in layers}
    polygons = [layer for layer in layers if kinds[layer.stem] in POLYGONS]
    if len(polygons) == 1:
        return polygons[0]
    shown = _listing([layer.members[".shp"] for layer in polygons or layers])
    if polygons:
        raise FieldError(
            Where(display),
            f"{len(polygons)} Polygon shapefiles {among} ({shown}): "
            "give the one with the field alone",
        )
    described = _listing(
        [
            f"{layer.members['.shp']}: {SHAPE_TYPES.get(kinds[layer.stem] or 0, 'unreadable')}"
            for layer in layers
        ]
    )
    raise FieldError(
        Where(display),
        f"{len(layers)} shapefiles {among} and none of Polygons ({described}): "
        "a field boundary is a Polygon shapefile",
    )


# --- the .shp's layout --------------------------------------------------------------------------


def _records(shp: bytes, name: str, display: str) -> tuple[int, list[int]]:
    """The file's shape type and each record's, the layout checked against the ESRI spec
    before pyshp reads it (so that a damaged file is said to be, with where)."""
    where = Where(display)
    if len(shp) < HEADER_BYTES:
        size = "empty" if not shp else f"{len(shp)} bytes, shorter than its 100-byte header"
        raise FieldError(where, f"{name} is not a shapefile: {size}")
    if struct.unpack_from(">i", shp, 0)[0] != FILE_CODE:
        raise FieldError(where, f"{name} is not a shapefile: it does not begin with file code 9994")
    declared = 2 * int(struct.unpack_from(">i", shp, 24)[0])
    kind = int(struct.unpack_from("<i", shp, 32)[0])
    if kind not in SHAPE_TYPES:
        raise FieldError(where, f"{name}: shape type {kind} is none of the shapefile types")
    if kind == MULTIPATCH:
        raise FieldError(
            where, f"{name} holds MultiPatches (3D surfaces): export the field as Polygons"
        )
    if declared > len(shp):
        raise FieldError(
            where,
            f"{name} is truncated: its header says {declared} bytes, the file has {len(shp)}",
        )
    if declared < HEADER_BYTES:
        raise FieldError(where, f"{name} is damaged: its header says {declared} bytes")
    end = declared  # bytes after the declared length are not records
    kinds: list[int] = []
    pos = HEADER_BYTES
    while pos < end:
        k = len(kinds) + 1
        here = Where(display, feature=f"record {k}")
        if pos + 12 > end:
            raise FieldError(here, f"{name} ends inside the record's header (truncated)")
        length = 2 * int(struct.unpack_from(">i", shp, pos + 4)[0])
        if length < 4 or pos + 8 + length > end:
            raise FieldError(
                here,
                f"the record's {length} bytes run past the end of {name} (truncated or damaged)",
            )
        rtype = int(struct.unpack_from("<i", shp, pos + 8)[0])
        if rtype not in (0, kind):
            shown = SHAPE_TYPES.get(rtype, f"shape type {rtype}")
            raise FieldError(here, f"a {shown} record in a {SHAPE_TYPES[kind]} shapefile")
        if rtype in POLYGONS + POLYLINES:
            if length < _PARTS_HEADER:
                raise FieldError(here, f"the record is {length} bytes, too short for its shape")
            parts, points = struct.unpack_from("<2i", shp, pos + 8 + _PARTS_AT)
            if parts < 0 or points < 0 or _PARTS_HEADER + 4 * parts + 16 * points > length:
                raise FieldError(
                    here,
                    f"{_count(parts, 'part')} and {_count(points, 'point')} do not fit in the "
                    f"record's {length} bytes (a damaged file)",
                )
            if points == 0:
                rtype = 0  # an empty shape, as some writers give a record without geometry
        kinds.append(rtype)
        pos += 8 + length
    return kind, kinds


def _index_check(layer: _Layer, files: dict[str, bytes], count: int, display: str) -> None:
    """A .shx of another shapefile (or a damaged one) means the files were mixed up."""
    if ".shx" not in layer.members:
        return  # the index is not needed: the .shp's record headers say the same
    shx = files[layer.members[".shx"]]
    name = layer.members[".shx"]
    if len(shx) < HEADER_BYTES or struct.unpack_from(">i", shx, 0)[0] != FILE_CODE:
        raise FieldError(Where(display), f"{name} is not a shapefile index")
    length = min(2 * int(struct.unpack_from(">i", shx, 24)[0]), len(shx))
    if length < HEADER_BYTES:
        raise FieldError(Where(display), f"{name} is damaged: its header says {length} bytes")
    indexed = (length - HEADER_BYTES) // 8
    if indexed != count:
        raise FieldError(
            Where(display),
            f"{name} indexes {_count(indexed, 'record')}, {layer.members['.shp']} holds "
            f"{count}: they are not of one shapefile (or one is damaged)",
        )


# --- the attribute table ------------------------------------------------------------------------


def _encoding(layer: _Layer, files: dict[str, bytes], display: str) -> str | None:
    """The Python codec the .cpg names, or None without one (or with QGIS's "System")."""
    if ".cpg" not in layer.members:
        return None
    text = files[layer.members[".cpg"]].decode("latin-1").strip()
    label = text.upper().removeprefix("ANSI ").strip()
    if not label or label == "SYSTEM":
        return None
    if label.isdigit():  # an ESRI code page number: 1252, 65001, 88591 (ISO 8859-1), 437
        label = (
            "utf-8"
            if label == "65001"
            else f"iso8859_{label[4:]}"
            if label.startswith("8859") and len(label) > 4
            else f"cp{label}"
        )
    try:
        return codecs.lookup(label).name
    except (LookupError, ValueError):  # ValueError: a NUL in the name
        raise FieldError(
            Where(display),
            f"{layer.members['.cpg']} names the text encoding {text!r}, which is unknown "
            "(UTF-8, 1252 or ISO-8859-1, say)",
        ) from None


def _dbf_layout(dbf: bytes, name: str, display: str) -> int:
    """The table's record count, its header checked against its length (dBASE III)."""
    if len(dbf) < 32:
        raise FieldError(Where(display), f"{name} is not a dBASE table: {len(dbf)} bytes")
    count, header, length = struct.unpack_from("<4xIHH", dbf, 0)
    if header < 33 or length < 1:
        raise FieldError(Where(display), f"{name} is not a dBASE table: its header is damaged")
    if len(dbf) < header + count * length:
        raise FieldError(
            Where(display),
            f"{name} is truncated: its header says {_count(count, 'record')} of {length} bytes "
            f"after {header} bytes of header, the file has {len(dbf)} bytes",
        )
    return int(count)


def _text(value: object) -> str:
    """An attribute as a name: text stripped, numbers as written, nothing for no value."""
    if isinstance(value, bool) or value is None:
        return ""
    if isinstance(value, float):
        return str(int(value)) if value.is_integer() else str(value)
    if isinstance(value, date):
        return value.isoformat()
    return str(value).strip()


def _open(shp: bytes, dbf: bytes, encoding: str) -> pyshp.Reader:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pyshp warns of what the checks above refuse
        return pyshp.Reader(shp=io.BytesIO(shp), dbf=io.BytesIO(dbf), encoding=encoding)


def _names(
    layer: _Layer, files: dict[str, bytes], count: int, display: str
) -> tuple[pyshp.Reader, list[str | None]]:
    """A reader of the shapefile and each record's name (None for a record deleted from the
    table); the text decoded as the .cpg says, else as UTF-8, Windows-1252 or Latin-1."""
    shp, dbf_name = files[layer.members[".shp"]], layer.members[".dbf"]
    dbf = files[dbf_name]
    rows = _dbf_layout(dbf, dbf_name, display)
    if rows != count:
        raise FieldError(
            Where(display),
            f"{dbf_name} has {_count(rows, 'record')} and {layer.members['.shp']} {count}: "
            "they are not of one shapefile (or one is damaged)",
        )
    declared = _encoding(layer, files, display)
    # Without a .cpg: UTF-8 (QGIS's), else Windows-1252 (ArcGIS's "ANSI"), else Latin-1.
    encodings = [declared] if declared else ["utf-8", "cp1252", "latin-1"]
    for attempt, encoding in enumerate(encodings, start=1):
        try:
            reader = _open(shp, dbf, encoding)
            fields = {f.name.casefold(): f.name for f in reader.fields[1:]}
        except _READ_ERRORS:
            if attempt < len(encodings):
                continue
            raise FieldError(
                Where(display), f"{dbf_name}: the table's header cannot be read (damaged)"
            ) from None
        key = next((fields[a.casefold()] for a in NAME_ATTRIBUTES if a.casefold() in fields), None)
        names: list[str | None] = []
        try:
            for i in range(count):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    record = reader.record(i, fields=[key] if key else [])
                names.append(None if record is None else _text(record[0]) if key else "")
        except _READ_ERRORS:
            if attempt < len(encodings):
                continue
            said = f" ({declared}, as {layer.members['.cpg']} says)" if declared else ""
            problem = (
                f"its {key} attribute in {dbf_name} cannot be read as text{said}"
                if key
                else f"its row in {dbf_name} cannot be read (a damaged file)"
            )
            raise FieldError(Where(display, feature=f"record {len(names) + 1}"), problem) from None
        return reader, names
    raise AssertionError("unreachable: the last encoding returns or raises")


# --- the coordinate system ----------------------------------------------------------------------


def _transformer(layer: _Layer, files: dict[str, bytes], display: str) -> Transformer | None:
    """The conversion the .prj names to WGS84 longitude and latitude; None without a .prj."""
    if ".prj" not in layer.members:
        return None
    name = layer.members[".prj"]
    data = files[name]
    try:
        wkt = data.decode("utf-8-sig").strip()
    except UnicodeDecodeError:
        wkt = data.decode("latin-1").strip()
    if not wkt:
        raise FieldError(Where(display), f"{name} is empty: it should name the coordinate system")
    shown = " ".join(wkt.split())
    shown = repr(shown if len(shown) <= 60 else shown[:60] + "…")
    try:
        crs = CRS.from_wkt(wkt)
    except CRSError:
        raise FieldError(
            Where(display), f"{name} is not a coordinate system pyproj can read: {shown}"
        ) from None
    if not (crs.is_geographic or crs.is_projected):
        raise FieldError(
            Where(display),
            f"{name} names the {crs.type_name} {crs.name!r}, not a place on the earth: "
            "export the field in a geographic or projected coordinate system",
        )
    try:
        return Transformer.from_crs(crs, _WGS84, always_xy=True)
    except ProjError:
        raise FieldError(
            Where(display), f"{name}: no conversion from {crs.name} to WGS84 is known"
        ) from None


def _lon_lat_only(parts: list[list[XY]]) -> XY | None:
    """The first point that is no longitude and latitude, if any."""
    for part in parts:
        for x, y in part:
            if not (-180.0 <= x <= 180.0 and -90.0 <= y <= 90.0):
                return x, y
    return None


def _geo(points: list[XY], to_wgs84: Transformer | None, prj: str, where: Where) -> list[GeoPoint]:
    """Points in the shapefile's coordinates as WGS84 positions."""
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    if to_wgs84 is not None:
        lons, lats = to_wgs84.transform(xs, ys)
        xs, ys = list(lons), list(lats)
    out = []
    for k, (lon, lat) in enumerate(zip(xs, ys, strict=True), start=1):
        if not (math.isfinite(lon) and math.isfinite(lat)):
            x, y = points[k - 1]
            raise FieldError(
                where, f"point {k} (x {x}, y {y}) is outside what {prj} can place on the earth"
            )
        check_lat_lon(lat, lon, where)
        out.append(GeoPoint(lat, lon))
    return out


# --- shapes -------------------------------------------------------------------------------------


def _parts(shape: pyshp.Shape, where: Where) -> list[list[XY]]:
    """A record's parts as lists of (x, y), from pyshp's points and part start indices."""
    points = [(float(p[0]), float(p[1])) for p in shape.points]
    starts = [int(i) for i in shape.parts]
    if not starts or starts[0] != 0 or sorted(set(starts)) != starts or starts[-1] >= len(points):
        raise FieldError(where, "its part indices do not fit its points (a damaged file)")
    return [points[a:b] for a, b in zip(starts, [*starts[1:], len(points)], strict=True)]


def _signed_area(ring: list[XY]) -> float:
    """Twice the shoelace area: negative for a clockwise ring (an outer ring, in ESRI's spec)."""
    ox, oy = ring[0]  # about the first vertex: projected coordinates are millions of metres
    rel = [(x - ox, y - oy) for x, y in ring]
    return sum(
        x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(rel, [*rel[1:], rel[0]], strict=True)
    )


def _outer_and_holes(
    parts: list[list[XY]], where: Where
) -> tuple[list[XY], list[tuple[int, list[XY]]]]:
    """A Polygon record's outer ring and its holes with their part numbers (from 1), closing
    vertices dropped.

    ESRI's rule is the winding: outer rings clockwise, holes counter-clockwise. Writers that
    wind the other way are caught by containment (a hole lies inside an outer ring): then a ring
    inside an odd number of others is a hole, as GDAL decides it.
    """
    rings = []
    for k, part in enumerate(parts, start=1):
        ring = part[:-1] if len(part) > 1 and part[0] == part[-1] else part
        if len(set(ring)) < 3:
            raise FieldError(
                where,
                f"ring {k} of the polygon has {_count(len(set(ring)), 'distinct point')}, "
                "a ring needs 3",
            )
        rings.append(ring)
    if len(rings) == 1:
        return rings[0], []
    areas = [_signed_area(r) for r in rings]
    shapes = [ShapelyPolygon(r) for r in rings]

    def inside(i: int, j: int) -> bool:
        """Whether ring i lies inside ring j."""
        return i != j and abs(areas[j]) > abs(areas[i]) and shapes[j].covers(Point(rings[i][0]))

    outer = [i for i, a in enumerate(areas) if a < 0]
    holes = [i for i, a in enumerate(areas) if a >= 0]
    if not outer or not all(any(inside(h, o) for o in outer) for h in holes):
        depth = [sum(inside(i, j) for j in range(len(rings))) for i in range(len(rings))]
        outer = [i for i, d in enumerate(depth) if d % 2 == 0]
    if len(outer) > 1:
        raise FieldError(
            where,
            f"a multipolygon of {len(outer)} separate areas: a field is one area "
            "(split the record into one per area in your GIS)",
        )
    return rings[outer[0]], [(i + 1, ring) for i, ring in enumerate(rings) if i != outer[0]]


def _ring(points: list[XY], to_wgs84: Transformer | None, prj: str, where: Where) -> Ring:
    """A ring of the shapefile's points in WGS84, each vertex named."""
    geo = _geo(points, to_wgs84, prj, where)
    vertex_where = tuple(
        Where(where.file, feature=f"{where.feature}, vertex {k}") for k in range(1, len(geo) + 1)
    )
    return Ring(tuple(geo), where, vertex_where)


# --- reading ------------------------------------------------------------------------------------


def read_shapefile(files: dict[str, bytes], display: str) -> FieldFile:
    """Read a shapefile's boundaries and guidance lines (syntax checked only).

    Args:
        files: the shapefile's files by name (``parcel.shp``, ``parcel.dbf``, ``parcel.prj``,
            optionally ``parcel.shx`` and ``parcel.cpg``); of several shapefiles, the one of
            Polygons is read.
        display: the file name used in error messages.

    Returns:
        Every Polygon record as a boundary candidate, every PolyLine record as a row, in record
        order, in WGS84; no headlands.

    Raises:
        FieldError: naming the file and the record at fault, or the file that is missing.
    """
    return _read(files, display, "among the files")


def read_shapefile_zip(data: bytes, display: str) -> FieldFile:
    """Read a zipped shapefile (see ``read_shapefile``), as farm portals and QGIS export it:
    its files at the top or in a folder; of several shapefiles, the one of Polygons.

    Raises:
        FieldError: not a zip, a damaged or encrypted one, or as ``read_shapefile``.
    """
    where = Where(display)
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, ValueError, OSError):
        raise FieldError(where, "not a zip archive (or a damaged one)") from None
    files: dict[str, bytes] = {}
    unpacked = 0
    with archive:
        for info in archive.infolist():
            if not info.filename or info.is_dir():
                continue
            if _junk(info.filename) or PurePosixPath(info.filename).suffix.lower() not in MEMBERS:
                files[info.filename] = b""  # listed when no shapefile is found, never unpacked
                continue
            unpacked += info.file_size
            if unpacked > MAX_UNPACKED_BYTES:
                raise FieldError(
                    where,
                    f"its shapefiles unpack to more than {MAX_UNPACKED_BYTES // 1_000_000} MB, "
                    "more than a field's may be",
                )
            try:
                files[info.filename] = archive.read(info)  # at most file_size bytes
            except RuntimeError:
                raise FieldError(
                    where, f"{info.filename} is encrypted: zip the shapefile without a password"
                ) from None
            except NotImplementedError:
                raise FieldError(
                    where,
                    f"{info.filename} is packed with a method that cannot be unpacked here: "
                    "zip it again with the usual method (Deflate)",
                ) from None
            except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError):
                raise FieldError(where, f"{info.filename} is damaged in the zip") from None
    return _read(files, display, "in the zip")


def _read(files: dict[str, bytes], display: str, among: str) -> FieldFile:
    layer = _pick_layer(files, display, among)
    shp_name = layer.members[".shp"]
    if ".dbf" not in layer.members:
        raise FieldError(
            Where(display),
            f"{layer.member('.dbf')} is missing: a shapefile is its .shp with the .dbf (the "
            "attribute table) and the .prj (the coordinate system); give them together, or "
            "zipped",
        )
    kind, kinds = _records(files[shp_name], shp_name, display)
    _index_check(layer, files, len(kinds), display)
    reader, names = _names(layer, files, len(kinds), display)
    prj = layer.member(".prj")
    to_wgs84 = _transformer(layer, files, display)
    shapes: list[tuple[Where, str, list[list[XY]]]] = []
    for i, (rtype, name) in enumerate(zip(kinds, names, strict=True)):
        if name is None or rtype == 0 or kind not in POLYGONS + POLYLINES:
            continue  # deleted from the table, no geometry, or Points: nothing of the field
        shown = " ".join(name.split())
        where = Where(display, feature=f"record {i + 1}" + (f" ({shown})" if shown else ""))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                shape = reader.shape(i)
        except _READ_ERRORS:
            raise FieldError(where, f"its shape in {shp_name} cannot be read (damaged)") from None
        shapes.append((where, name, _parts(shape, where)))
    if to_wgs84 is None:
        off = next((p for _, _, parts in shapes if (p := _lon_lat_only(parts))), None)
        if off is not None:
            raise FieldError(
                Where(display),
                f"no .prj: cannot tell the coordinate system; add the .prj file ({prj}): "
                f"x {off[0]:.2f}, y {off[1]:.2f} is no longitude and latitude",
            )
    boundaries: list[Boundary] = []
    rows: list[Row] = []
    for where, name, parts in shapes:
        if kind in POLYGONS:
            outer, holes = _outer_and_holes(parts, where)
            ring = _ring(outer, to_wgs84, prj, where)
            zones = tuple(
                _ring(hole, to_wgs84, prj, Where(display, feature=f"{where.feature}, ring {k}"))
                for k, hole in holes
            )
            boundaries.append(Boundary(name, ring, holes=zones))
            continue
        if len(parts) > 1:
            raise FieldError(
                where,
                f"a PolyLine of {len(parts)} parts: a guidance line is one line "
                "(split the record into one per line in your GIS)",
            )
        if len(parts[0]) < 2:
            raise FieldError(where, "a guidance line of 1 point: it needs a begin and an end")
        points = _geo(parts[0], to_wgs84, prj, where)
        rows.append(Row(points[0], points[-1], where, via=tuple(points[1:-1])))
    layer_name = PurePosixPath(layer.stem).name
    return FieldFile(display, layer_name, tuple(boundaries), (), tuple(rows), SUPPLIES)
