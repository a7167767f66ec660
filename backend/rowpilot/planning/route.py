"""How much room the robot's body needs beside a pass: its contour swept along the headland
turns it would drive, for the layout of a field derived from a boundary alone.

The 1.75 × 2.80 m robot turning from one pass to the next swings its body beyond the pass it
leaves (and beyond the pass it enters): in the paper's B-spline turn at 1.5 m working width
by 1.47 m, in the smooth turn by 1.38–1.67 m at 0.3–1.0 m/s. A side boundary closer to the
outer pass than that, plus the tracking error in the turn, stops the robot outside the field.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from rowpilot.field.derive import TurnRoom
from rowpilot.field.model import Field
from rowpilot.planning import headland
from rowpilot.vehicle.params import VehicleParams

#: Tracking error allowed for in a headland turn: the paper reports up to 52 cm (§4.2).
TURN_TRACKING_ALLOWANCE_M = 0.5
#: The tracking error the route check widens the robot's contour by, per stretch of the route:
#: a pass, or a turn of each type. Measured in the simulator with the paper's GNSS at 0.3–1.0
#: m/s (``docs/navigation.md``, "Does the route fit the robot?"): the largest lateral error of
#: the robot middle with some room to spare.
TRACKING_ALLOWANCE_M: dict[str, float] = {
    # true lateral error within ±5.4 cm on passes
    "pass": 0.06,
    # the contour reaches up to 0.56 m outside the nominal one (1.0 m/s): the heading is up to
    # 0.9 rad off the path's tangent
    "paper": 0.6,
    # 3.6–6.2 cm lateral error, the contour within 0.09 m of the nominal one
    "smooth": 0.12,
    # not measured on its own (no field in cells among the measured ones): a cautious figure
    "transit": 0.3,
    # 9–13 cm largest lateral error (the turn on the spot about where the robot stands), the
    # contour within 0.08 m of the nominal one
    "spin": 0.1,
    # the spin turn that backs up after braking: followed as the spin turn, the back-up straight
    # at up to 0.3 m/s (measured with it: docs/navigation.md)
    "reverse": 0.1,
    # the crab inward, then the smooth turn's loop: the loop followed as the smooth turn is
    "shift": 0.12,
}
#: The speeds the smooth turn is swept at (its shape depends on the speed's limits).
_SPEEDS_MPS = (0.3, 0.5, 1.0)


def tangent_headings(path: Sequence[tuple[float, float]] | np.ndarray) -> np.ndarray:
    """The heading along a path's tangent at each of its points: at a waypoint the direction
    from the one before to the one after (at the ends, along the end segment)."""
    tangent = np.gradient(np.asarray(path, dtype=float), axis=0)
    return np.arctan2(tangent[:, 1], tangent[:, 0])


def contour_along(
    path: Sequence[tuple[float, float]], vehicle: VehicleParams
) -> tuple[np.ndarray, np.ndarray]:
    """The robot's contour points (StopOutsideField's eight) at every point of a path, heading
    along the path's tangent: x and y arrays of shape (path points, contour points)."""
    xy = np.asarray(path, dtype=float)
    return contour_at_poses(np.column_stack([xy, tangent_headings(xy)]), vehicle)


#: The nominal turn the room is measured on: from (0, 0) heading +y, the main-field boundary
#: at y = 3 m, turning right (towards +x) onto the next pass.
_START = (0.0, 0.0)
_BOUNDARY_Y_M = 3.0


def _boundary(working_width_m: float) -> list[tuple[float, float]]:
    return [(-100.0, _BOUNDARY_Y_M), (100.0 + working_width_m, _BOUNDARY_Y_M)]


def _paper_turn(working_width_m: float) -> list[tuple[float, float]]:
    pts = headland.headland_points(
        _START, math.pi / 2.0, _boundary(working_width_m), working_width_m, "right", 6.5, 1.5
    )
    return headland.paper_headland_path(pts)


