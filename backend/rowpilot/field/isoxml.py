"""ISO 11783-10 (ISOXML) task data: partfield boundaries, headlands and guidance lines.

``TASKDATA.XML`` holds partfields (PFD). Of a partfield, rowpilot reads the Mainfield polygon
(PLN A=9, or the PartfieldBoundary PLN A=1 when there is no mainfield), the Headland polygons
(PLN A=10), each an exterior line string (LSG A=1) of points (PNT, C north and D east in decimal
degrees), the no-go zones (PLN A=6 obstacle, A=3 water surface, A=4 building, in document
order), and rows: AB guidance patterns (v4: GGP > GPN C=1 > LSG A=5; v3: LSG A=5 directly
under the PFD), from the GuidanceReferenceA/B points PNT A=6/A=7 or else the first and last
point, AB curves (GPN C=3, or a v3 guidance line that is not straight) through all their points
from A to B, and tram lines (LSG A=3) of the partfield. A+ lines, pivots and spirals (GPN C=2,
4, 5) are refused by name, all in one message. The working width is the guidance line's width
(LSG C, millimetres). The settings ISOXML has no place for ride in a ``rowpilot settings:``
comment in the partfield. Of several partfields the first with a main field polygon is read.
Parsing uses defusedxml.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

from shapely.geometry import Polygon

from rowpilot import __version__
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import SETTING_KEYS, FieldDefinition, Ring, Row
from rowpilot.field.validate import check_lat_lon
from rowpilot.field.xmlread import NUMBER, read_xml, settings_from_text
from rowpilot.geometry import FieldFrame, GeoPoint

ROOT = "ISO11783_TaskData"
#: PolygonType (PLN A) values read.
PLN_BOUNDARY, PLN_MAINFIELD, PLN_HEADLAND = 1, 9, 10
#: PolygonType (PLN A) values of areas the robot must not enter: the field's no-go zones.
PLN_NO_GO = {3: "water surface", 4: "building", 6: "obstacle"}
#: The PolygonType a no-go zone is written as.
PLN_OBSTACLE = 6
#: LineStringType (LSG A) values read.
LSG_EXTERIOR, LSG_INTERIOR, LSG_TRAMLINE, LSG_GUIDANCE = 1, 2, 3, 5
#: PointType (PNT A) values of a guidance line's ends and of an AB curve's points between.
PNT_OTHER, PNT_GUIDANCE_A, PNT_GUIDANCE_B, PNT_GUIDANCE_POINT = 2, 6, 7, 9
#: GuidancePatternType (GPN C) values: AB line, and the ones that are no straight row.
GPN_AB, GPN_A_PLUS, GPN_CURVE, GPN_PIVOT, GPN_SPIRAL = 1, 2, 3, 4, 5
_AS_AB = "give it as an AB line (two points)"
_GPN_REFUSED = {
    GPN_A_PLUS: f"an A+ guidance line (a point and a heading) is not supported yet: {_AS_AB}",
    GPN_PIVOT: f"a pivot guidance pattern (circles) is not supported yet: {_AS_AB}",
    GPN_SPIRAL: f"a spiral guidance pattern is not supported yet: {_AS_AB}",
}
#: How far (m) the inner points of a v3 guidance line may lie off the line from its A to its B
#: point for it to count as straight (the rows' 0.1 m tolerance); else it is an AB curve.
STRAIGHT_TOL_M = 0.1
#: Longest designator (PFD C, PLN B, GPN B) the standard allows.
MAX_DESIGNATOR = 32
SETTINGS_COMMENT = "rowpilot settings:"

_INTEGER = re.compile(r"[+-]?\d+")
_POLYGON_KINDS = {PLN_BOUNDARY: "boundary", PLN_MAINFIELD: "mainfield", PLN_HEADLAND: "headland"}


def _children(el: ET.Element, tag: str) -> list[ET.Element]:
    return [c for c in el if c.tag == tag]


def _integer(el: ET.Element, attr: str, where: Where) -> int | None:
    value = el.get(attr)
    if value is None or not value.strip():
        return None
    if not _INTEGER.fullmatch(value.strip()):
        raise FieldError(where, f"{el.tag} {attr}={value!r} is not an integer")
    return int(value)


def _point(pnt: ET.Element, where: Where) -> GeoPoint:
    coords = []
    for attr, label in (("C", "north"), ("D", "east")):
        value = pnt.get(attr)
        if value is None:
            raise FieldError(where, f"PNT has no {attr} ({label}) attribute")
        if not NUMBER.fullmatch(value.strip()):
            raise FieldError(where, f"PNT {attr} ({label}) {value!r} is not a number")
        coords.append(float(value))
    lat, lon = coords
    check_lat_lon(lat, lon, where)
    return GeoPoint(lat, lon)


def _ring(pln: ET.Element, where: Where, holes: list[Ring] | None = None) -> Ring:
    """The exterior ring of a PLN; its interior rings (LSG A=2) go to ``holes`` as no-go zones
    (refused when there is no such list: a hole in a headland or in a no-go zone)."""
    exteriors = []
    for j, lsg in enumerate(_children(pln, "LSG"), start=1):
        lwhere = Where(where.file, feature=f"{where.feature} LSG {j}")
        kind = _integer(lsg, "A", lwhere)
        if kind == LSG_INTERIOR:
            if holes is None:
                raise FieldError(
                    where, "polygon holes are supported in the field boundary only (LSG A=2)"
                )
            holes.append(_points_ring(lsg, Where(where.file, feature=f"{lwhere.feature} (hole)")))
        if kind == LSG_EXTERIOR:
            exteriors.append(lsg)
    if not exteriors:
        raise FieldError(where, "polygon has no exterior line string (LSG A=1)")
    if len(exteriors) > 1:
        raise FieldError(where, f"polygon has {len(exteriors)} exterior line strings, expected 1")
    return _points_ring(exteriors[0], where)


def _points_ring(lsg: ET.Element, where: Where) -> Ring:
    """The ring of an LSG's points (the closing point dropped)."""
    points: list[GeoPoint] = []
    vertex_where: list[Where] = []
    for k, pnt in enumerate(_children(lsg, "PNT"), start=1):
        wk = Where(where.file, feature=f"{where.feature} PNT {k}")
        points.append(_point(pnt, wk))
        vertex_where.append(wk)
    if not points:
        raise FieldError(where, "polygon ring has no points (PNT)")
    if len(points) > 1 and points[0] == points[-1]:
        points.pop()
        vertex_where.pop()
    return Ring(tuple(points), where, tuple(vertex_where))


