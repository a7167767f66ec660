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
        signed = region.signed(x, y)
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


#: An edge of at most this many segments is measured whole, without looking up the near ones.
_ALL_SEGMENTS = 4


class RegionEdges:
    """Distances from many points to a region's edge at once, for points near a small part of
    a large region (the contour along one turn): only the edge's segments near the points are
    measured, exactly, in numpy (an STR tree finds them)."""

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
        self._tree = shapely.STRtree(shapely.linestrings(self._seg.reshape(-1, 2, 2)))

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of each point to the edge (inside or outside alike)."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        if x.size == 0 or len(self._seg) == 0:
            return np.full(x.size, np.inf)
        if len(self._seg) <= _ALL_SEGMENTS:
            return _segment_distance(x, y, self._seg)
        x0, y0, x1, y1 = x.min(), y.min(), x.max(), y.max()
        # Every point lies within the box's half diagonal of its middle, so its nearest
        # segment within that and the middle's distance: the segments that near the box.
        middle = _segment_distance(
            np.array([(x0 + x1) / 2.0]), np.array([(y0 + y1) / 2.0]), self._seg
        )
        reach = float(middle[0]) + math.hypot(x1 - x0, y1 - y0) / 2.0 + 1e-9
        near = self._tree.query(shapely.box(x0 - reach, y0 - reach, x1 + reach, y1 + reach))
        return _segment_distance(x, y, self._seg[near] if near.size else self._seg)

    def signed(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance of each point to the edge: + inside the region, − outside."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        d = self.distance(x, y)
        return np.where(shapely.contains_xy(self.region, x, y), d, -d)


def _segment_distance(x: np.ndarray, y: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """The distance of each point to the nearest of the segments (rows x0, y0, x1, y1)."""
    out = np.empty(x.size)
    step = max(1, 4_000_000 // max(len(seg), 1))  # bounded memory: points × segments a chunk
    x0, y0 = seg[:, 0], seg[:, 1]
    dx, dy = seg[:, 2] - x0, seg[:, 3] - y0
    length2 = np.where(dx * dx + dy * dy > 0.0, dx * dx + dy * dy, 1.0)
    for i in range(0, x.size, step):
        px = x[i : i + step, None] - x0
        py = y[i : i + step, None] - y0
        t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0)
        out[i : i + step] = np.sqrt(((px - t * dx) ** 2 + (py - t * dy) ** 2).min(axis=1))
    return out