@functools.lru_cache(maxsize=64)
def turn_sweep_m(working_width_m: float, vehicle: VehicleParams | None = None) -> float:
    """The furthest the robot's contour reaches beyond the pass it leaves, over the paper's
    turn and the smooth turn at 0.3, 0.5 and 1.0 m/s, for a working width (nominal paths)."""
    v = vehicle or VehicleParams()
    paths = [_paper_turn(working_width_m)]
    for speed in _SPEEDS_MPS:
        try:
            paths.append(
                headland.smooth_headland_path(
                    _START,
                    math.pi / 2.0,
                    _boundary(working_width_m),
                    working_width_m,
                    "right",
                    headland.turn_limits(v, speed),
                    overshoot_m=6.5,
                    extension_m=1.5,
                )
            )
        except ValueError:
            continue  # no smooth turn fits this width at this speed: the paper's turn is driven
    # The pass left runs along x = 0: the contour's reach to -x is its sweep beyond it.
    return max(float(-contour_along(path, v)[0].min()) for path in paths)


@functools.lru_cache(maxsize=64)
def turn_depth_m(working_width_m: float, vehicle: VehicleParams | None = None) -> float:
    """How far past the main field the robot's contour reaches in the paper's turn (the
    deepest of the generators: c and f lie 8 m past the boundary, the rear overhang beyond)."""
    v = vehicle or VehicleParams()
    return float(contour_along(_paper_turn(working_width_m), v)[1].max()) - _BOUNDARY_Y_M


def turn_room(working_width_m: float) -> TurnRoom:
    """The room the paper's robot needs for its turns at a working width: the turns' sweep
    beside the pass and reach past the main field, each with ``TURN_TRACKING_ALLOWANCE_M``."""
    w = float(working_width_m)
    return TurnRoom(
        side_m=turn_sweep_m(w) + TURN_TRACKING_ALLOWANCE_M,
        depth_m=turn_depth_m(w) + TURN_TRACKING_ALLOWANCE_M,
    )


# --- where the robot may be: field ∪ headlands, grown by the margin, without the no-go zones ----


#: The field and its headlands are merged on this grid (m): edges they share, surveyed or
#: derived, may differ by float noise, and would leave a hairline crack between them.
MERGE_GRID_M = 1e-6


def grown_region(field: Field) -> BaseGeometry:
    """The main field and its headlands as one area, grown by the field's boundary margin
    (mitred corners, §5): the rings StopOutsideField tests."""
    region = shapely.union_all([field.main, *field.headlands], grid_size=MERGE_GRID_M)
    # No hole of field ∪ headlands is one the robot must keep out of but the no-go zones, which
    # are subtracted by name (allowed_region) or tested apart (StopOutsideField): filling the
    # holes closes the slivers a headland's vertex a few µm off the main field's edge leaves at
    # a T-junction of their shared edges (a derived field's side, after a WGS84 round trip).
    region = shapely.union_all(
        [Polygon(p.exterior) for p in getattr(region, "geoms", [region]) if isinstance(p, Polygon)]
    )
    margin = field.settings.margin_m
    if margin > 0.0:
        region = region.buffer(margin, join_style="mitre")
    return region


def allowed_region(field: Field) -> BaseGeometry:
    """Where every point of the robot's contour may be (what StopOutsideField checks): the main
    field and its headlands, grown by the field's boundary margin (mitred corners, §5), less the
    no-go zones."""
    region = grown_region(field)
    if field.no_go:
        region = region.difference(shapely.union_all(list(field.no_go)))
    shapely.prepare(region)
    return region


@dataclass(frozen=True, slots=True)
class Clearance:
    """The smallest clearance of a set of contour points to the edge of the allowed region.

    Attributes:
        clearance_m: signed distance of the worst point: positive inside (room left), negative
            outside (how far it sticks out).
        index: the index of the worst point in the flattened arrays given.
        point: where it is (field frame, m).
    """

    clearance_m: float
    index: int
    point: tuple[float, float]


