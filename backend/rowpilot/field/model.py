"""The field as surveyed (WGS84) and as used for navigation (field frame), paper §3.1 and Fig. 2.

A field is a main field area between two headlands, plus surveyed rows: A→B, the first row to be
driven, and C→D, a second row one working width away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from shapely.geometry import LineString, Polygon

from rowpilot.field.errors import Where
from rowpilot.geometry import FieldFrame, GeoPoint, polyline

TurnDirection = Literal["left", "right"]
TURN_DIRECTIONS: tuple[TurnDirection, ...] = ("left", "right")
#: The settings every field format carries (the folder's field.toml adds ``name``).
SETTING_KEYS = (
    "row_spacing_m",
    "working_width_m",
    "speed_mps",
    "first_turn",
    "boundary_margin_m",
    "gnss_degraded",
    "gnss_slow_mps",
    "gnss_fixed_s",
)
#: The settings that are words, not numbers.
TEXT_SETTING_KEYS = frozenset({"first_turn", "gnss_degraded"})


@dataclass(frozen=True, slots=True)
class FieldSettings:
    """Operating settings stored with a field (the optional ``field.toml``).

    Attributes:
        row_spacing_m: distance between crop rows; sugar beet is sown at 0.5 m (§2.2).
        working_width_m: distance between passes; ``None`` means the distance between the two
            surveyed rows (1.5 m in the paper, §3.1).
        speed_mps: speed setpoint; the paper drove at 0.3 m/s (§3.1).
        first_turn: turning direction at the first headland the robot arrives at; ``None`` means
            towards the second surveyed row.
        boundary_margin_m: how far the robot may reach beyond the field and its headlands where
            there is no fence or ditch (the paper's remedy, §5: "enlarge slightly the field
            area polygon"): StopOutsideField works on the polygons grown by it; ``None``: 0.
        gnss_degraded, gnss_slow_mps, gnss_fixed_s: the graded GNSS policy
            (``rowpilot.gnss_policy``): with a fix below RTK fixed ``hold``, ``slow`` (at
            ``gnss_slow_mps``) or ``drive``; back to work once RTK fixed for ``gnss_fixed_s``;
            ``None``: the policy's defaults (hold; 0.1 m/s; 3 s).
    """

    row_spacing_m: float = 0.5
    working_width_m: float | None = None
    speed_mps: float = 0.3
    first_turn: TurnDirection | None = None
    boundary_margin_m: float | None = None
    gnss_degraded: str | None = None
    gnss_slow_mps: float | None = None
    gnss_fixed_s: float | None = None

    @property
    def margin_m(self) -> float:
        """The boundary margin in metres (0 when not set)."""
        return self.boundary_margin_m or 0.0


@dataclass(frozen=True, slots=True)
class Ring:
    """A closed polygon ring of WGS84 vertices (closing vertex implicit)."""

    points: tuple[GeoPoint, ...]
    where: Where
    vertex_where: tuple[Where, ...] = ()

    def where_of_vertex(self, index: int) -> Where:
        """The source place of one vertex, or of the ring where vertices carry none."""
        if 0 <= index < len(self.vertex_where):
            return self.vertex_where[index]
        return self.where


@dataclass(frozen=True, slots=True)
class Row:
    """A surveyed crop row or a guidance line: its begin and end position (A→B or C→D), and
    for a curve (an AB curve, a LineString of more than two positions) the positions between.
    """

    start: GeoPoint
    end: GeoPoint
    where: Where
    via: tuple[GeoPoint, ...] = ()

    @property
    def points(self) -> tuple[GeoPoint, ...]:
        """Every position, begin to end."""
        return (self.start, *self.via, self.end)

    @property
    def curved(self) -> bool:
        """Whether the row is a curve (has positions between its ends)."""
        return bool(self.via)


HeadlandLayout = Literal["end headlands", "headland ring"]
DirectionSource = Literal["guidance line", "row bearing", "longest edge"]


@dataclass(frozen=True, slots=True)
class Derivation:
    """How a field was derived from a boundary alone (a farm export), so that it can be
    derived again after an edit.

    Attributes:
        outline: the whole boundary as exported (main field and headlands together).
        headland_width_m: the headland width asked for.
        row_bearing_deg: the rows' bearing, clockwise from north, as derived.
        direction_from: what gave the rows' direction.
        layout: the paper's two end headlands, or a headland ring (the boundary shrunk by the
            headland width) split into two halves where the passes end.
        guidance: the guidance line the rows follow, if the file had one.
    """

    outline: Ring
    headland_width_m: float
    row_bearing_deg: float
    direction_from: DirectionSource
    layout: HeadlandLayout
    guidance: Row | None = None


@dataclass(frozen=True)
class FieldDefinition:
    """A field as read from a file or a survey, before it is checked and projected."""

    name: str
    boundary: Ring
    headlands: tuple[Ring, ...]
    rows: tuple[Row, ...]
    settings: FieldSettings = field(default_factory=FieldSettings)
    #: Inner boundaries the robot must not enter (ponds, buildings, power poles).
    no_go: tuple[Ring, ...] = ()
    #: How the headlands and rows were derived from a boundary alone; None when surveyed.
    derived: Derivation | None = None

    def all_points(self) -> list[GeoPoint]:
        """Every boundary vertex, main field and headlands."""
        pts = list(self.boundary.points)
        for h in self.headlands:
            pts.extend(h.points)
        return pts

    def with_settings(self, **changes: object) -> FieldDefinition:
        """A copy with some settings replaced."""
        return replace(self, settings=replace(self.settings, **changes))  # type: ignore[arg-type]


@dataclass(frozen=True)
class LocalRow(polyline.Track):
    """A surveyed row in field-frame metres: straight from start to end or, for a curve, the
    polyline through the positions ``via`` between them.

    Headings of a curve are those of its end segments (``geometry.polyline``): ``heading_rad``
    the tangent at the start, where pass 0 begins (for a straight row the direction
    start→end, as ever), ``end_heading_rad`` the tangent at the end.
    """

    start: tuple[float, float]
    end: tuple[float, float]
    via: tuple[tuple[float, float], ...] = ()

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """Every position, start to end."""
        return (self.start, *self.via, self.end)

    @property
    def line(self) -> LineString:
        """The row as a shapely line."""
        return LineString(self.points)

    def extended(self, by_m: float) -> tuple[tuple[float, float], ...]:
        """The row continued straight along its end tangents by ``by_m`` at both ends."""
        return tuple(polyline.extended(self.points, by_m))

    def side_offset(self, point: tuple[float, float], reach_m: float) -> float:
        """Signed distance of a point from the row continued ``reach_m`` beyond its ends along
        its end tangents, positive to the left of A→B: from the line of the row's segment
        nearest to it (``polyline.side_offset``)."""
        return polyline.side_offset(self.extended(reach_m), point[0], point[1])


@dataclass(frozen=True)
class Field:
    """A checked field in its local frame: what the deliberate layer plans on.

    Attributes:
        definition: the WGS84 source.
        frame: the field frame (origin at the minimum corner).
        main: the main field area polygon.
        headlands: the two headland polygons, in file order.
        rows: the surveyed rows, first row first.
        working_width_m: the resolved working width.
        no_go: the no-go zones, in definition order: areas inside the field the robot must
            not enter (oriented counter-clockwise, as the other polygons).
    """

    definition: FieldDefinition
    frame: FieldFrame
    main: Polygon
    headlands: tuple[Polygon, ...]
    rows: tuple[LocalRow, ...]
    working_width_m: float
    no_go: tuple[Polygon, ...] = ()

    @property
    def name(self) -> str:
        """The field's name."""
        return self.definition.name

    @property
    def settings(self) -> FieldSettings:
        """The field's operating settings."""
        return self.definition.settings

    @property
    def row_heading_rad(self) -> float:
        """Heading of the first row, A→B (of a curve, its tangent at A)."""
        return self.rows[0].heading_rad

    def natural_first_turn(self) -> TurnDirection:
        """The first turn towards the second row (or into the larger part of the field); of a
        curved row 1, towards the side of it the second row's middle (or the centroid) lies."""
        first = self.rows[0]
        if first.curved:
            if len(self.rows) > 1:
                second = self.rows[1].line.interpolate(0.5, normalized=True)
                target = (second.x, second.y)
            else:
                target = (self.main.centroid.x, self.main.centroid.y)
            return "left" if first.side_offset(target, self.main.length) > 0.0 else "right"
        ux, uy = math.cos(first.heading_rad), math.sin(first.heading_rad)
        if len(self.rows) > 1:
            second = self.rows[1]
            mx = 0.5 * (second.start[0] + second.end[0]) - first.start[0]
            my = 0.5 * (second.start[1] + second.end[1]) - first.start[1]
        else:
            c = self.main.centroid
            mx, my = c.x - first.start[0], c.y - first.start[1]
        return "left" if ux * my - uy * mx > 0.0 else "right"

    @property
    def first_turn(self) -> TurnDirection:
        """The configured first turn, or the natural one."""
        return self.settings.first_turn or self.natural_first_turn()


def polygon_xy(poly: Polygon) -> np.ndarray:
    """Exterior vertices of a polygon as an (N, 2) array without the closing vertex."""
    return np.asarray(poly.exterior.coords, dtype=float)[:-1]
