"""The route check's measuring: signed clearances of the robot's contour points and of swept
areas to the edge of where the robot may be (``planning.route.allowed_region``), the contour's
poses as a track interpolated so no point moves more than a step, refined where less than the
least sampled could hide, and the swept outline for the console.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from rowpilot.planning import route
from rowpilot.planning.mission import Mission
from rowpilot.vehicle.params import VehicleParams

#: The swept outline for the console is simplified to this tolerance ...
OUTLINE_TOLERANCE_M = 0.05
#: ... from the contour at poses this far apart (the motion of its corners).
_OUTLINE_STEP_M = 0.2
#: A turn's contour is first checked at poses this far apart (the motion of its corners) ...
_POSE_STEP_M = 0.3
#: ... then finely between the samples of at most this many intervals that could hide less ...
_REFINE_CANDIDATES = 4
#: ... a contour point moving at most this far from one to the next (so to 1 cm) ...
_FINE_STEP_M = 0.02
#: ... in at most this many steps each; a point there is measured unless its bound lies this
#: much above the least sampled (m: far more than float rounding).
_REFINE_STEPS_MAX = 200
_BOUND_SLACK_M = 1e-9
#: A part of a straight pass's sweep outside the allowed region is sampled this far apart ...
_COARSE_STEP_M = 0.1
#: ... then around this many of its farthest points ...
_AREA_CANDIDATES = 3
#: ... this finely ...
_OUTSIDE_STEP_M = 0.01
#: ... with at most this many points inside it at a time.
_OUTSIDE_GRID_POINTS = 2_000


class _Sweep:
    """Signed clearances of contour points and swept areas to the allowed region's edge."""

    def __init__(self, mission: Mission, vehicle: VehicleParams) -> None:
        self.region = mission.region
        self.edge = self.region.boundary
        shapely.prepare(self.edge)
        self.edges = route.RegionEdges(self.region)
        self.main = route.RegionEdges(mission.field.main)
        self.vehicle = vehicle
        # How far a contour point lies from the robot middle at most: its motion per radian.
        self.reach = float(np.hypot(*np.asarray(vehicle.contour, dtype=float).T).max())

    def signed(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance of points to the region's edge: + inside, − outside."""
        return self.edges.signed(x, y)

    def area(self, swept: BaseGeometry) -> tuple[float, tuple[float, float]]:
        """The signed clearance of a swept area and where: inside, its distance to the edge
        (exact); sticking out, the farthest any of its points lies outside (to ~1 cm)."""
        if self.region.contains(swept):
            line = shapely.shortest_line(swept, self.edge)
            x, y = line.coords[0]
            return float(shapely.distance(swept, self.edge)), (float(x), float(y))
        outside = swept.difference(self.region)
        # Coarse first (its edge, and a grid inside for a no-go zone within the sweep, whose
        # farthest point from the region lies inside it), then finely around the farthest.
        xy = _area_samples(outside, _COARSE_STEP_M)
        d = -self.signed(xy[:, 0], xy[:, 1])
        best = np.argsort(d)[::-1][:_AREA_CANDIDATES]
        fine = [xy[best]]
        for i in best:
            r = shapely.box(*(xy[i] - _COARSE_STEP_M), *(xy[i] + _COARSE_STEP_M))
            fine.append(_area_samples(outside.intersection(r), _OUTSIDE_STEP_M))
        pts = np.concatenate(fine)
        d = -self.signed(pts[:, 0], pts[:, 1])
        i = int(np.argmax(d))
        return -float(d[i]), (float(pts[i, 0]), float(pts[i, 1]))

    def contour_xy(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return route.contour_at_poses(poses, self.vehicle)

    def poses(
        self, poses: np.ndarray
    ) -> tuple[float, tuple[float, float], float, tuple[np.ndarray, np.ndarray]]:
        """The signed clearance of the contour points at poses: first at poses interpolated so
        that no contour point moves more than ``_POSE_STEP_M`` from one to the next (however far
        apart the poses given), then finely (``_FINE_STEP_M``) in the intervals between them
        that could hold less than the least sampled. Returns the clearance, where, the
        fractional index into ``poses`` there, and the coarse contour points."""
        return self.many([poses])[0]

    def many(
        self, poses: list[np.ndarray]
    ) -> list[tuple[float, tuple[float, float], float, tuple[np.ndarray, np.ndarray]]]:
        """:meth:`poses` of several stretches at once: their contour points measured together
        (a point's clearance does not depend on the others measured with it), a few calls for
        all the turns of a route rather than a few for each."""
        tracks = [_Track(p, self.reach) for p in poses]
        stations = [track.stations(_POSE_STEP_M) for track in tracks]
        coarse = self._measured([t.at(st) for t, st in zip(tracks, stations, strict=True)])
        refined = _refined(stations, [signed.min(axis=1) for *_, signed in coarse])
        # The stations' own points are measured already: only the refined ones are new.
        fx_all, fy_all = self.contour_xy(
            np.concatenate([t.at(new) for t, (new, _) in zip(tracks, refined, strict=True)])
        )
        cuts = np.cumsum([len(new) for new, _ in refined])[:-1]
        fine = list(zip(np.split(fx_all, cuts), np.split(fy_all, cuts), strict=True))
        fine_signed = self._refined_signed(stations, coarse, refined, fine)
        out = []
        for track, st, (new, _), (px, py, signed), (fx, fy), fs in zip(
            tracks, stations, refined, coarse, fine, fine_signed, strict=True
        ):
            allx, ally = np.concatenate([px, fx]), np.concatenate([py, fy])
            values = np.concatenate([signed, fs]).ravel()
            j = int(values.argmin())
            at = (float(allx.ravel()[j]), float(ally.ravel()[j]))
            row = j // allx.shape[1]
            where = (
                0.0
                if len(st) < 2
                else track.index(st[row] if row < len(st) else new[row - len(st)])
            )
            out.append((float(values[j]), at, where, (px, py)))
        return out

    def _refined_signed(
        self,
        stations: list[np.ndarray],
        coarse: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
        refined: list[tuple[np.ndarray, np.ndarray]],
        fine: list[tuple[np.ndarray, np.ndarray]],
    ) -> list[np.ndarray]:
        """The signed clearances of the contour points at the refined stations, +inf for those
        that cannot be less than their stretch's least sampled nor equal it: a contour point
        moves at most as far as the station from one station to another, so its clearance is
        at least each of its interval's samples' less that (only the others are measured); and
        it lies on the side of the sample before it when that is farther from the edge."""
        # All the stretches' refined points at once: each against its interval's samples.
        sizes = [len(st) for st in stations]
        first = np.cumsum(sizes) - sizes  # each stretch's first station, in all the stations
        cols = coarse[0][2].shape[1]
        signed = np.concatenate([c[2] for c in coarse]).reshape(-1, cols)
        at_all = np.concatenate(stations)
        least = np.repeat(
            [c[2].min() if c[2].size else np.inf for c in coarse], [len(n) for n, _ in refined]
        )
        new = np.concatenate([n for n, _ in refined])
        lo = np.concatenate([i for _, i in refined]).astype(int) + np.repeat(
            first, [len(n) for n, _ in refined]
        )
        before, after = signed[lo], signed[lo + 1]
        d_lo = np.broadcast_to((new - at_all[lo])[:, None], before.shape)
        d_hi = (at_all[lo + 1] - new)[:, None]
        keep_rows = np.maximum(before - d_lo, after - d_hi) <= least[:, None] + _BOUND_SLACK_M
        keep = keep_rows.ravel()
        x = np.concatenate([fx.ravel() for fx, _ in fine])
        y = np.concatenate([fy.ravel() for _, fy in fine])
        ends = np.cumsum([fx.size for fx, _ in fine])
        todo_parts = [
            (
                x[end - fx.size : end][keep[end - fx.size : end]],
                y[end - fx.size : end][keep[end - fx.size : end]],
            )
            for end, (fx, _) in zip(ends, fine, strict=True)
        ]
        d = np.concatenate(self.edges.distance_parts(todo_parts)) if keep.any() else np.zeros(0)
        before, moved = before.ravel()[keep], d_lo.ravel()[keep]
        inside = before > 0.0
        unknown = np.abs(before) <= moved + _BOUND_SLACK_M
        if unknown.any():
            inside[unknown] = shapely.contains_xy(self.region, x[keep][unknown], y[keep][unknown])
        values = np.full(x.size, np.inf)
        values[keep] = np.where(inside, d, -d)
        return [
            v.reshape(fx.shape)
            for v, (fx, _) in zip(np.split(values, ends[:-1]), fine, strict=True)
        ]

    def _measured(self, poses: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The contour points at each set of poses and their signed clearances (each an array
        of poses × contour points), all measured in one go."""
        px, py = self.contour_xy(np.concatenate(poses))
        cuts = np.cumsum([len(p) for p in poses])[:-1]
        xs, ys = np.split(px, cuts), np.split(py, cuts)
        signed = self.edges.signed_parts(list(zip(xs, ys, strict=True)))
        return [(x, y, s.reshape(x.shape)) for x, y, s in zip(xs, ys, signed, strict=True)]

    def depth(self, px: np.ndarray, py: np.ndarray) -> float:
        """How far contour points reach past the main field."""
        return self.depths([(px, py)])[0]

    def depths(self, points: list[tuple[np.ndarray, np.ndarray]]) -> list[float]:
        """:meth:`depth` of several sets of contour points at once (rows of the points at
        successive poses)."""
        signed = self.main.signed_parts(points)
        return [float(max(0.0, -s.min())) for s in signed]

    def outline(self, poses: np.ndarray) -> tuple[tuple[float, float], ...]:
        """The area the contour covers at poses (interpolated, a contour point moving at most
        ``_OUTLINE_STEP_M`` from one to the next), as one simplified ring."""
        track = _Track(poses, self.reach)
        px, py = self.contour_xy(track.at(track.stations(_OUTLINE_STEP_M)))
        rings = np.stack([px, py], axis=-1)
        return _ring(shapely.union_all(shapely.polygons(rings)))


class _Track:
    """Poses as a track: a station is how far a contour point has moved at most (translation,
    and rotation times the farthest contour point's distance), and poses in between are
    interpolated (the heading unwrapped)."""

    def __init__(self, poses: np.ndarray, reach_m: float) -> None:
        p = np.asarray(poses, dtype=float)
        self.poses = np.array(p[:, :3], dtype=float)
        turned = np.diff(self.poses[:, 2])
        if not (np.abs(turned) < math.pi).all():  # else np.unwrap would change nothing
            self.poses[:, 2] = np.unwrap(p[:, 2])
            turned = np.diff(self.poses[:, 2])
        moved = np.hypot(*np.diff(p[:, :2], axis=0).T) + np.abs(turned) * reach_m
        self.cum = np.concatenate([[0.0], np.cumsum(moved)])
        self.idx = np.arange(len(p), dtype=float)

    def stations(self, step_m: float) -> np.ndarray:
        """Stations every ``step_m`` from the first pose to the last (both included)."""
        end = float(self.cum[-1])
        return np.r_[np.arange(0.0, end, step_m), end] if end > 0.0 else np.zeros(1)

    def index(self, station: np.ndarray | float) -> float:
        """The fractional index of the given poses at a station."""
        return float(np.interp(station, self.cum, self.idx))

    def at(self, stations: np.ndarray) -> np.ndarray:
        """The poses (rows of x, y, heading) at stations."""
        t = np.interp(stations, self.cum, self.idx)
        return np.column_stack([np.interp(t, self.idx, self.poses[:, k]) for k in range(3)])


def _refined(
    stations: list[np.ndarray], per_pose: list[np.ndarray]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each stretch, the stations to sample finely between those of the intervals that
    could hold less than the least sampled (``per_pose``: the least clearance at each station),
    and the interval each lies in (its index in the stretch's ``stations``)."""
    # Between two samples a station apart no contour point moves more than that: the
    # clearance there is at least (a + b - step) / 2 for samples a and b. Refine, finely,
    # the intervals that could hold less than the least sampled (the lowest bounds first).
    chosen = []
    for st, pp in zip(stations, per_pose, strict=True):
        if len(st) < 2:
            chosen.append(np.zeros(0, dtype=int))
            continue
        bound = (pp[:-1] + pp[1:] - np.diff(st)) / 2.0
        order = np.argsort(bound)[:_REFINE_CANDIDATES]
        chosen.append(order[bound[order] < pp.min()])
    # Each interval every _FINE_STEP_M or a little less: np.linspace(lo, hi, n + 1) for all at
    # once (the same numbers: k · (hi - lo) / n + lo, the last hi).
    lo = np.concatenate([st[c] for st, c in zip(stations, chosen, strict=True)])
    hi = np.concatenate([st[c + 1] for st, c in zip(stations, chosen, strict=True)])
    n = np.minimum(_REFINE_STEPS_MAX, np.maximum(2, np.ceil((hi - lo) / _FINE_STEP_M))).astype(int)
    k = np.arange(int(n.sum() + n.size)) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
    step = np.repeat((hi - lo) / n, n + 1)
    fine = k * step + np.repeat(lo, n + 1)
    ends = np.cumsum(n + 1)
    fine[ends - 1] = hi
    interval = np.repeat(np.concatenate(chosen), n + 1)
    cuts = np.cumsum([(n[a:b] + 1).sum() for a, b in _runs([len(c) for c in chosen])])[:-1]
    return list(zip(np.split(fine, cuts), np.split(interval, cuts), strict=True))


def _runs(sizes: list[int]) -> list[tuple[int, int]]:
    """The (start, end) of consecutive runs of these sizes."""
    ends = np.cumsum(sizes)
    return [(int(e - n), int(e)) for e, n in zip(ends, sizes, strict=True)]


def _area_samples(area: BaseGeometry, step_m: float) -> np.ndarray:
    """Points of an area every ``step_m``: along its edge, and on a grid inside it (at most
    ``_OUTSIDE_GRID_POINTS``)."""
    parts = [shapely.get_coordinates(shapely.segmentize(area.boundary, step_m))]
    if area.area > 0.0:
        x0, y0, x1, y1 = area.bounds
        step = max(step_m, math.sqrt(area.area / _OUTSIDE_GRID_POINTS))
        grid = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step))
        gx, gy = grid[0].ravel(), grid[1].ravel()
        keep = shapely.contains_xy(area, gx, gy)
        parts.append(np.column_stack([gx[keep], gy[keep]]))
    pts = np.concatenate(parts)
    return pts if len(pts) else shapely.get_coordinates(area)


def _ring(geom: BaseGeometry) -> tuple[tuple[float, float], ...]:
    """The exterior of a (the largest) polygon, simplified, without the closing point."""
    polys = [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, Polygon)]
    if not polys:
        return ()
    poly = max(polys, key=lambda p: p.area).simplify(OUTLINE_TOLERANCE_M)
    return tuple((round(float(x), 3), round(float(y), 3)) for x, y in poly.exterior.coords[:-1])
