"""Synthetic fields laid out in metres and expressed in WGS84, for examples, tests and simulation.

The layout follows the paper's survey (Fig. 2): corners P1..P8 with P1, P3, P5, P7 along one long
side, headland 1 at the start of the rows, headland 2 at their end, and rows A→B and C→D one
working width apart starting ``first_row_offset_m`` from the P1-P7 side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from rowpilot.field.errors import Where
from rowpilot.field.model import FieldDefinition, FieldSettings, Ring, Row, TurnDirection
from rowpilot.geometry import FieldFrame, GeoPoint


@dataclass(frozen=True, slots=True)
class FieldLayout:
    """A rectangular or skewed field between two headlands, in metres.

    Attributes:
        lat_deg, lon_deg: WGS84 position of corner P3 (headland 1 / main field, first side).
        bearing_deg: compass bearing of the rows (A→B).
        width_m: main field width across the rows.
        length_m: main field length along the rows, measured along the first side.
        headland_depth_m: headland depth along the rows (18 m in the paper).
        skew1_deg, skew2_deg: angle of each headland boundary from the perpendicular to the rows.
        working_width_m: distance between the two surveyed rows.
        first_row_offset_m: distance of row A→B from the first long side.
        row_inset_m: how far inside the main field the rows' surveyed ends lie.
        side: +1 when the rows lie to the right of P1→P7 (looking along the rows), -1 left.
    """

    lat_deg: float = 51.9875
    lon_deg: float = 5.6610
    bearing_deg: float = 17.0
    width_m: float = 9.0
    length_m: float = 45.0
    headland_depth_m: float = 18.0
    skew1_deg: float = 0.0
    skew2_deg: float = 0.0
    working_width_m: float = 1.5
    first_row_offset_m: float = 0.75
    row_inset_m: float = 2.0
    side: int = 1


#: A field surveyed as the paper's users survey (issue 13): 24 m × 50 m, rows at 37°, both
#: headland boundaries skewed 8°, south of the equator, the first row the middle of the first
#: three-row bed, 0.75 m from the edge: 16 passes, and the 1.75 m robot sticks out 12.5 cm beside
#: the outer ones without a boundary margin.
EDGE_ROWS = FieldLayout(
    lat_deg=-34.61,
    lon_deg=-58.95,
    bearing_deg=37.0,
    width_m=24.0,
    length_m=50.0,
    skew1_deg=8.0,
    skew2_deg=8.0,
)


def layout_points(lay: FieldLayout) -> dict[str, tuple[float, float]]:
    """P1..P8 and A..D in metres, in a frame centred on P3 (x east, y north)."""
    h = math.radians(90.0 - lay.bearing_deg)
    u = (math.cos(h), math.sin(h))
    n = (lay.side * math.sin(h), -lay.side * math.cos(h))  # across the rows, towards the field

    def at(s: float, t: float) -> tuple[float, float]:
        return (s * u[0] + t * n[0], s * u[1] + t * n[1])

    t1, t2 = math.tan(math.radians(lay.skew1_deg)), math.tan(math.radians(lay.skew2_deg))
    w, length, d = lay.width_m, lay.length_m, lay.headland_depth_m

    def b1(t: float) -> float:  # along-row position of the headland-1 boundary at offset t
        return t * t1

    def b2(t: float) -> float:
        return length + t * t2

    pts = {
        "P1": at(b1(0) - d, 0),
        "P2": at(b1(w) - d, w),
        "P3": at(b1(0), 0),
        "P4": at(b1(w), w),
        "P5": at(b2(0), 0),
        "P6": at(b2(w), w),
        "P7": at(b2(0) + d, 0),
        "P8": at(b2(w) + d, w),
    }
    for label_a, label_b, t in (
        ("A", "B", lay.first_row_offset_m),
        ("C", "D", lay.first_row_offset_m + lay.working_width_m),
    ):
        pts[label_a] = at(b1(t) + lay.row_inset_m, t)
        pts[label_b] = at(b2(t) - lay.row_inset_m, t)
    return pts


def layout_geopoints(lay: FieldLayout) -> dict[str, GeoPoint]:
    """The layout's points in WGS84."""
    frame = FieldFrame(lay.lat_deg, lay.lon_deg)
    return {k: frame.point_to_wgs84(x, y) for k, (x, y) in layout_points(lay).items()}


def make_field(
    lay: FieldLayout,
    name: str = "synthetic",
    *,
    working_width_m: float | None = None,
    first_turn: TurnDirection | None = None,
    row_spacing_m: float = 0.5,
    speed_mps: float = 0.3,
) -> FieldDefinition:
    """A field definition for a layout, as a survey of it would give."""
    g = layout_geopoints(lay)
    where = Where(f"<synthetic {name}>")
    return FieldDefinition(
        name=name,
        boundary=Ring((g["P3"], g["P4"], g["P6"], g["P5"]), Where(where.file, feature="field")),
        headlands=(
            Ring((g["P1"], g["P2"], g["P4"], g["P3"]), Where(where.file, feature="headland 1")),
            Ring((g["P5"], g["P6"], g["P8"], g["P7"]), Where(where.file, feature="headland 2")),
        ),
        rows=(
            Row(g["A"], g["B"], Where(where.file, feature="row A→B")),
            Row(g["C"], g["D"], Where(where.file, feature="row C→D")),
        ),
        settings=FieldSettings(
            row_spacing_m=row_spacing_m,
            working_width_m=working_width_m,
            speed_mps=speed_mps,
            first_turn=first_turn,
        ),
    )


def densified(defn: FieldDefinition, per_edge: int) -> FieldDefinition:
    """The same field with every boundary edge cut into ``per_edge`` pieces (a GIS export of a
    traced boundary: many vertices, most of them on straight lines)."""
    pts = defn.boundary.points
    out = []
    for i, a in enumerate(pts):
        b = pts[(i + 1) % len(pts)]
        for k in range(per_edge):
            f = k / per_edge
            out.append(GeoPoint(a.lat + (b.lat - a.lat) * f, a.lon + (b.lon - a.lon) * f))
    return replace(defn, boundary=replace(defn.boundary, points=tuple(out)))