def _row(lsg: ET.Element, where: Where, *, ab: bool) -> Row:
    """A row from a guidance or tram line: its A and B points, or its first and last point."""
    pnts = list(enumerate(_children(lsg, "PNT"), start=1))
    typed: dict[int, tuple[int, ET.Element]] = {}
    for k, pnt in pnts:
        kind = _integer(pnt, "A", Where(where.file, feature=f"{where.feature} PNT {k}"))
        if kind in (PNT_GUIDANCE_A, PNT_GUIDANCE_B) and kind not in typed:
            typed[kind] = (k, pnt)
    if len(typed) == 2:
        ends = [typed[PNT_GUIDANCE_A], typed[PNT_GUIDANCE_B]]
    elif ab and len(pnts) != 2:
        raise FieldError(where, f"an AB row is its A and B point, found {len(pnts)} points")
    elif len(pnts) < 2:
        raise FieldError(where, f"a row needs a begin and an end point, found {len(pnts)}")
    else:
        ends = [pnts[0], pnts[-1]]
    start, end = (
        _point(pnt, Where(where.file, feature=f"{where.feature} PNT {k}")) for k, pnt in ends
    )
    return Row(start, end, where)


def _curve(lsg: ET.Element, where: Where) -> Row:
    """An AB curve: all the line string's points in order, from its A point (PNT A=6) to its B
    point (A=7) when it has them."""
    pnts = list(enumerate(_children(lsg, "PNT"), start=1))
    if len(pnts) < 2:
        raise FieldError(where, f"an AB curve needs at least two points, found {len(pnts)}")
    points, kinds = [], []
    for k, pnt in pnts:
        at = Where(where.file, feature=f"{where.feature} PNT {k}")
        points.append(_point(pnt, at))
        kinds.append(_integer(pnt, "A", at))
    a, b = PNT_GUIDANCE_A, PNT_GUIDANCE_B
    if a in kinds and b in kinds and kinds.index(a) > kinds.index(b):
        points.reverse()  # written B first: the row still runs A to B
    return Row(points[0], points[-1], where, tuple(points[1:-1]))


