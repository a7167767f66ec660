"""Polylines in the field frame: curved rows and passes (paper §3.3: "the path was just a
sequence of waypoints").

Field frame: x east, y north, metres; headings in radians counter-clockwise from east. A
polyline is a sequence of (x, y) points driven from the first to the last; its *stations* are
arc lengths from its first point. Tangents are those of segments: the start tangent is the
first segment's direction, the end tangent the last one's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from shapely.geometry import LineString

Point = tuple[float, float]
#: Points as a sequence of pairs or an (N, 2) array.
Points = Sequence[Point] | np.ndarray


def _xy(points: Points) -> np.ndarray:
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        raise ValueError("a polyline needs at least two points")
    return xy


def without_repeats(points: Sequence[Point], tol_m: float = 1e-6) -> list[Point]:
    """The points without those closer than ``tol_m`` to the point kept before them; the last
    point stays (in place of the one kept before it, if that is so close)."""
    out: list[Point] = []
    for x, y in points:
        p = (float(x), float(y))
        if not out or math.dist(out[-1], p) > tol_m:
            out.append(p)
    if points and len(out) > 1:
        out[-1] = (float(points[-1][0]), float(points[-1][1]))
    return out


def stations(points: Points) -> np.ndarray:
    """Arc length from the first point to each point."""
    xy = _xy(points)
    return np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))


def length_m(points: Sequence[Point]) -> float:
    """Length along the polyline."""
    return float(stations(points)[-1])


def start_heading(points: Sequence[Point]) -> float:
    """Heading of the first segment."""
    (x0, y0), (x1, y1) = points[0], points[1]
    return math.atan2(y1 - y0, x1 - x0)


def end_heading(points: Sequence[Point]) -> float:
    """Heading of the last segment."""
    (x0, y0), (x1, y1) = points[-2], points[-1]
    return math.atan2(y1 - y0, x1 - x0)


def extended(points: Sequence[Point], by_m: float) -> list[Point]:
    """The polyline continued straight along its start and end tangents by ``by_m`` each way."""
    h0, h1 = start_heading(points), end_heading(points)
    (x0, y0), (x1, y1) = points[0], points[-1]
    return [
        (x0 - by_m * math.cos(h0), y0 - by_m * math.sin(h0)),
        *((float(x), float(y)) for x, y in points),
        (x1 + by_m * math.cos(h1), y1 + by_m * math.sin(h1)),
    ]


def offset(points: Sequence[Point], distance_m: float) -> list[Point]:
    """The polyline offset sideways by ``distance_m``, positive to the left, mitred: one vertex
    beside each vertex, each segment exactly ``distance_m`` from its own.

    Loops are kept: an offset beyond a bend's radius turns back on itself there
    (:func:`vertex_curvature` tells where: a vertex of curvature κ offset by δ loops where
    κ·δ ≥ 1). Mitres are limited to 5 times the distance, as shapely's, at vertices turning by
    more than about 157°.
    """
    xy = _xy(without_repeats(points, 1e-9))
    seg = np.diff(xy, axis=0)
    seg /= np.hypot(*seg.T)[:, None]
    normal = np.column_stack((-seg[:, 1], seg[:, 0]))
    mitre = np.vstack((normal[:1], normal[:-1] + normal[1:], normal[-1:]))
    # Scale each bisector so that its component along the segments' normals is 1.
    along = np.einsum("ij,ij->i", mitre, np.vstack((normal, normal[-1:])))
    mitre /= np.maximum(along, 0.2 * np.hypot(*mitre.T))[:, None]
    return [(float(x), float(y)) for x, y in xy + distance_m * mitre]


def vertex_curvature(points: Points) -> np.ndarray:
    """Signed curvature (1/m, left turns positive) at every point: that of the circle through
    the point and its two neighbours; 0 at the ends and where the three are collinear."""
    xy = _xy(points)
    out = np.zeros(len(xy))
    if len(xy) < 3:
        return out
    a = xy[1:-1] - xy[:-2]
    b = xy[2:] - xy[1:-1]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    den = np.hypot(*a.T) * np.hypot(*b.T) * np.hypot(*(xy[2:] - xy[:-2]).T)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[1:-1] = np.where(den > 0.0, 2.0 * cross / den, 0.0)
    return out


def vertex_normals(points: Points) -> np.ndarray:
    """Unit left normals at every point: of the segment at the ends, of the bisector between."""
    xy = _xy(points)
    seg = np.diff(xy, axis=0)
    seg /= np.hypot(*seg.T)[:, None]
    tangent = np.vstack((seg[:1], seg[:-1] + seg[1:], seg[-1:]))
    norm = np.hypot(*tangent.T)[:, None]
    tangent = np.where(norm > 1e-12, tangent / np.where(norm > 1e-12, norm, 1.0), 0.0)
    return np.column_stack((-tangent[:, 1], tangent[:, 0]))


def largest_turn_within(points: Points, window_m: float) -> tuple[float, float]:
    """The largest heading change over any stretch of ``window_m`` along the polyline.

    Returns:
        The change (rad, unsigned) and the station (m) where that stretch begins.
    """
    xy = _xy(points)
    seg = np.diff(xy, axis=0)
    headings = np.arctan2(seg[:, 1], seg[:, 0])
    if len(headings) < 2:
        return 0.0, 0.0
    turns = (np.diff(headings) + math.pi) % (2.0 * math.pi) - math.pi  # at interior vertices
    s = stations(points)[1:-1]
    total = np.concatenate(([0.0], np.cumsum(turns)))
    last = np.searchsorted(s, s + window_m, side="right")  # vertices i..last-1 in the window
    change = np.abs(total[last] - total[np.arange(len(s))])
    i = int(np.argmax(change))
    return float(change[i]), float(s[i])


def nearest_segment(points: Points, x: float, y: float) -> tuple[int, float]:
    """The segment nearest to a point and the point's position along it (m, clamped)."""
    xy = _xy(points)
    a = xy[:-1]
    d = xy[1:] - a
    length2 = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", np.array([x, y]) - a, d) / np.where(length2 > 0.0, length2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    foot = a + t[:, None] * d
    i = int(np.argmin(np.hypot(foot[:, 0] - x, foot[:, 1] - y)))
    return i, float(t[i] * math.sqrt(length2[i]))


