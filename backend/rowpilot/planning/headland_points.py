"""The paper's construction points a–f of a headland turn (§3.4, Fig. 3), and where lines meet
the main-field/headland boundary: the geometry every headland path (``planning/headland.py``,
``planning/smooth_turn.py``) is built on.

Field frame: x east, y north, metres; headings in radians CCW from east. The boundary is a
polyline whose first and last segments count as extended infinitely.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class HeadlandPoints:
    """The six construction points of the paper's headland path (§3.4, Fig. 3).

    Attributes:
        a: the robot middle where the path starts.
        b: on the current pass line, ``overshoot_m`` past the main-field/headland boundary.
        c: ``extension_m`` beyond b.
        d: a offset by one working width to the turn side: the start of the next pass line.
        e: on the next pass line, ``overshoot_m`` past the boundary.
        f: ``extension_m`` beyond e.
    """

    a: Point
    b: Point
    c: Point
    d: Point
    e: Point
    f: Point


def _side(turn: Literal["left", "right"]) -> float:
    if turn == "left":
        return 1.0
    if turn == "right":
        return -1.0
    raise ValueError(f"turn must be 'left' or 'right', not {turn!r}")


def _line_crossings(origin: Point, direction: Point, boundary: Sequence[Point]) -> list[float]:
    """Distances t along ``direction`` (a unit vector) at which the line origin + t·direction
    meets the polyline, whose first and last segments are extended infinitely."""
    n = len(boundary)
    ox, oy = origin
    dx, dy = direction
    out: list[float] = []
    for i in range(n - 1):
        (px, py), (qx, qy) = boundary[i], boundary[i + 1]
        ex, ey = qx - px, qy - py
        den = dx * ey - dy * ex
        if abs(den) < 1e-12 * max(1.0, math.hypot(ex, ey)):
            continue  # parallel to this segment
        rx, ry = px - ox, py - oy
        t = (rx * ey - ry * ex) / den
        u = (rx * dy - ry * dx) / den
        lo = -math.inf if i == 0 else 0.0
        hi = math.inf if i == n - 2 else 1.0
        if lo - 1e-12 <= u <= hi + 1e-12:
            out.append(t)
    return out


def _line_crossings_many(
    origins: np.ndarray, direction: Point, boundary: Sequence[Point]
) -> np.ndarray:
    """:func:`_line_crossings` for many origins at once: an (origins, boundary segments) array
    of the distances t, NaN where the line does not meet that segment."""
    b = np.asarray(boundary, dtype=float)
    p, q = b[:-1], b[1:]
    e = q - p
    dx, dy = direction
    den = dx * e[:, 1] - dy * e[:, 0]
    scale = np.maximum(1.0, np.hypot(e[:, 0], e[:, 1]))
    parallel = np.abs(den) < 1e-12 * scale
    den = np.where(parallel, 1.0, den)
    rx = p[None, :, 0] - origins[:, None, 0]
    ry = p[None, :, 1] - origins[:, None, 1]
    t = (rx * e[:, 1] - ry * e[:, 0]) / den
    u = (rx * dy - ry * dx) / den
    m = len(e)
    lo = np.where(np.arange(m) == 0, -np.inf, 0.0)
    hi = np.where(np.arange(m) == m - 1, np.inf, 1.0)
    ok = ~parallel & (u >= lo - 1e-12) & (u <= hi + 1e-12)
    return np.where(ok, t, np.nan)


def _crossing_ahead(origin: Point, direction: Point, boundary: Sequence[Point], name: str) -> float:
    """Distance to the first boundary crossing ahead of ``origin``; ValueError if none."""
    ahead = [t for t in _line_crossings(origin, direction, boundary) if t >= -1e-9]
    if not ahead:
        raise ValueError(
            f"the ray from {name} along the heading does not cross the headland boundary ahead "
            "(it is parallel to the boundary or the boundary lies behind)"
        )
    return max(0.0, min(ahead))


def _crossing_nearest(
    origin: Point, direction: Point, boundary: Sequence[Point], name: str
) -> float:
    """Distance along ``direction`` to the boundary crossing nearest to ``origin`` (negative
    when it lies behind: a pass beyond the plan ends outside the field)."""
    crossings = _line_crossings(origin, direction, boundary)
    if not crossings:
        raise ValueError(f"the tangent at {name} runs parallel to the headland boundary")
    return min(crossings, key=abs)


def distance_to_boundary(
    position: Point, heading_rad: float, boundary: Sequence[Point]
) -> float | None:
    """Distance from a position along the heading to the first boundary crossing ahead.

    Args:
        position: the robot middle (field frame, m).
        heading_rad: heading, CCW from east.
        boundary: the main-field/headland boundary polyline (≥ 2 points); its end segments
            count as extended infinitely.

    Returns:
        The distance in metres (0 on the boundary), or None when the ray along the heading does
        not cross the boundary ahead (parallel to it, or the boundary lies behind).
    """
    if len(boundary) < 2:
        raise ValueError("the headland boundary needs at least two points")
    direction = (math.cos(heading_rad), math.sin(heading_rad))
    ahead = [t for t in _line_crossings(position, direction, boundary) if t >= -1e-9]
    return max(0.0, min(ahead)) if ahead else None


def headland_points(
    a: Point,
    heading_rad: float,
    boundary: Sequence[Point],
    working_width_m: float,
    turn: Literal["left", "right"],
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> HeadlandPoints:
    """The paper's construction points a–f of a headland turn (§3.4).

    Args:
        a: the robot middle position (field frame, m).
        heading_rad: robot heading, CCW from east.
        boundary: polyline of at least two points along the main-field/headland boundary; its
            end segments count as extended infinitely.
        working_width_m: offset between the current and the next pass line.
        turn: side of the next pass line.
        overshoot_m: how far b and e lie past the boundary along the heading.
        extension_m: how far c and f lie beyond b and e.

    Returns:
        The six points. b and e are measured from where the current and the next pass line
        cross the boundary, so on a boundary skew to the heading |de| differs from |ab|.

    Raises:
        ValueError: fewer than two boundary points, an unknown turn, or a pass line that does
            not cross the boundary ahead of a or d.
    """
    if len(boundary) < 2:
        raise ValueError("the headland boundary needs at least two points")
    side = _side(turn)
    hx, hy = math.cos(heading_rad), math.sin(heading_rad)
    nx, ny = -hy * side, hx * side  # unit vector to the turn side
    d = (a[0] + working_width_m * nx, a[1] + working_width_m * ny)
    tb = _crossing_ahead(a, (hx, hy), boundary, "a") + overshoot_m
    te = _crossing_ahead(d, (hx, hy), boundary, "d") + overshoot_m
    b = (a[0] + tb * hx, a[1] + tb * hy)
    e = (d[0] + te * hx, d[1] + te * hy)
    c = (b[0] + extension_m * hx, b[1] + extension_m * hy)
    f = (e[0] + extension_m * hx, e[1] + extension_m * hy)
    return HeadlandPoints(a=a, b=b, c=c, d=d, e=e, f=f)