def _off_line_m(lsg: ET.Element, row: Row, where: Where) -> float:
    """How far (m) the line string's points lie off the straight row from its A to its B."""
    points = [
        _point(pnt, Where(where.file, feature=f"{where.feature} PNT {k}"))
        for k, pnt in enumerate(_children(lsg, "PNT"), start=1)
    ]
    frame = FieldFrame.around([row.start, row.end, *points])
    ends_x, ends_y = frame.to_local([row.start.lat, row.end.lat], [row.start.lon, row.end.lon])
    (ax, bx), (ay, by) = ends_x.tolist(), ends_y.tolist()
    lx, ly = frame.to_local([p.lat for p in points], [p.lon for p in points])
    xs, ys = lx.tolist(), ly.tolist()
    length = math.hypot(bx - ax, by - ay)
    if length == 0.0:
        return 0.0  # a zero-length row is refused by the field checks, by name
    return max(
        abs((bx - ax) * (y - ay) - (by - ay) * (x - ax)) / length
        for x, y in zip(xs, ys, strict=True)
    )


def _label(el: ET.Element, ident: str, designator: str = "C") -> str:
    """An element as a farmer knows it: its id and, if it has one, its name."""
    name = (el.get(designator) or "").strip()
    return f"{ident} ({name})" if name else ident


def _width_m(lsg: ET.Element, where: Where) -> float | None:
    """The guidance line's width (LSG C, mm) in metres."""
    mm = _integer(lsg, "C", where)
    if mm is None:
        return None
    if mm <= 0:
        raise FieldError(where, f"line string width C={mm} mm must be positive")
    return mm / 1000.0


def _comment_settings(pfd: ET.Element) -> dict[str, str]:
    """Settings text from a ``rowpilot settings: key=value ...`` comment in the partfield."""
    values: dict[str, str] = {}
    for child in pfd:
        text = (child.text or "").strip() if child.tag is ET.Comment else ""
        if text.startswith(SETTINGS_COMMENT):
            for key, value in re.findall(r"(\w+)=(\S+)", text[len(SETTINGS_COMMENT) :]):
                if key in SETTING_KEYS:
                    values[key] = value
    return values


def _has_polygon(pfd: ET.Element, kind: int) -> bool:
    """Whether a partfield has a PLN of a type (unreadable types count as none)."""
    return any(
        _INTEGER.fullmatch(value := (pln.get("A") or "").strip()) and int(value) == kind
        for pln in _children(pfd, "PLN")
    )


def _choose_partfield(root: ET.Element, display: str) -> tuple[ET.Element, int]:
    """The first partfield with a mainfield polygon, else the first with a boundary polygon."""
    pfds = _children(root, "PFD")
    for kind in (PLN_MAINFIELD, PLN_BOUNDARY):
        for pfd in pfds:
            if _has_polygon(pfd, kind):
                return pfd, kind
    if not pfds and _children(root, "XFR"):
        raise FieldError(
            Where(display),
            "partfields are in external files (XFR), which are not supported: "
            "export the task data without external files",
        )
    if not pfds:
        raise FieldError(Where(display), "no partfield (PFD) in the task data")
    raise FieldError(
        Where(display),
        "no partfield has a main field polygon (PLN A=9 Mainfield or A=1 PartfieldBoundary)",
    )


