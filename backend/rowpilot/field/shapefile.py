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

The files are read and checked in ``field/shapefile_binary.py``; this module maps their
records, in the ``.prj``'s coordinates, to boundaries and guidance lines.
"""

from __future__ import annotations

import io
import math
import warnings
import zipfile
import zlib
from pathlib import PurePosixPath

import shapefile as pyshp
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError, ProjError
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from rowpilot.field.choice import Boundary, FieldFile, Supplies
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import Ring, Row
from rowpilot.field.shapefile_binary import (
    FILE_CODE,
    HEADER_BYTES,
    MEMBERS,
    MULTIPATCH,
    NAME_ATTRIBUTES,
    POLYGONS,
    POLYLINES,
    READ_ERRORS,
    SHAPE_TYPES,
    Layer,
    check_index,
    counted,
    is_junk,
    pick_layer,
    record_names,
    record_types,
)
from rowpilot.field.validate import check_lat_lon
from rowpilot.geometry import GeoPoint

#: The most a zip's shapefiles may unpack to (a farm's export is kilobytes; a zip bomb is not).
MAX_UNPACKED_BYTES = 100_000_000
SUPPLIES = Supplies(
    boundary="a Polygon record",
    headland="a shapefile has no roles to mark them",
    row="a PolyLine record, which a Polygon shapefile cannot hold",
)
_WGS84 = CRS.from_epsg(4326)

XY = tuple[float, float]


# --- the coordinate system ----------------------------------------------------------------------


def _transformer(layer: Layer, files: dict[str, bytes], display: str) -> Transformer | None:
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
                f"ring {k} of the polygon has {counted(len(set(ring)), 'distinct point')}, "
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
            if is_junk(info.filename) or PurePosixPath(info.filename).suffix.lower() not in MEMBERS:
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
    layer = pick_layer(files, display, among)
    shp_name = layer.members[".shp"]
    if ".dbf" not in layer.members:
        raise FieldError(
            Where(display),
            f"{layer.member('.dbf')} is missing: a shapefile is its .shp with the .dbf (the "
            "attribute table) and the .prj (the coordinate system); give them together, or "
            "zipped",
        )
    kind, kinds = record_types(files[shp_name], shp_name, display)
    check_index(layer, files, len(kinds), display)
    reader, names = record_names(layer, files, len(kinds), display)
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
        except READ_ERRORS:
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


__all__ = [
    "FILE_CODE",
    "HEADER_BYTES",
    "MAX_UNPACKED_BYTES",
    "MEMBERS",
    "MULTIPATCH",
    "NAME_ATTRIBUTES",
    "POLYGONS",
    "POLYLINES",
    "SHAPE_TYPES",
    "SUPPLIES",
    "XY",
    "read_shapefile",
    "read_shapefile_zip",
]
