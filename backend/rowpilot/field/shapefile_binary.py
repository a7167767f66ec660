"""The files of one ESRI shapefile, read as the specifications lay them out: which layer of
several is the field's, the ``.shp``'s records checked against the ESRI Shapefile Technical
Description (1998) before pyshp reads them, the ``.shx`` index, and the ``.dbf`` attribute table
(dBASE III) with its ``.cpg`` text encoding, from which each record's name comes.

A damaged, truncated or mixed-up file raises ``FieldError`` saying which file and record.
``field/shapefile.py`` turns the records into boundaries and guidance lines.
"""

from __future__ import annotations

import codecs
import io
import struct
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import date
from pathlib import PurePosixPath

import shapefile as pyshp

from rowpilot.field.errors import FieldError, Where

#: The files of one shapefile that are read, by extension (others, .sbn or .qmd, are ignored).
MEMBERS = (".shp", ".shx", ".dbf", ".prj", ".cpg")
#: Attributes that name a parcel, first found first (compared case-insensitively): English,
#: and the German portals' Feldname, Schlag(name) and Feldblock identifier (FLIK).
NAME_ATTRIBUTES = ("NAME", "FIELD_NAME", "FELDNAME", "SCHLAG", "SCHLAGNAME", "FLIK", "PARCEL")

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
#: What pyshp raises on a table or record it cannot read.
READ_ERRORS = (pyshp.ShapefileException, struct.error, ValueError, IndexError, KeyError)


@dataclass(frozen=True, slots=True)
class Layer:
    """The files of one shapefile: its path without extension and its members by extension."""

    stem: str
    members: dict[str, str]

    def member(self, ext: str) -> str:
        """The member's name, or the name it would have (for a message saying it is missing)."""
        return self.members.get(ext, self.stem + ext)


def counted(n: int, noun: str) -> str:
    """``1 part``, ``3 parts``."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _listing(names: Sequence[str], most: int = 5) -> str:
    shown = ", ".join(names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


def is_junk(name: str) -> bool:
    """A macOS resource fork or Finder folder, as zips made on a Mac carry."""
    path = PurePosixPath(name)
    return path.parts[:1] == ("__MACOSX",) or path.name.startswith("._")


def _layers(names: Sequence[str]) -> list[Layer]:
    """The shapefiles among file names, grouped by stem (extensions in any case)."""
    groups: dict[str, Layer] = {}
    for name in names:
        ext = PurePosixPath(name).suffix.lower()
        if ext not in MEMBERS or is_junk(name):
            continue
        stem = name[: -len(ext)]
        layer = groups.setdefault(stem.casefold(), Layer(stem, {}))
        layer.members.setdefault(ext, name)
    return [layer for layer in groups.values() if ".shp" in layer.members]


def _shape_type(shp: bytes) -> int | None:
    """The shape type in a .shp header, or None when it has none."""
    if len(shp) < HEADER_BYTES or struct.unpack_from(">i", shp, 0)[0] != FILE_CODE:
        return None
    return int(struct.unpack_from("<i", shp, 32)[0])


def pick_layer(files: dict[str, bytes], display: str, among: str) -> Layer:
    """The one shapefile in ``files``, or the one of polygons of several."""
    names = [n for n in files if not is_junk(n)]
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


def record_types(shp: bytes, name: str, display: str) -> tuple[int, list[int]]:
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
                    f"{counted(parts, 'part')} and {counted(points, 'point')} do not fit in the "
                    f"record's {length} bytes (a damaged file)",
                )
            if points == 0:
                rtype = 0  # an empty shape, as some writers give a record without geometry
        kinds.append(rtype)
        pos += 8 + length
    return kind, kinds


def check_index(layer: Layer, files: dict[str, bytes], count: int, display: str) -> None:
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
            f"{name} indexes {counted(indexed, 'record')}, {layer.members['.shp']} holds "
            f"{count}: they are not of one shapefile (or one is damaged)",
        )


# --- the attribute table ------------------------------------------------------------------------


def _encoding(layer: Layer, files: dict[str, bytes], display: str) -> str | None:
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
            f"{name} is truncated: its header says {counted(count, 'record')} of {length} bytes "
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


def record_names(
    layer: Layer, files: dict[str, bytes], count: int, display: str
) -> tuple[pyshp.Reader, list[str | None]]:
    """A reader of the shapefile and each record's name (None for a record deleted from the
    table); the text decoded as the .cpg says, else as UTF-8, Windows-1252 or Latin-1."""
    shp, dbf_name = files[layer.members[".shp"]], layer.members[".dbf"]
    dbf = files[dbf_name]
    rows = _dbf_layout(dbf, dbf_name, display)
    if rows != count:
        raise FieldError(
            Where(display),
            f"{dbf_name} has {counted(rows, 'record')} and {layer.members['.shp']} {count}: "
            "they are not of one shapefile (or one is damaged)",
        )
    declared = _encoding(layer, files, display)
    # Without a .cpg: UTF-8 (QGIS's), else Windows-1252 (ArcGIS's "ANSI"), else Latin-1.
    encodings = [declared] if declared else ["utf-8", "cp1252", "latin-1"]
    for attempt, encoding in enumerate(encodings, start=1):
        try:
            reader = _open(shp, dbf, encoding)
            fields = {f.name.casefold(): f.name for f in reader.fields[1:]}
        except READ_ERRORS:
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
        except READ_ERRORS:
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
