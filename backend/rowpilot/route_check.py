"""The route check (issue 13): does the whole route fit the robot, before the start?

The robot's contour is swept along the route as the robot will drive it — every pass, and
every headland turn exactly as FollowHeadlandPath generates it (the same generator, the same
limits for the speed, from the pose where it generates it) — and widened by the tracking error
expected on that stretch (``planning.route.TRACKING_ALLOWANCE_M``). It must stay where
StopOutsideField lets the robot be: the main field and its headlands, grown by the boundary
margin, less the no-go zones (``planning.route.allowed_region``).

Why here, next to ``navigator.py``, and not in ``planning/``: the turns must be the behaviour's
own (``behaviours.follow_headland_path.turn_after_pass``; its ``auto`` generator chooses the turn
type per turn), and ``planning`` sits below ``behaviours`` — it may not import them. The
navigator is the first level that composes behaviours over a mission; the route check is a pure
function at that level (plain data in, plain data out), used by the CLI and the API, which gate
a run on it. The headless ``Simulation`` does not gate: it drives what it is given.

What is swept:

- a pass: the robot middle from where it begins the pass (the start pose, or where the turn
  before ended) to where it generates the turn at its end (``ideal_turn_start``), or, on the
  last pass, to where it stands after the hoe has left the main field (``|hoe_x|`` and
  ``STOPPING_M`` past the pass end). A straight pass is exact: the area the convex contour
  covers is the convex hull of the contour at both ends. A curved pass is sampled along its
  waypoints, heading along the tangent.
- a turn: the robot's poses along the generated turn (``HeadlandTurn.poses``: a four-wheel-
  steered turn's heading need not follow the path's tangent), StopOutsideField's eight contour
  points at poses interpolated so that no point moves more than 0.3 m from one to the next,
  then every 2 cm in the intervals that could hide less than the least sampled: to 1 cm.

Passes beyond the plan (a first turn towards the outside) are swept like any other — they lie
outside: misfits. Once one lies wholly outside, the rest lie further out still: they are named
(``RouteFit.unchecked``), not swept one by one.

Cost (``bench/bench_route.py``): the turns are generated one by one, as the robot would, then
the straight passes and the turns are each swept all at once, a few numpy and shapely calls for
the whole route. The numbers are those of sweeping each stretch alone, every point against
every edge segment (``tests/test_route_check.py`` holds them to it): a point's clearance does
not depend on the others measured with it, so only the edge segments near each turn are
measured; a point nearer to its neighbour at the pose before than that one is to the edge lies
on its side (``RegionEdges.signed``); and a refined point is measured only where its bound (its
interval's samples less the station moved) could reach the least sampled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from rowpilot.behaviours.follow_headland_path import (
    Generator,
    HeadlandParams,
    HeadlandTurn,
    ideal_turn_start,
    turn_after_pass,
)
from rowpilot.geometry import polyline
from rowpilot.planning import headland, route
from rowpilot.planning.mission import Mission, PassLine
from rowpilot.vehicle.params import VehicleParams

StretchKind = Literal["pass", "turn"]

#: How far the robot rolls on after the mission is complete (the hoe left the main field at the
#: last pass's end) before it stands: the drive's deceleration at up to 1 m/s, with room.
STOPPING_M = 0.5
#: The swept outline for the console is simplified to this tolerance ...
OUTLINE_TOLERANCE_M = 0.05
#: ... from the contour at poses this far apart (the motion of its corners).
_OUTLINE_STEP_M = 0.2
#: Poses of a curved pass are taken along it at most this far apart (then swept as a turn's).
_PASS_STEP_M = 0.25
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


@dataclass(frozen=True, slots=True)
class Stretch:
    """One pass or one turn of the route and how it fits.

    Attributes:
        kind: ``pass`` or ``turn``.
        index: the pass's index in driving order (0-based); for a turn, the pass it follows.
        turn_type: a turn's type as generated (``paper``, ``smooth``, ``transit``, ...); None
            for a pass.
        headland: the headland a turn is driven in (1-based, as users count); None for a pass.
        clearance_m: the smallest clearance of the contour widened by the allowance: positive
            is room left, negative how far it falls short. ``-inf`` when the turn cannot be
            built.
        contour_clearance_m: the same for the bare contour (negative: how far it sticks out).
        at: where the worst point is (field frame, m).
        along_m: how far the robot middle has come along the stretch when it is there.
        allowance_m: the tracking error allowed for (``route.TRACKING_ALLOWANCE_M``).
        length_m: the robot middle's travel over the stretch.
        time_s: how long the stretch takes at the speed.
        depth_m: for a turn, how far the contour reaches past the main field; None for a pass.
        outline: the area the contour sweeps, one ring simplified to ``OUTLINE_TOLERANCE_M``
            (empty unless asked for).
        problem: why the turn cannot be built, or None.
    """

    kind: StretchKind
    index: int
    turn_type: str | None
    headland: int | None
    clearance_m: float
    contour_clearance_m: float
    at: tuple[float, float]
    along_m: float
    allowance_m: float
    length_m: float
    time_s: float
    depth_m: float | None = None
    outline: tuple[tuple[float, float], ...] = ()
    problem: str | None = None

    @property
    def label(self) -> str:
        """``pass 3``, ``turn 15``: 1-based, as users count (turn k follows pass k)."""
        return f"{self.kind} {self.index + 1}"

    @property
    def fits(self) -> bool:
        """Whether the widened contour stays where the robot may be."""
        return self.problem is None and self.clearance_m >= 0.0

    def shortfall(self) -> str:
        """What is wrong with a stretch that does not fit, in words with its place."""
        if self.problem is not None:
            return f"{self.label} cannot be built: {self.problem}"
        where = f"at ({self.at[0]:.2f}, {self.at[1]:.2f})"
        short = -self.clearance_m
        if self.contour_clearance_m < 0.0:
            return (
                f"{self.label} sticks out {-self.contour_clearance_m:.2f} m {where} "
                f"({short:.2f} m with its {self.allowance_m:.2f} m tracking allowance)"
            )
        return (
            f"{self.label} clears only {self.contour_clearance_m:.2f} m {where} "
            f"({short:.2f} m short of its {self.allowance_m:.2f} m tracking allowance)"
        )

    def to_json(self) -> dict[str, Any]:
        """JSON-ready form (as ``GET /api/fields/{id}/route`` gives each stretch)."""
        return {
            "kind": self.kind,
            "index": self.index,
            "label": self.label,
            "turn_type": self.turn_type,
            "headland": self.headland,
            "clearance_m": _finite(self.clearance_m),
            "contour_clearance_m": _finite(self.contour_clearance_m),
            "at": list(self.at),
            "along_m": self.along_m,
            "allowance_m": self.allowance_m,
            "length_m": self.length_m,
            "time_s": self.time_s,
            "depth_m": self.depth_m,
            "fits": self.fits,
            "problem": self.problem,
            "words": None if self.fits else self.shortfall(),
            "outline": [list(p) for p in self.outline],
        }

    def line(self) -> str:
        """One line for ``rowpilot field check``."""
        name = self.label
        if self.kind == "turn":
            what = self.turn_type or "no turn"
            name += f" ({what}, headland {self.headland})"
        if self.problem is not None:
            return f"  {name}: cannot be built: {self.problem}"
        out = (
            f"  {name}: clearance {self.clearance_m:.2f} m at {self.along_m:.1f} m along, "
            f"{self.length_m:.1f} m long, {self.time_s:.0f} s"
        )
        if self.depth_m is not None:
            out += f", {self.depth_m:.1f} m deep"
        return out if self.fits else out + ", does not fit"


@dataclass(frozen=True, slots=True)
class RouteFit:
    """The route check's answer: every stretch in driving order.

    Attributes:
        stretches: pass 1, turn 1, pass 2, ... in driving order.
        margin_m: the boundary margin the allowed region was grown by.
        generator: the headland turn generator checked.
        speed_mps: the speed the turns were generated for and the times are at.
        unchecked: the passes (first, last; 0-based) beyond the plan that were not swept one by
            one, and the turns to them: they follow a pass beyond the plan that lies wholly
            outside where the robot may be, further out still; None when all were swept.
    """

    stretches: tuple[Stretch, ...]
    margin_m: float
    generator: str
    speed_mps: float
    unchecked: tuple[int, int] | None = None

    @property
    def fits(self) -> bool:
        """Whether every stretch fits."""
        return self.unchecked is None and all(s.fits for s in self.stretches)

    @property
    def misfits(self) -> tuple[Stretch, ...]:
        """The stretches that do not fit, in driving order."""
        return tuple(s for s in self.stretches if not s.fits)

    @property
    def smallest_index(self) -> int:
        """The index in ``stretches`` of the one with the least clearance (the first of
        equals)."""
        return min(range(len(self.stretches)), key=lambda i: self.stretches[i].clearance_m)

    @property
    def smallest(self) -> Stretch:
        """The stretch with the least clearance."""
        return self.stretches[self.smallest_index]

    def shortfall(self) -> str:
        """Every misfit's words, in driving order, ``; ``-separated (empty when it fits)."""
        words = [s.shortfall() for s in self.misfits]
        if self.unchecked is not None:
            first, last = self.unchecked
            which = f"pass {first + 1}" if first == last else f"passes {first + 1}–{last + 1}"
            words.append(f"{which} beyond the plan, further out still, not swept one by one")
        return "; ".join(words)

    def route_line(self) -> str:
        """``route: fits, smallest clearance 0.21 m at turn 15``, or ``route: does not fit:``
        and every misfit."""
        if self.fits:
            s = self.smallest
            return f"route: fits, smallest clearance {s.clearance_m:.2f} m at {s.label}"
        return f"route: does not fit: {self.shortfall()}"

    def lines(self) -> list[str]:
        """A line per stretch, then the ``route:`` line."""
        return [*(s.line() for s in self.stretches), self.route_line()]

    def to_json(self) -> dict[str, Any]:
        """JSON-ready form (``rowpilot field check --json``'s ``route``)."""
        return {
            "fits": self.fits,
            "line": self.route_line(),
            "margin_m": self.margin_m,
            "generator": self.generator,
            "speed_mps": self.speed_mps,
            "smallest": self.smallest_index,
            "misfits": [i for i, s in enumerate(self.stretches) if not s.fits],
            "unchecked_passes": list(self.unchecked) if self.unchecked is not None else None,
            "stretches": [s.to_json() for s in self.stretches],
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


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


def _stations(path: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]


def _pass_stretch(
    line: PassLine,
    begin: tuple[float, float],
    end: tuple[float, float],
    extra_m: float,
    sweep: _Sweep,
    speed_mps: float,
    outlines: bool,
) -> tuple[Stretch, bool]:
    """Pass ``line`` from where the robot middle begins it to where it ends it (``extra_m``
    past the pass end on the last pass), and whether its sweep lies wholly outside the region
    (a straight pass; a curved one is never said to)."""
    if line.curved:
        path = list(line.waypoints)
        if extra_m > 0.0:
            path = polyline.extended(path, extra_m)
        s0 = polyline.station_of(path, *begin)
        s1 = polyline.length_m(path) if extra_m > 0.0 else polyline.station_of(path, *end)
        s1 = max(s1, s0)
        xy = np.asarray(path, dtype=float)
        st = _stations(xy)
        n = max(2, math.ceil((s1 - s0) / _PASS_STEP_M) + 1)
        s = np.linspace(s0, s1, n)
        # The heading along the curve's tangent: at each waypoint the direction from the one
        # before to the one after, in between interpolated (not the chords' steps).
        vertex_heading = np.unwrap(route.tangent_headings(xy))
        poses = np.column_stack([np.interp(s, st, c) for c in (*xy.T, vertex_heading)])
        value, at, where, _ = sweep.poses(poses)
        length = float(s1 - s0)
        along = float(np.interp(where, np.arange(n), s - s0))
        ring = sweep.outline(poses) if outlines else ()
        outside = False
    else:
        h = line.heading_rad
        ux, uy = math.cos(h), math.sin(h)
        sx, sy = line.start
        a0 = (begin[0] - sx) * ux + (begin[1] - sy) * uy
        a1 = max(a0, (end[0] - sx) * ux + (end[1] - sy) * uy + extra_m)
        poses = np.array([[sx + a0 * ux, sy + a0 * uy, h], [sx + a1 * ux, sy + a1 * uy, h]])
        px, py = sweep.contour_xy(poses)
        swept = shapely.convex_hull(shapely.multipoints(np.column_stack([px.ravel(), py.ravel()])))
        value, at = sweep.area(swept)
        length = a1 - a0
        along = min(max((at[0] - sx) * ux + (at[1] - sy) * uy - a0, 0.0), length)
        ring = _ring(swept) if outlines else ()
        outside = not sweep.region.intersects(swept)
    return _pass_record(line.index, value, at, along, length, speed_mps, ring), outside


def _pass_record(
    index: int,
    value: float,
    at: tuple[float, float],
    along_m: float,
    length_m: float,
    speed_mps: float,
    outline: tuple[tuple[float, float], ...],
) -> Stretch:
    """A pass's stretch: its bare contour's clearance ``value`` less the pass allowance."""
    allowance = route.TRACKING_ALLOWANCE_M["pass"]
    return Stretch(
        kind="pass",
        index=index,
        turn_type=None,
        headland=None,
        clearance_m=value - allowance,
        contour_clearance_m=value,
        at=at,
        along_m=along_m,
        allowance_m=allowance,
        length_m=length_m,
        time_s=length_m / speed_mps,
        outline=outline,
    )


@dataclass(frozen=True, slots=True)
class _PassRun:
    """A straight pass to sweep, as :func:`_pass_stretch` takes it."""

    line: PassLine
    begin: tuple[float, float]
    end: tuple[float, float]
    extra_m: float


def _pass_stretches(
    runs: list[_PassRun], sweep: _Sweep, speed_mps: float, outlines: bool
) -> list[Stretch]:
    """:func:`_pass_stretch` of straight passes, all at once: the contours, their hulls and
    the tests of the hulls against the region each in one call for all (the same
    computations, pass by pass)."""
    if not runs:
        return []
    spans = []
    poses = np.empty((2 * len(runs), 3))
    for i, run in enumerate(runs):
        line = run.line
        h = line.heading_rad
        ux, uy = math.cos(h), math.sin(h)
        sx, sy = line.start
        a0 = (run.begin[0] - sx) * ux + (run.begin[1] - sy) * uy
        a1 = max(a0, (run.end[0] - sx) * ux + (run.end[1] - sy) * uy + run.extra_m)
        poses[2 * i : 2 * i + 2] = [
            [sx + a0 * ux, sy + a0 * uy, h],
            [sx + a1 * ux, sy + a1 * uy, h],
        ]
        spans.append((ux, uy, sx, sy, a0, a1))
    px, py = sweep.contour_xy(poses)
    per_run = 2 * px.shape[1]
    points = shapely.multipoints(
        np.column_stack([px.ravel(), py.ravel()]),
        indices=np.repeat(np.arange(len(runs)), per_run),
    )
    hulls = shapely.convex_hull(points)
    inside = shapely.contains(sweep.region, hulls)
    near = np.flatnonzero(inside)
    lines = shapely.shortest_line(hulls[near], sweep.edge)
    firsts = shapely.get_coordinates(lines)[::2]
    distances = shapely.distance(hulls[near], sweep.edge)
    found = {
        int(i): (float(d), (float(x), float(y)))
        for i, d, (x, y) in zip(near, distances, firsts, strict=True)
    }
    out = []
    for i, (run, (ux, uy, sx, sy, a0, a1), swept) in enumerate(
        zip(runs, spans, hulls, strict=True)
    ):
        value, at = found[i] if i in found else sweep.area(swept)
        length = a1 - a0
        along = min(max((at[0] - sx) * ux + (at[1] - sy) * uy - a0, 0.0), length)
        ring = _ring(swept) if outlines else ()
        out.append(_pass_record(run.line.index, value, at, along, length, speed_mps, ring))
    return out


@dataclass(frozen=True, slots=True)
class _Generated:
    """A turn generated after pass ``k`` (from ``line``): its poses and time, asked for as it
    is generated (a spin turn's are worked out then already)."""

    k: int
    line: PassLine
    turn: HeadlandTurn
    poses: np.ndarray
    time_s: float


def _turn_stretches(turns: list[_Generated], sweep: _Sweep, outlines: bool) -> list[Stretch]:
    """The turns swept, all at once."""
    if not turns:
        return []
    swept = sweep.many([g.poses for g in turns])
    depths = sweep.depths([points for *_, points in swept])
    out = []
    for g, (value, at, where, _), depth in zip(turns, swept, depths, strict=True):
        k, line, turn, p = g.k, g.line, g.turn, g.poses
        allowance = route.TRACKING_ALLOWANCE_M.get(turn.kind, route.TURN_TRACKING_ALLOWANCE_M)
        st = _stations(p[:, :2])
        out.append(
            Stretch(
                kind="turn",
                index=k,
                turn_type=turn.kind,
                headland=line.end_headland + 1,
                clearance_m=value - allowance,
                contour_clearance_m=value,
                at=at,
                along_m=float(np.interp(where, np.arange(len(st)), st)),
                allowance_m=allowance,
                length_m=turn.length_m,
                time_s=g.time_s,
                depth_m=depth,
                outline=sweep.outline(p) if outlines else (),
            )
        )
    return out


def _pass_end(
    mission: Mission, line: PassLine, params: HeadlandParams
) -> tuple[tuple[float, float], float]:
    """Where the robot generates the turn at the end of the mission's current pass, and its
    heading there; on a pass that does not cross the boundary ahead (beyond the plan), at
    ``generate_within_m`` before the pass's end."""
    got = ideal_turn_start(line, mission.boundary_ahead(), params)
    if got is not None:
        return got
    h = line.end_heading_rad
    back = params.generate_within_m
    return (line.end[0] - back * math.cos(h), line.end[1] - back * math.sin(h)), h


def check_route(
    mission: Mission,
    vehicle: VehicleParams | None = None,
    generator: Generator = "auto",
    speed_mps: float | None = None,
    *,
    outlines: bool = False,
    turns: int | None = None,
    params: HeadlandParams | None = None,
) -> RouteFit:
    """Sweep the robot's contour along the whole route of a mission (see the module's words).

    Args:
        mission: the run's mission (``Mission.for_run``); its field's settings give the margin.
        vehicle: the robot (default: the paper's).
        generator: the headland turn generator the run uses (``auto``: per turn, as the robot
            chooses).
        speed_mps: the run's speed (default: the field's): the smooth turn's limits and the
            times.
        outlines: also give each stretch's swept outline (for the console; slower).
        turns: check only the route up to and including this many turns (the first-turn
            preview: 1); default: all of it.
        params: FollowHeadlandPath's settings (default: its defaults, ``generator`` as given).

    Returns:
        Every pass and turn in driving order and how each fits.
    """
    v = vehicle or VehicleParams()
    speed = speed_mps if speed_mps is not None else mission.field.settings.speed_mps
    p = dataclasses.replace(params or HeadlandParams(), generator=generator)
    limits = headland.turn_limits(v, speed)
    # One private copy, its current pass moved along the route: the allowed region it caches is
    # built once (dataclasses.replace per turn would build it again for every turn).
    m = dataclasses.replace(mission, current=0, completed=0)
    sweep = _Sweep(m, v)
    start = m.start_pose(v)
    begin = (start.x, start.y)
    out: list[Stretch | _PassRun | None] = []
    # The straight passes and the turns are swept together once all are generated (their
    # places in ``out`` held).
    generated: list[_Generated] = []
    last = m.pass_count - 1
    unchecked: tuple[int, int] | None = None
    for k in range(m.pass_count):
        m.current = k
        line = m.line(k)
        if k == last:
            stop = abs(v.hoe_x_m) + STOPPING_M
            if line.curved:
                out.append(_pass_stretch(line, begin, line.end, stop, sweep, speed, outlines)[0])
            else:
                out.append(_PassRun(line, begin, line.end, stop))
            break
        a, heading = _pass_end(m, line, p)
        outside = False
        if line.planned and not line.curved:
            out.append(_PassRun(line, begin, a, 0.0))
        else:
            stretch, outside = _pass_stretch(line, begin, a, 0.0, sweep, speed, outlines)
            out.append(stretch)
        if outside and not line.planned:
            # Beyond the plan the passes go on outwards one working width at a time: after one
            # wholly outside, the rest lie further out still — misfits all, not swept one by one.
            unchecked = (k + 1, last)
            break
        try:
            turn = turn_after_pass(m, a, heading, p, limits, v, speed)
        except ValueError as exc:
            out.append(_unbuilt(k, line, a, str(exc)))
            begin = m.line(k + 1).start
        else:
            out.append(None)
            poses = np.asarray(turn.poses(), dtype=float)
            generated.append(_Generated(k, line, turn, poses, turn.time_s(speed)))
            begin = (float(turn.path[-1][0]), float(turn.path[-1][1]))
        if turns is not None and k + 1 >= turns:
            break
    runs = [s for s in out if isinstance(s, _PassRun)]
    passes = iter(_pass_stretches(runs, sweep, speed, outlines))
    swept = iter(_turn_stretches(generated, sweep, outlines))
    stretches = tuple(
        next(swept) if s is None else next(passes) if isinstance(s, _PassRun) else s for s in out
    )
    return RouteFit(stretches, m.field.settings.margin_m, generator, speed, unchecked)


def _unbuilt(k: int, line: PassLine, a: tuple[float, float], problem: str) -> Stretch:
    return Stretch(
        kind="turn",
        index=k,
        turn_type=None,
        headland=line.end_headland + 1,
        clearance_m=-math.inf,
        contour_clearance_m=-math.inf,
        at=(float(a[0]), float(a[1])),
        along_m=0.0,
        allowance_m=0.0,
        length_m=0.0,
        time_s=0.0,
        problem=problem,
    )
