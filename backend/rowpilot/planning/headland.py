"""Headland paths: the paper's B-spline U-turn (§3.4) and the turns between curved passes.

Field frame: x east, y north, metres; headings in radians CCW from east. Every path is a list of
positions of the robot middle (exactly between the four wheels), driven from the first to the
last point.

The paper builds the turn from six points a–f (Fig. 3) and a quadratic uniform B-spline over
{b, c, f, e} (:func:`paper_headland_path`). Its curvature jumps (a quadratic B-spline is only
tangent-continuous), which a hydraulic steering with a finite rate and a delay cannot follow;
:func:`smooth_headland_path` builds a turn for the same start and end within limits derived
from the vehicle by :func:`turn_limits`.

Between curved passes, :func:`pass_ends` puts the same points on the passes' tangents — b and c
on the current pass's end tangent, e and f on the next pass's start tangent — and the turn
follows the passes themselves up to the boundary and back from it.

This module holds the paper's spline and the turns between curved passes; the rest of the
headland turn, one module per job, is re-exported here, so its names are imported from here:

* ``planning/headland_points.py`` — the construction points a–f (:func:`headland_points`) and
  where lines meet the boundary (:func:`distance_to_boundary`), below both paths (the smooth
  turn builds on them, and this module re-exports the smooth turn: no import cycle);
* ``planning/curvature.py`` — the steering's limits on a path (:func:`turn_limits`,
  :class:`TurnLimits`) and a path's curvature (:func:`path_curvature`);
* ``planning/smooth_turn.py`` — the continuous-curvature turn (:func:`smooth_headland_path`,
  :func:`smooth_headland`, :class:`SmoothPath`, :func:`smooth_length_floor`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from rowpilot.geometry import polyline
from rowpilot.planning.curvature import TurnLimits, path_curvature, turn_limits
from rowpilot.planning.headland_points import (
    HeadlandPoints,
    _crossing_nearest,
    distance_to_boundary,
    headland_points,
)
from rowpilot.planning.smooth_turn import (
    SmoothPath,
    smooth_headland,
    smooth_headland_path,
    smooth_length_floor,
)

__all__ = [
    "HeadlandPoints",
    "PassEnds",
    "SmoothPath",
    "TurnLimits",
    "curved_paper_headland_path",
    "curved_smooth_headland_path",
    "distance_to_boundary",
    "headland_points",
    "paper_headland_path",
    "pass_ends",
    "path_curvature",
    "quadratic_uniform_bspline",
    "smooth_headland",
    "smooth_headland_path",
    "smooth_length_floor",
    "turn_limits",
]

Point = tuple[float, float]


def quadratic_uniform_bspline(control: Sequence[Point], n: int = 157) -> list[Point]:
    """Sample a uniform (unclamped) quadratic B-spline.

    The curve over m control points has m − 2 segments; segment j runs from the midpoint of
    control[j], control[j+1] to the midpoint of control[j+1], control[j+2], tangent to the
    control polygon at both.

    Args:
        control: at least three control points.
        n: number of samples (≥ 2), uniform in the spline parameter.

    Returns:
        n points; the first is the midpoint of the first two control points, the last the
        midpoint of the last two.
    """
    m = len(control)
    if m < 3:
        raise ValueError("a quadratic B-spline needs at least three control points")
    if n < 2:
        raise ValueError("sample the spline at two or more points")
    segments = m - 2
    out: list[Point] = []
    for k in range(n):
        t = k * segments / (n - 1)
        j = min(int(t), segments - 1)
        u = t - j
        w0, w1, w2 = 0.5 * (1.0 - u) ** 2, 0.5 + u - u * u, 0.5 * u * u
        p0, p1, p2 = control[j], control[j + 1], control[j + 2]
        out.append(
            (
                w0 * p0[0] + w1 * p1[0] + w2 * p2[0],
                w0 * p0[1] + w1 * p1[1] + w2 * p2[1],
            )
        )
    return out


def paper_headland_path(p: HeadlandPoints, n: int = 157) -> list[Point]:
    """The paper's headland path: a, the B-spline over {b, c, f, e}, then d (§3.4).

    Args:
        p: construction points from :func:`headland_points`.
        n: number of spline samples (157 in the paper).

    Returns:
        n + 2 points from a to d; the robot ends heading opposite to where it started.
    """
    return [p.a, *quadratic_uniform_bspline([p.b, p.c, p.f, p.e], n), p.d]


# --- turns between curved passes ----------------------------------------------------------------

#: Joined path pieces drop a point this close to the one before it.
_JOIN_TOL_M = 0.01


@dataclass(frozen=True, slots=True)
class PassEnds:
    """Where a turn between two curved passes leaves the one and joins the other.

    Attributes:
        points: the construction points a–f (§3.4, Fig. 3) on the passes' tangents: b and c on
            the current pass's end tangent, ``overshoot_m`` and ``extension_m`` more past where
            it crosses the boundary; e and f likewise on the next pass's start tangent, continued
            back into the headland; d on the next pass beside a.
        foot: a's nearest point on the current pass.
        lead_in: the current pass's waypoints after the foot, up to its end.
        lead_out: the next pass's waypoints from its start up to (not including) d.
    """

    points: HeadlandPoints
    foot: Point
    lead_in: list[Point]
    lead_out: list[Point]


def _unit(p: Point, q: Point) -> Point:
    d = math.dist(p, q)
    return ((q[0] - p[0]) / d, (q[1] - p[1]) / d)


def pass_ends(
    a: Point,
    path: Sequence[Point],
    next_path: Sequence[Point],
    boundary: Sequence[Point],
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> PassEnds:
    """The construction points of a turn from a curved pass to the next (§3.4 on tangents).

    The paper builds b, c on the robot's heading and d, e, f one working width beside it; a
    curved pass has no single heading, so its end tangent (the last segment, which FollowPath
    continues into the headland) takes the place of the heading for b and c, and the next
    pass's start tangent (the line the robot comes back along) for e and f. d is the next
    pass's point nearest to a's foot on the current pass: one working width beside it.

    Args:
        a: the robot middle where the turn starts (field frame, m).
        path: the current pass, start to end (ending on the boundary ahead).
        next_path: the next pass, start (on the same boundary) to end.
        boundary: the main-field/headland boundary, as for :func:`headland_points`.
        overshoot_m, extension_m: as for :func:`headland_points`.

    Raises:
        ValueError: a tangent parallel to the boundary.
    """
    end, start = path[-1], next_path[0]
    u = _unit(path[-2], path[-1])
    v = _unit(next_path[1], next_path[0])  # from the next pass's start back into the headland
    tb = _crossing_nearest(end, u, boundary, "the end of the pass") + overshoot_m
    te = _crossing_nearest(start, v, boundary, "the start of the next pass") + overshoot_m
    b = (end[0] + tb * u[0], end[1] + tb * u[1])
    c = (b[0] + extension_m * u[0], b[1] + extension_m * u[1])
    e = (start[0] + te * v[0], start[1] + te * v[1])
    f = (e[0] + extension_m * v[0], e[1] + extension_m * v[1])
    s_a = polyline.station_of(path, a[0], a[1])
    foot = polyline.point_at(path, s_a)
    s_d = polyline.station_of(next_path, foot[0], foot[1])
    d = polyline.point_at(next_path, s_d)
    return PassEnds(
        points=HeadlandPoints(a=a, b=b, c=c, d=d, e=e, f=f),
        foot=foot,
        lead_in=polyline.between(path, s_a, math.inf),
        lead_out=polyline.between(next_path, -math.inf, s_d),
    )


def _joined(*pieces: Sequence[Point]) -> list[Point]:
    return polyline.without_repeats([p for piece in pieces for p in piece], _JOIN_TOL_M)


def curved_paper_headland_path(ends: PassEnds, n: int = 157) -> list[Point]:
    """The paper's headland path between curved passes: a, along the current pass to its end,
    the B-spline over {b, c, f, e}, back to the next pass's start and along it to d."""
    p = ends.points
    spline = quadratic_uniform_bspline([p.b, p.c, p.f, p.e], n)
    return _joined([p.a], ends.lead_in, spline, ends.lead_out, [p.d])


