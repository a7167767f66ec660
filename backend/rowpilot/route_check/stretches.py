"""The route check's stretches: a pass swept into a :class:`~rowpilot.route_check.fit.Stretch`
(a straight one exactly, as the convex hull of its contour at both ends; a curved one sampled
along its waypoints), and the straight passes and the generated turns each swept all at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from rowpilot.geometry import polyline
from rowpilot.planning import route
from rowpilot.planning.mission import PassLine
from rowpilot.planning.turn_choice import HeadlandTurn
from rowpilot.route_check.fit import Stretch
from rowpilot.route_check.sweep import _ring, _Sweep

#: Poses of a curved pass are taken along it at most this far apart (then swept as a turn's).
_PASS_STEP_M = 0.25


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
