"""KML 2.2 field files: Placemarks with a Polygon for the main field and each headland and a
LineString for each surveyed row (two positions; more for a curved row, an AB curve), anywhere
under Documents and Folders.

A Placemark's role (field, headland, row or obstacle) is
``<ExtendedData><Data name="role"><value>obstacle</value>`` (or a ``SimpleData`` of that name);
without one, its ``<name>`` decides ("field"/"main field", "headland ...", "row ...",
"obstacle ..."/"no-go zone ..."). A placemark with some other role is ignored. Without any, as
Google Earth writes them: a Polygon is a field boundary (named by its ``<name>``), a LineString
a guidance line (a row A→B); Points are ignored. Several boundaries make a farm register, from
which one is picked (``FieldFile.pick``). No-go zones are the inner rings (``innerBoundaryIs``)
of the picked boundary and of the headlands, and every Polygon of a placemark with role
obstacle. Settings (``row_spacing_m``, ``working_width_m``, ``speed_mps``, ``first_turn``) are
ExtendedData on the field placemark. Parsing uses defusedxml, so entity bombs and external
entities are refused.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from typing import Any

from rowpilot.field.choice import Boundary, FieldFile, Supplies, zone_with_holes_refused
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import SETTING_KEYS, FieldDefinition, Ring, Row
from rowpilot.field.validate import check_lat_lon
from rowpilot.field.xmlread import NUMBER, read_xml, settings_from_text
from rowpilot.geometry import GeoPoint

KML_NS = "http://www.opengis.net/kml/2.2"
#: Namespaces read as KML: the OGC 2.2 one, none, and the ones older Google Earth wrote.
KML_NAMESPACES = (
    KML_NS,
    "",
    "http://earth.google.com/kml/2.2",
    "http://earth.google.com/kml/2.1",
    "http://earth.google.com/kml/2.0",
)
ROLES = ("field", "headland", "row", "obstacle")
SUPPLIES = Supplies(
    boundary="a Polygon placemark with role field, or without a role",
    headland="Polygon placemarks with role headland",
    row="a LineString placemark (an AB line or curve), with role row or without a role",
)

_FIELD_NAME = re.compile(r"(?:main\s*)?field(?:\s*area)?")
_HEADLAND_NAME = re.compile(r"headland(?![a-z])")
_ROW_NAME = re.compile(r"row(?![a-z])")
_OBSTACLE_NAME = re.compile(r"(?:obstacle|no[- ]?go(?:\s*(?:zone|area))?)(?![a-z])")


def _local(tag: Any) -> str | None:
    """The KML local name of a tag, or None for comments and foreign namespaces."""
    if not isinstance(tag, str):
        return None
    if tag.startswith("{"):
        ns, _, name = tag[1:].partition("}")
        return name if ns in KML_NAMESPACES else None
    return tag


def _children(el: ET.Element, name: str) -> list[ET.Element]:
    return [c for c in el if _local(c.tag) == name]


def _child(el: ET.Element, name: str) -> ET.Element | None:
    found = _children(el, name)
    return found[0] if found else None


def _descendants(el: ET.Element, name: str) -> list[ET.Element]:
    return [d for d in el.iter() if d is not el and _local(d.tag) == name]


def _text(el: ET.Element | None) -> str:
    return "" if el is None else "".join(el.itertext()).strip()


def _extended_data(placemark: ET.Element) -> dict[str, str]:
    """``Data``/``value`` and ``SchemaData``/``SimpleData`` pairs of a Placemark."""
    values: dict[str, str] = {}
    for ext in _children(placemark, "ExtendedData"):
        for data in _children(ext, "Data"):
            key = data.get("name")
            if key:
                values[key] = _text(_child(data, "value"))
        for schema_data in _children(ext, "SchemaData"):
            for simple in _children(schema_data, "SimpleData"):
                key = simple.get("name")
                if key:
                    values[key] = _text(simple)
    return values


def _role_of(text: str) -> str | None:
    """The role a role value or a Placemark name stands for, if any."""
    words = " ".join(text.lower().split())
    if _FIELD_NAME.fullmatch(words):
        return "field"
    if _HEADLAND_NAME.match(words):
        return "headland"
    if _ROW_NAME.match(words):
        return "row"
    if _OBSTACLE_NAME.match(words):
        return "obstacle"
    return None


def _coordinates(el: ET.Element | None, where: Where) -> list[GeoPoint]:
    """The ``lon,lat[,alt]`` tuples of a ``<coordinates>`` element."""
    text = re.sub(r"\s*,\s*", ",", _text(el))
    if not text:
        raise FieldError(where, "has no coordinates")
    points = []
    for k, group in enumerate(text.split(), start=1):
        parts = group.split(",")
        if len(parts) not in (2, 3):
            raise FieldError(where, f"coordinate {k} {group!r} is not lon,lat[,alt]")
        for label, part in zip(("longitude", "latitude", "altitude"), parts, strict=False):
            if not NUMBER.fullmatch(part):
                raise FieldError(where, f"coordinate {k}: {label} {part!r} is not a number")
        lon, lat = float(parts[0]), float(parts[1])
        check_lat_lon(lat, lon, where)
        points.append(GeoPoint(lat, lon))
    return points


def _single(placemark: ET.Element, geometry: str, role: str, where: Where) -> ET.Element:
    found = _descendants(placemark, geometry)
    if not found:
        raise FieldError(where, f"role {role} needs a {geometry} geometry, none found")
    if len(found) > 1:
        raise FieldError(where, f"role {role} needs one {geometry}, found {len(found)}")
    return found[0]


def _linear_ring(boundary: ET.Element | None, where: Where, what: str) -> Ring:
    """The ring of an ``outerBoundaryIs`` or ``innerBoundaryIs``, vertices named."""
    ring = _child(boundary, "LinearRing") if boundary is not None else None
    coords = _child(ring, "coordinates") if ring is not None else None
    if coords is None:
        raise FieldError(where, f"Polygon has no {what}/LinearRing/coordinates")
    points = _coordinates(coords, where)
    if len(points) > 1 and points[0] == points[-1]:
        points.pop()
    vertex_where = tuple(
        Where(where.file, feature=f"{where.feature}, vertex {k}") for k in range(1, len(points) + 1)
    )
    return Ring(tuple(points), where, vertex_where)


def _ring(polygon: ET.Element, where: Where) -> tuple[Ring, tuple[Ring, ...]]:
    """A Polygon's outer ring and its inner rings (``innerBoundaryIs``, each named
    ``inner ring k``)."""
    outer = _linear_ring(_child(polygon, "outerBoundaryIs"), where, "outerBoundaryIs")
    holes = tuple(
        _linear_ring(
            inner,
            Where(where.file, feature=f"{where.feature}, inner ring {j}"),
            "innerBoundaryIs",
        )
        for j, inner in enumerate(_children(polygon, "innerBoundaryIs"), start=1)
    )
    return outer, holes


def _obstacles(placemark: ET.Element, where: Where) -> list[Ring]:
    """The no-go zones of a placemark with role obstacle: each of its Polygons (a
    MultiGeometry may hold several)."""
    polygons = _descendants(placemark, "Polygon")
    if not polygons:
        raise FieldError(where, "role obstacle needs a Polygon geometry, none found")
    zones = []
    for k, polygon in enumerate(polygons, start=1):
        at = (
            where
            if len(polygons) == 1
            else Where(where.file, feature=f"{where.feature}, polygon {k}")
        )
        ring, holes = _ring(polygon, at)
        if holes:
            raise FieldError(at, zone_with_holes_refused(len(holes)))
        zones.append(ring)
    return zones


def _row(line: ET.Element, where: Where, *, guidance: bool) -> Row:
    coords = _child(line, "coordinates")
    if coords is None:
        raise FieldError(where, "LineString has no coordinates")
    points = _coordinates(coords, where)
    if len(points) < 2:
        what = "a guidance line" if guidance else "a row"
        raise FieldError(
            where,
            f"{what} is its begin and end position (and, for a curve, the positions between), "
            f"found {len(points)} position",
        )
    return Row(points[0], points[-1], where, tuple(points[1:-1]))


def read_kml(data: bytes, display: str) -> FieldFile:
    """Read a KML file's boundaries, headlands and rows (syntax checked only).

    Args:
        data: the file's bytes (the XML declaration names the encoding).
        display: the file name used in error messages.

    Returns:
        Every boundary candidate (role field, or a Polygon placemark without a role), the
        headlands and the rows (role row, or a LineString placemark without a role), in
        document order.

    Raises:
        FieldError: naming the file and the line (malformed XML) or the placemark at fault.
    """
    root = read_xml(data, display)
    if _local(root.tag) != "kml":
        raise FieldError(Where(display), f"not a KML document (root element is <{root.tag}>)")
    boundaries: list[Boundary] = []
    headlands: list[Ring] = []
    rows: list[Row] = []
    obstacles: list[Ring] = []
    tagged_field = False
    for i, placemark in enumerate(_descendants(root, "Placemark"), start=1):
        values = _extended_data(placemark)
        label = _text(_child(placemark, "name"))
        if values.get("role"):
            role = _role_of(values["role"])
            if role is None:
                continue  # a role of some other software's (a ditch, a gate)
        else:
            role = _role_of(label)
        shown = " ".join(label.split()) or role  # one line, whatever the file holds
        where = Where(display, feature=f"placemark {i}" + (f" ({shown})" if shown else ""))
        if role is None:
            polygons = _descendants(placemark, "Polygon")
            lines = _descendants(placemark, "LineString")
            if len(polygons) + len(lines) > 1:
                raise FieldError(
                    where,
                    f"{len(polygons)} Polygons and {len(lines)} LineStrings in one placemark: "
                    "a placemark without a role is one Polygon (a field boundary) or one "
                    "LineString (a guidance line)",
                )
            if polygons:
                ring, holes = _ring(polygons[0], where)
                settings = settings_from_text(values, where)
                boundaries.append(Boundary(label, ring, settings, holes))
            elif lines:
                rows.append(_row(lines[0], where, guidance=True))
            continue  # a Point or an empty placemark: a marker, nothing of the field
        if role == "row":
            rows.append(_row(_single(placemark, "LineString", "row", where), where, guidance=False))
            continue
        if role == "obstacle":
            obstacles.extend(_obstacles(placemark, where))
            continue
        ring, holes = _ring(_single(placemark, "Polygon", role, where), where)
        if role == "headland":
            headlands.append(ring)
            obstacles.extend(holes)
            continue
        if tagged_field:
            raise FieldError(where, "a second placemark with role field")
        tagged_field = True
        name = label if label and _role_of(label) != "field" else ""
        boundaries.append(Boundary(name, ring, settings_from_text(values, where), holes))
    document = next(iter(_descendants(root, "Document")), None)
    doc_name = _text(_child(document, "name")) if document is not None else ""
    return FieldFile(
        display,
        doc_name,
        tuple(boundaries),
        tuple(headlands),
        tuple(rows),
        SUPPLIES,
        obstacles=tuple(obstacles),
    )


def parse_kml(data: bytes, display: str, feature: int | str | None = None) -> FieldDefinition:
    """Parse a KML field file (syntax checked; geometry is checked by build_field).

    Args:
        data: the file's bytes (the XML declaration names the encoding).
        display: the file name used in error messages.
        feature: which boundary, when the file holds several (``FieldFile.pick``).

    Returns:
        The field definition: main field, headlands and rows in document order.

    Raises:
        FieldError: naming the file and the line (malformed XML) or the placemark at fault, or
            everything the field lacks.
    """
    return read_kml(data, display).definition(feature)


def _coordinate_text(points: list[GeoPoint]) -> str:
    return " ".join(f"{p.lon:.10f},{p.lat:.10f}" for p in points)


def _placemark(
    parent: ET.Element, name: str, role: str, extra: dict[str, str] | None = None
) -> ET.Element:
    placemark = ET.SubElement(parent, "Placemark")
    ET.SubElement(placemark, "name").text = name
    ext = ET.SubElement(placemark, "ExtendedData")
    for key, value in {"role": role, **(extra or {})}.items():
        data = ET.SubElement(ext, "Data", name=key)
        ET.SubElement(data, "value").text = value
    return placemark


def _polygon(placemark: ET.Element, ring: Ring) -> None:
    polygon = ET.SubElement(placemark, "Polygon")
    ET.SubElement(polygon, "tessellate").text = "1"
    linear_ring = ET.SubElement(ET.SubElement(polygon, "outerBoundaryIs"), "LinearRing")
    points = list(ring.points)
    ET.SubElement(linear_ring, "coordinates").text = _coordinate_text([*points, points[0]])


def to_kml(defn: FieldDefinition) -> str:
    """Serialise a field definition as a KML 2.2 document.

    Args:
        defn: the field to write.

    Returns:
        The document text: one Placemark per main field, headland, row and no-go zone (role
        obstacle), each with its role in ExtendedData, the settings on the field placemark,
        rings explicitly closed.
    """
    root = ET.Element("kml", xmlns=KML_NS)
    document = ET.SubElement(root, "Document")
    ET.SubElement(document, "name").text = defn.name
    s = defn.settings
    settings = {key: getattr(s, key) for key in SETTING_KEYS if getattr(s, key) is not None}
    extra = {k: v if isinstance(v, str) else repr(float(v)) for k, v in settings.items()}
    _polygon(_placemark(document, defn.name, "field", extra), defn.boundary)
    for k, ring in enumerate(defn.headlands, start=1):
        _polygon(_placemark(document, f"headland {k}", "headland"), ring)
    for k, row in enumerate(defn.rows, start=1):
        line = ET.SubElement(_placemark(document, f"row {k}", "row"), "LineString")
        ET.SubElement(line, "tessellate").text = "1"
        ET.SubElement(line, "coordinates").text = _coordinate_text(list(row.points))
    for k, ring in enumerate(defn.no_go, start=1):
        _polygon(_placemark(document, f"no-go zone {k}", "obstacle"), ring)
    ET.indent(root, space=" ")
    body = ET.tostring(root, encoding="unicode")
    return f'<?xml version="1.0" encoding="UTF-8"?>\n{body}\n'