def parse_isoxml(data: bytes, display: str) -> FieldDefinition:
    """Parse an ISO 11783-10 ``TASKDATA.XML`` (syntax checked; geometry by build_field).

    Args:
        data: the file's bytes.
        display: the file name used in error messages.

    Returns:
        The field definition of the first partfield with a main field polygon.

    Raises:
        FieldError: naming the file and the line (malformed XML) or the element at fault.
    """
    root = read_xml(data, display, comments=True)
    if root.tag != ROOT:
        raise FieldError(
            Where(display),
            f"not ISO 11783-10 task data (root element is <{root.tag}>, not <{ROOT}>)",
        )
    pfd, main_kind = _choose_partfield(root, display)
    pid = pfd.get("A") or f"#{_children(root, 'PFD').index(pfd) + 1}"
    pfd_where = Where(display, feature=f"PFD {pid}")

    boundary: Ring | None = None
    headlands: list[Ring] = []
    no_go: list[Ring] = []
    for i, pln in enumerate(_children(pfd, "PLN"), start=1):
        where = Where(display, feature=f"PFD {pid} PLN {i}")
        kind = _integer(pln, "A", where)
        if kind in PLN_NO_GO:
            designator = " ".join((pln.get("B") or "").split())
            what = PLN_NO_GO[kind] + (f" {designator}" if designator else "")
            no_go.append(_ring(pln, Where(display, feature=f"PFD {pid} PLN {i} ({what})")))
            continue
        if kind not in (main_kind, PLN_HEADLAND):
            continue
        where = Where(display, feature=f"PFD {pid} PLN {i} ({_POLYGON_KINDS[kind]})")
        ring = _ring(pln, where, None if kind == PLN_HEADLAND else no_go)
        if kind == PLN_HEADLAND:
            headlands.append(ring)
        elif boundary is None:
            boundary = ring
        else:
            raise FieldError(where, f"a second {_POLYGON_KINDS[kind]} polygon")
    if boundary is None:  # not reached: _choose_partfield found one
        raise FieldError(pfd_where, "no main field polygon")

    refusals: list[str] = []  # everything not supported yet, named together in one message
    pfd_label = _label(pfd, pid)

    rows: list[Row] = []
    width_m: float | None = None
    for g, ggp in enumerate(_children(pfd, "GGP"), start=1):
        gid = ggp.get("A") or f"#{g}"
        for p, gpn in enumerate(_children(ggp, "GPN"), start=1):
            where = Where(display, feature=f"PFD {pid} GGP {gid} GPN {gpn.get('A') or f'#{p}'}")
            pattern = _integer(gpn, "C", where)
            if pattern is not None and pattern not in (GPN_AB, GPN_CURVE):
                gpn_label = _label(gpn, gpn.get("A") or f"GPN #{p}", designator="B")
                refusal = _GPN_REFUSED.get(
                    pattern,
                    f"guidance pattern type GPN C={pattern} is not one of "
                    "1 AB, 2 A+, 3 curve, 4 pivot, 5 spiral",
                )
                refusals.append(f"{pfd_label} / {gpn_label}: {refusal}")
                continue
            for lsg in _children(gpn, "LSG"):
                if _integer(lsg, "A", where) != LSG_GUIDANCE:
                    continue
                if pattern == GPN_CURVE:
                    rows.append(_curve(lsg, where))
                else:
                    rows.append(_row(lsg, where, ab=pattern == GPN_AB))
                if width_m is None:
                    width_m = _width_m(lsg, where)
    for j, lsg in enumerate(_children(pfd, "LSG"), start=1):
        kind = _integer(lsg, "A", Where(display, feature=f"PFD {pid} LSG {j}"))
        if kind == LSG_TRAMLINE:
            rows.append(
                _row(lsg, Where(display, feature=f"PFD {pid} LSG {j} (tramline)"), ab=False)
            )
        elif kind == LSG_GUIDANCE:  # v3: an AB line directly under the partfield
            where = Where(display, feature=f"PFD {pid} LSG {j} (guidance)")
            row = _row(lsg, where, ab=False)
            if _off_line_m(lsg, row, where) > STRAIGHT_TOL_M:
                row = _curve(lsg, where)  # an AB curve, as v3 writes one
            rows.append(row)
            if width_m is None:
                width_m = _width_m(lsg, where)
    if refusals:
        raise FieldError(Where(display), "; ".join(refusals))

    values = {} if width_m is None else {"working_width_m": repr(width_m)}
    values.update(_comment_settings(pfd))
    settings = settings_from_text(values, pfd_where)
    name = (pfd.get("C") or "").strip() or "field"
    return FieldDefinition(
        name, boundary, tuple(headlands), tuple(rows), settings, no_go=tuple(no_go)
    )