def clearance(region: BaseGeometry | RegionEdges, px: np.ndarray, py: np.ndarray) -> Clearance:
    """The signed clearance of the points (any shape, flattened) to ``region``'s edge (a
    :class:`RegionEdges` measures many calls on one region faster)."""
    x = np.asarray(px, dtype=float).ravel()
    y = np.asarray(py, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("no contour points to check")
    if isinstance(region, RegionEdges):
        signed = region.signed(px, py)
    else:
        d = shapely.distance(region.boundary, shapely.points(x, y))
        signed = np.where(shapely.contains_xy(region, x, y), d, -d)
    i = int(np.argmin(signed))
    return Clearance(float(signed[i]), i, (float(x[i]), float(y[i])))


def contour_at_poses(poses: np.ndarray, vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """The robot's contour points at poses (rows of x, y, heading): x and y arrays of shape
    (poses, contour points)."""
    p = np.asarray(poses, dtype=float)
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    contour = np.asarray(vehicle.contour, dtype=float)
    px = p[:, :1] + c * contour[:, 0] - s * contour[:, 1]
    py = p[:, 1:2] + s * contour[:, 0] + c * contour[:, 1]
    return px, py


class _Segments:
    """Segments (rows x0, y0, x1, y1) with what measuring distances to them needs, worked out
    once."""

    def __init__(self, seg: np.ndarray) -> None:
        self.seg = seg
        self.x0, self.y0 = seg[:, 0].copy(), seg[:, 1].copy()
        self.dx, self.dy = seg[:, 2] - self.x0, seg[:, 3] - self.y0
        length2 = self.dx * self.dx + self.dy * self.dy
        self.length2 = np.where(length2 > 0.0, length2, 1.0)

    def __len__(self) -> int:
        return len(self.seg)

    def subset(self, index: np.ndarray) -> _Segments:
        """The segments at ``index``."""
        out = _Segments.__new__(_Segments)
        out.seg = self.seg[index]
        out.x0, out.y0 = self.x0[index], self.y0[index]
        out.dx, out.dy = self.dx[index], self.dy[index]
        out.length2 = self.length2[index]
        return out

    def each(self, x: float, y: float) -> np.ndarray:
        """The distance of one point to each segment."""
        px, py = x - self.x0, y - self.y0
        t = np.clip((px * self.dx + py * self.dy) / self.length2, 0.0, 1.0)
        return np.hypot(px - t * self.dx, py - t * self.dy)

    def each_many(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of each of some points to each segment (points × segments)."""
        px, py = x[:, None] - self.x0, y[:, None] - self.y0
        t = np.clip((px * self.dx + py * self.dy) / self.length2, 0.0, 1.0)
        return np.hypot(px - t * self.dx, py - t * self.dy)

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of each point to the nearest segment (in chunks of bounded memory)."""
        out = np.empty(x.size)
        step = max(1, 4_000_000 // max(len(self.seg), 1))
        for i in range(0, x.size, step):
            px = x[i : i + step, None] - self.x0
            py = y[i : i + step, None] - self.y0
            # t = clip((px·dx + py·dy) / |d|², 0, 1); the squared distance to px - t·dx, ...
            t = px * self.dx
            t += py * self.dy
            t /= self.length2
            np.maximum(t, 0.0, out=t)
            np.minimum(t, 1.0, out=t)
            px -= t * self.dx
            py -= np.multiply(t, self.dy, out=t)
            px *= px
            py *= py
            px += py
            out[i : i + step] = np.sqrt(px.min(axis=1))
        return out


#: A point is told to lie on the side of another when it is nearer to it than the other's
#: distance to the edge less this (m): far more than float rounding of either.
_SIDE_SLACK_M = 1e-9


def _joined(
    parts: Sequence[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points of several sets joined (x, y, flattened) and where each set ends."""
    xs = [np.asarray(x, dtype=float).ravel() for x, _ in parts]
    ys = [np.asarray(y, dtype=float).ravel() for _, y in parts]
    ends = np.cumsum([x.size for x in xs])
    return np.concatenate(xs), np.concatenate(ys), ends


class RegionEdges:
    """Distances from many points to a region's edge at once, for points near a small part of
    a large region (the contour along one turn): only the edge's segments near the points are
    measured, exactly, in numpy."""

    def __init__(self, region: BaseGeometry) -> None:
        self.region = region
        shapely.prepare(region)
        rings = shapely.get_parts(shapely.get_parts(region.boundary))
        segments = [
            np.column_stack([c[:-1], c[1:]])
            for c in (shapely.get_coordinates(r) for r in rings)
            if len(c) > 1
        ]
        self._seg = np.concatenate(segments) if segments else np.zeros((0, 4))
        self._segments = _Segments(self._seg)

    def _near(self, x: np.ndarray, y: np.ndarray) -> _Segments:
        """The segments that can be the nearest to any of the (non-empty) points."""
        near = self._near_index(x, y)
        return self._segments if near is None else self._segments.subset(near)

    def _near_index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """The indices of the segments that can be the nearest to any of the (non-empty)
        points, or None for all of them: each point lies within the half diagonal h of their
        box's middle m, so its nearest segment lies within d(m) + 2h of m (d(m): m's distance
        to its nearest one)."""
        if len(self._seg) <= 2:
            return None
        x0, y0, x1, y1 = x.min(), y.min(), x.max(), y.max()
        each = self._segments.each((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        reach = float(each.min()) + math.hypot(x1 - x0, y1 - y0) + 1e-9
        near = np.flatnonzero(each <= reach)
        return None if len(near) == len(self._seg) else near

    def distance_parts(self, parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """:meth:`distance` of each of several sets of points (x, y arrays, flattened),
        measured together: once for all the sets with the same near segments (a point's
        distance does not depend on the others measured with it)."""
        x, y, ends = _joined(parts)
        d = np.full(x.size, np.inf)
        starts = np.r_[0, ends[:-1]]
        filled = ends > starts
        if len(self._seg) == 0 or not filled.any():
            return np.split(d, ends[:-1])
        if len(self._seg) <= 2:
            d[:] = self._segments.distance(x, y)
            return np.split(d, ends[:-1])
        # Each set's near segments (as _near_index), for all the sets at once.
        first = starts[filled]
        x0, x1 = np.minimum.reduceat(x, first), np.maximum.reduceat(x, first)
        y0, y1 = np.minimum.reduceat(y, first), np.maximum.reduceat(y, first)
        each = self._segments.each_many((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        reach = each.min(axis=1) + np.hypot(x1 - x0, y1 - y0) + 1e-9
        near = each <= reach[:, None]
        groups: dict[bytes, tuple[np.ndarray, list[np.ndarray]]] = {}
        for row, start, end in zip(near, first, ends[filled], strict=True):
            groups.setdefault(row.tobytes(), (row, []))[1].append(np.arange(start, end))
        for row, where in groups.values():
            index = np.concatenate(where)
            segments = self._segments if row.all() else self._segments.subset(np.flatnonzero(row))
            d[index] = segments.distance(x[index], y[index])
        return np.split(d, ends[:-1])

    def signed_parts(self, parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """:meth:`signed` of each of several sets of points, measured together (as
        :meth:`distance_parts`; the inside test once for all)."""
        x, y, ends = _joined(parts)
        d = np.concatenate(self.distance_parts(parts)) if x.size else np.zeros(0)
        columns = {np.shape(px)[1] if np.ndim(px) == 2 else -1 for px, _ in parts}
        if len(columns) == 1 and -1 not in columns:
            # Rows of points at successive poses, whatever set they belong to.
            (c,) = columns
            signed = self._sided(x.reshape(-1, c), y.reshape(-1, c), d.reshape(-1, c)).ravel()
        else:
            signed = np.where(shapely.contains_xy(self.region, x, y), d, -d)
        return np.split(signed, ends[:-1])

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of each point to the edge (inside or outside alike)."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        if x.size == 0 or len(self._seg) == 0:
            return np.full(x.size, np.inf)
        return self._near(x, y).distance(x, y)

    def signed_at(self, x: float, y: float) -> float:
        """The signed distance of one point to the edge (+ inside, − outside; to float
        rounding: for bounds)."""
        if len(self._seg) == 0:
            return -math.inf
        d = float(self._segments.each(x, y).min())
        return d if bool(shapely.contains_xy(self.region, x, y)) else -d

    def signed(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance of each point to the edge: + inside the region, − outside
        (flattened; rows of 2-D arrays are taken as the points at successive poses)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        d = self.distance(x, y)
        if x.ndim == 2 and x.size:
            return self._sided(x, y, d.reshape(x.shape)).ravel()
        x, y = x.ravel(), y.ravel()
        return np.where(shapely.contains_xy(self.region, x, y), d, -d)

    def _sided(self, x: np.ndarray, y: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The distances ``d`` of points (rows × columns) signed: + inside, − outside. A point
        nearer to the one above it in its column than that one's distance to the edge lies on
        the same side (no edge in between): only the others are tested."""
        rows, columns = x.shape
        linked = d[:-1] > np.hypot(x[1:] - x[:-1], y[1:] - y[:-1]) + _SIDE_SLACK_M
        tested = np.ones((rows, columns), dtype=bool)
        tested[1:] = ~linked
        inside = np.zeros((rows, columns), dtype=bool)
        inside[tested] = shapely.contains_xy(self.region, x[tested], y[tested])
        # Each point is on the side of the last tested one above it in its column.
        last = np.where(tested, np.arange(rows)[:, None], 0)
        np.maximum.accumulate(last, axis=0, out=last)
        inside = inside[last, np.arange(columns)]
        return np.where(inside, d, -d)