def heading_at(points: Sequence[Point], x: float, y: float) -> float:
    """The tangent of the polyline where it passes nearest to a point."""
    i, _ = nearest_segment(points, x, y)
    (x0, y0), (x1, y1) = points[i], points[i + 1]
    return math.atan2(y1 - y0, x1 - x0)


def station_of(points: Sequence[Point], x: float, y: float) -> float:
    """The station of the polyline's point nearest to a point."""
    i, along = nearest_segment(points, x, y)
    return float(stations(points)[i]) + along


def side_offset(points: Sequence[Point], x: float, y: float) -> float:
    """Signed distance of a point from the line of the polyline's segment nearest to it,
    positive to the left. Beside a vertex on the outside of a bend this is the distance from
    the segments' lines, not from the vertex: a mitred offset (:func:`offset`) lies exactly its
    distance from the polyline everywhere by this measure."""
    i, _ = nearest_segment(points, x, y)
    (x0, y0), (x1, y1) = points[i], points[i + 1]
    return ((x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)) / math.hypot(x1 - x0, y1 - y0)


def point_at(points: Sequence[Point], station_m: float) -> Point:
    """The point at a station (clamped to the polyline)."""
    p = LineString(points).interpolate(station_m)
    return (float(p.x), float(p.y))


def between(points: Sequence[Point], from_m: float, to_m: float) -> list[Point]:
    """The polyline's vertices strictly between two stations, in the order from → to."""
    s = stations(points)
    lo, hi = min(from_m, to_m), max(from_m, to_m)
    inside = [(float(x), float(y)) for (x, y), si in zip(points, s, strict=True) if lo < si < hi]
    return inside if from_m <= to_m else inside[::-1]


class Track:
    """What a surveyed row, a planned pass and a mission's pass have in common: a line driven
    from ``start`` to ``end``, straight or through the waypoints of :attr:`points`, its headings
    and its length (a straight one's exactly from its ends). A mixin for frozen slots
    dataclasses that define ``start``, ``end`` and :attr:`points`."""

    __slots__ = ()
    start: Point
    end: Point

    @property
    def points(self) -> Sequence[Point]:
        """Every position, start to end (at least the two ends)."""
        raise NotImplementedError

    @property
    def curved(self) -> bool:
        """Whether it has positions between its ends."""
        return len(self.points) > 2

    @property
    def heading_rad(self) -> float:
        """Driving direction at the start (a curve's start tangent), CCW from east."""
        if self.curved:
            return start_heading(self.points)
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    @property
    def end_heading_rad(self) -> float:
        """Driving direction at the end (a curve's end tangent; the start's when straight)."""
        return end_heading(self.points) if self.curved else self.heading_rad

    @property
    def length_m(self) -> float:
        """Length along it."""
        return length_m(self.points) if self.curved else math.dist(self.start, self.end)

    def heading_at(self, x: float, y: float) -> float:
        """Driving direction where it runs nearest to a point (a curve's tangent there; before
        its start or past its end the tangent at that end)."""
        return heading_at(self.points, x, y) if self.curved else self.heading_rad

    def along_m(self, x: float, y: float) -> float:
        """How far along it a point lies: the distance from the start along it of its nearest
        point (along the line, before the start negative, when straight)."""
        if self.curved:
            return station_of(self.points, x, y)
        h = self.heading_rad
        return (x - self.start[0]) * math.cos(h) + (y - self.start[1]) * math.sin(h)