def _area_m2(ring: Ring) -> int:
    """The ring's area in square metres, rounded (informative: PFD D, PLN C)."""
    if len(ring.points) < 3:
        return 0
    frame = FieldFrame.around(ring.points)
    xs, ys = frame.to_local([p.lat for p in ring.points], [p.lon for p in ring.points])
    return round(Polygon(zip(xs.tolist(), ys.tolist(), strict=True)).area)


def _pnt(parent: ET.Element, kind: int, p: GeoPoint) -> None:
    ET.SubElement(parent, "PNT", A=str(kind), C=f"{p.lat:.9f}", D=f"{p.lon:.9f}")


def _pln(parent: ET.Element, kind: int, designator: str, ring: Ring, number: int) -> None:
    pln = ET.SubElement(
        parent, "PLN", A=str(kind), B=designator, C=str(_area_m2(ring)), E=f"PLN{number}"
    )
    lsg = ET.SubElement(pln, "LSG", A=str(LSG_EXTERIOR))
    for p in ring.points:
        _pnt(lsg, PNT_OTHER, p)
    _pnt(lsg, PNT_OTHER, ring.points[0])


def _format(value: str | float) -> str:
    return value if isinstance(value, str) else repr(float(value))


def to_isoxml(defn: FieldDefinition) -> str:
    """Serialise a field definition as an ISO 11783-10 ``TASKDATA.XML``.

    Args:
        defn: the field to write.

    Returns:
        The document text: one partfield with its Mainfield and Headland polygons and its
        no-go zones as Obstacle polygons (PLN A=6; rings explicitly closed), a guidance group
        with one AB guidance pattern per row (an AB curve for a curved row), the working width
        as the guidance lines' width and all settings in a ``rowpilot settings:`` comment.
    """
    root = ET.Element(
        ROOT,
        VersionMajor="4",
        VersionMinor="3",
        ManagementSoftwareManufacturer="Rowpilot",
        ManagementSoftwareVersion=__version__,
        DataTransferOrigin="1",
    )
    pfd = ET.SubElement(
        root, "PFD", A="PFD1", C=defn.name[:MAX_DESIGNATOR], D=str(_area_m2(defn.boundary))
    )
    s = defn.settings
    pairs = [f"{k}={_format(getattr(s, k))}" for k in SETTING_KEYS if getattr(s, k) is not None]
    pfd.append(ET.Comment(f" {SETTINGS_COMMENT} {' '.join(pairs)} "))
    _pln(pfd, PLN_MAINFIELD, "Mainfield", defn.boundary, 1)
    for k, ring in enumerate(defn.headlands, start=1):
        _pln(pfd, PLN_HEADLAND, f"Headland {k}", ring, k + 1)
    for k, ring in enumerate(defn.no_go, start=1):
        _pln(pfd, PLN_OBSTACLE, f"no-go zone {k}", ring, len(defn.headlands) + 1 + k)
    if defn.rows:
        ggp = ET.SubElement(pfd, "GGP", A="GGP1", B="Rows")
        width = {} if s.working_width_m is None else {"C": str(round(s.working_width_m * 1000))}
        for k, row in enumerate(defn.rows, start=1):
            kind = GPN_CURVE if row.curved else GPN_AB
            gpn = ET.SubElement(ggp, "GPN", A=f"GPN{k}", B=f"row {k}", C=str(kind))
            lsg = ET.SubElement(gpn, "LSG", {"A": str(LSG_GUIDANCE), **width})
            _pnt(lsg, PNT_GUIDANCE_A, row.start)
            for p in row.via:
                _pnt(lsg, PNT_GUIDANCE_POINT, p)
            _pnt(lsg, PNT_GUIDANCE_B, row.end)
    ET.indent(root, space=" ")
    body = ET.tostring(root, encoding="unicode")
    return f'<?xml version="1.0" encoding="UTF-8"?>\n{body}\n'