def curved_smooth_headland_path(
    ends: PassEnds,
    boundary: Sequence[Point],
    working_width_m: float,
    turn: Literal["left", "right"],
    limits: TurnLimits,
    step_m: float = 0.05,
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> list[Point]:
    """The continuous-curvature turn between curved passes, from a's foot to d.

    :func:`smooth_headland_path` is built on the current pass's end tangent (from the point as
    far before the pass end along it as the foot is along the pass) and kept where it lies in
    the headland, past the pass end on the way out and past the next pass's start on the way
    back; the passes themselves lead in and out.
    """
    p = ends.points
    end = ends.lead_in[-1] if ends.lead_in else ends.foot
    start = ends.lead_out[0] if ends.lead_out else p.d
    u = _unit(p.b, p.c)
    heading = math.atan2(u[1], u[0])
    back = polyline.length_m([ends.foot, *ends.lead_in]) if ends.lead_in else 0.0
    a_virtual = (end[0] - back * u[0], end[1] - back * u[1])
    turn_path = smooth_headland_path(
        a_virtual,
        heading,
        boundary,
        working_width_m,
        turn,
        limits,
        step_m=step_m,
        overshoot_m=overshoot_m,
        extension_m=extension_m,
    )
    depth = [(x - end[0]) * u[0] + (y - end[1]) * u[1] for x, y in turn_path]
    apex = max(range(len(depth)), key=depth.__getitem__)
    back_depth = (start[0] - end[0]) * u[0] + (start[1] - end[1]) * u[1]
    kept = [
        q
        for i, q in enumerate(turn_path)
        if (depth[i] > 0.0 if i <= apex else depth[i] > back_depth)
    ]
    return _joined([ends.foot], ends.lead_in, kept, ends.lead_out, [p.d])
