"""The continuous-curvature ("smooth") headland U-turn: straights, clothoids and arcs whose
curvature and curvature rate stay within the limits derived from the vehicle
(``planning/curvature.py``).

The paper's B-spline turn (``planning/headland.py``) turns with a radius of about 0.53 m and its
curvature jumps (a quadratic B-spline is only tangent-continuous), so a robot whose hydraulic
steering has a finite rate and a delay cannot follow it: the paper reports up to 52 cm lateral
error in the turn (§4.2). :func:`smooth_headland_path` builds a turn for the same start and end
from straights, clothoids and arcs whose curvature and curvature rate stay within limits derived
from the vehicle by :func:`~rowpilot.planning.curvature.turn_limits`.

Field frame: x east, y north, metres; headings in radians CCW from east. Every path is a list of
positions of the robot middle (exactly between the four wheels), driven from the first to the
last point.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rowpilot.planning.curvature import TurnLimits
from rowpilot.planning.headland_points import (
    _crossing_ahead,
    _line_crossings,
    _line_crossings_many,
    _side,
    headland_points,
)

Point = tuple[float, float]

#: Gauss–Legendre nodes and weights on [0, 1] (5 points, exact for degree-9 polynomials).
_GL_NODES = (
    0.5 - 0.5 * 0.9061798459386640,
    0.5 - 0.5 * 0.5384693101056831,
    0.5,
    0.5 + 0.5 * 0.5384693101056831,
    0.5 + 0.5 * 0.9061798459386640,
)
_GL_WEIGHTS = (
    0.5 * 0.2369268850561891,
    0.5 * 0.4786286704993665,
    0.5 * 0.5688888888888889,
    0.5 * 0.4786286704993665,
    0.5 * 0.2369268850561891,
)
#: Longest sub-interval of one quadrature step along a clothoid or arc.
_QUAD_STEP_M = 0.1
#: The smooth turn's deepest point stays this much short of overshoot + extension, covering the
#: bulge of the curve between the samples the depth is measured at.
_DEPTH_MARGIN_M = 1e-3


@dataclass(frozen=True, slots=True)
class _Piece:
    """A stretch of path whose curvature changes linearly from k0 to k1 over its length."""

    length_m: float
    k0: float
    k1: float


def _heading_at(piece: _Piece, theta0: float, s: float) -> float:
    return theta0 + piece.k0 * s + (piece.k1 - piece.k0) * s * s / (2.0 * piece.length_m)


def _piece_turn(piece: _Piece) -> float:
    return 0.5 * (piece.k0 + piece.k1) * piece.length_m


def _delta(piece: _Piece, theta0: float, s0: float, s1: float) -> Point:
    """∫ (cos θ, sin θ) ds over [s0, s1] of a piece starting with heading theta0 (Gauss–Legendre
    on sub-intervals of at most _QUAD_STEP_M)."""
    span = s1 - s0
    if span <= 0.0:
        return 0.0, 0.0
    if piece.k0 == 0.0 and piece.k1 == 0.0:
        return span * math.cos(theta0), span * math.sin(theta0)
    parts = max(1, math.ceil(span / _QUAD_STEP_M))
    h = span / parts
    sx = sy = 0.0
    for j in range(parts):
        base = s0 + j * h
        for node, weight in zip(_GL_NODES, _GL_WEIGHTS, strict=True):
            th = _heading_at(piece, theta0, base + node * h)
            sx += weight * math.cos(th)
            sy += weight * math.sin(th)
    return sx * h, sy * h


def _end_pose(pieces: Sequence[_Piece]) -> tuple[float, float, float]:
    """End (x, y, heading) of a piece sequence starting at the origin heading 0."""
    x = y = th = 0.0
    for p in pieces:
        dx, dy = _delta(p, th, 0.0, p.length_m)
        x, y, th = x + dx, y + dy, th + _piece_turn(p)
    return x, y, th


def _sample(pieces: Sequence[_Piece], intervals: int) -> list[Point]:
    """intervals + 1 points uniformly spaced in arc length along the pieces (from the origin,
    heading 0); the last point is the end of the last piece."""
    total = sum(p.length_m for p in pieces)
    h = total / intervals
    out: list[Point] = [(0.0, 0.0)]
    x = y = 0.0
    idx, s_in, th0 = 0, 0.0, 0.0  # current piece, position in it, its start heading
    for k in range(1, intervals + 1):
        remaining = h if k < intervals else math.inf
        while remaining > 1e-12 and idx < len(pieces):
            p = pieces[idx]
            take = min(remaining, p.length_m - s_in)
            dx, dy = _delta(p, th0, s_in, s_in + take)
            x, y = x + dx, y + dy
            s_in += take
            remaining -= take
            if p.length_m - s_in <= 1e-12:  # at the end of this piece: on to the next
                th0 += _piece_turn(p)
                idx, s_in = idx + 1, 0.0
        out.append((x, y))
    return out


def _turn(angle: float, kmax: float, rate: float) -> list[_Piece]:
    """Clothoid up, arc, clothoid down: a turn by ``angle`` (signed) from and to zero
    curvature; if the angle is too small to reach kmax the peak curvature is lowered."""
    a = abs(angle)
    if a == 0.0:
        return []
    sign = 1.0 if angle > 0.0 else -1.0
    kp = min(kmax, math.sqrt(a * rate))
    lc = kp / rate
    arc = a - kp * kp / rate
    out = [_Piece(lc, 0.0, sign * kp)]
    if arc > 1e-12:
        out.append(_Piece(arc / kp, sign * kp, sign * kp))
    out.append(_Piece(lc, sign * kp, 0.0))
    return out


def _first_half_of_turn(angle: float, kmax: float, rate: float) -> list[_Piece]:
    """The first half (by heading) of :func:`_turn` for a positive angle."""
    kp = min(kmax, math.sqrt(angle * rate))
    out = [_Piece(kp / rate, 0.0, kp)]
    arc = 0.5 * angle - 0.5 * kp * kp / rate
    if arc > 1e-12:
        out.append(_Piece(arc / kp, kp, kp))
    return out


def _omega_half(alpha: float, kmax: float, rate: float) -> list[_Piece]:
    """Half of an omega turn: away from the turn side by alpha, then half of the big loop."""
    return _turn(-alpha, kmax, rate) + _first_half_of_turn(math.pi + 2.0 * alpha, kmax, rate)


def _wide_half(kp: float, rate: float) -> list[_Piece]:
    """Half of a plain U-turn with peak curvature kp ≤ sqrt(π·rate): clothoid, then arc."""
    out = [_Piece(kp / rate, 0.0, kp)]
    arc = 0.5 * math.pi - 0.5 * kp * kp / rate
    if arc > 1e-12:
        out.append(_Piece(arc / kp, kp, kp))
    return out


def _solve(fn: Callable[[float], float], lo: float, hi: float, f_lo: float, f_hi: float) -> float:
    """Root of fn bracketed by [lo, hi] with f_lo, f_hi of opposite signs (Illinois false
    position: superlinear, never leaves the bracket)."""
    side = 0
    x = lo
    for _ in range(100):
        x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        fx = fn(x)
        if abs(fx) < 1e-13 or abs(hi - lo) < 1e-15:
            break
        if (fx > 0.0) == (f_hi > 0.0):
            hi, f_hi = x, fx
            if side == -1:
                f_lo *= 0.5
            side = -1
        else:
            lo, f_lo = x, fx
            if side == 1:
                f_hi *= 0.5
            side = 1
    return x


@functools.lru_cache(maxsize=256)
def _turn_half(working_width_m: float, limits: TurnLimits) -> tuple[_Piece, ...]:
    """Cached: every turn of a field at one speed has the same shape (see _turn_half_uncached)."""
    return tuple(_turn_half_uncached(working_width_m, limits))


def _turn_half_uncached(working_width_m: float, limits: TurnLimits) -> list[_Piece]:
    """The first half of the turn (without the lead-in straight) in a local frame with the
    turn to the left: from the origin heading 0 to a point at y = w/2 heading π/2."""
    kmax, rate = limits.max_curvature_per_m, limits.max_curvature_rate_per_m2
    half_w = 0.5 * working_width_m
    k_top = min(kmax, math.sqrt(math.pi * rate))  # peak curvature of the tightest plain U-turn

    def wide(kp: float) -> float:
        return _end_pose(_wide_half(kp, rate))[1] - half_w

    def omega(alpha: float) -> float:
        return _end_pose(_omega_half(alpha, kmax, rate))[1] - half_w

    f_top = wide(k_top)  # the tightest U-turn; the same as omega(0)
    if f_top == 0.0:
        return _wide_half(k_top, rate)
    if f_top < 0.0:
        # The tightest U-turn is too narrow: lower its peak curvature until it fits. Its width
        # is at least 2 / kp, so kp = 1 / w is wide enough and brackets the root.
        lo = 1.0 / working_width_m
        return _wide_half(_solve(wide, lo, k_top, wide(lo), f_top), rate)
    # The tightest U-turn is too wide: an omega turn, widening alpha until the loop fits.
    lo, f_lo = 0.0, f_top
    while True:
        hi = lo + 0.05
        if hi > math.pi:
            raise ValueError("no omega turn fits this working width")
        f_hi = omega(hi)
        if f_hi <= 0.0:
            break
        lo, f_lo = hi, f_hi
    alpha = hi if f_hi == 0.0 else _solve(omega, lo, hi, f_lo, f_hi)
    return _omega_half(alpha, kmax, rate)


@functools.lru_cache(maxsize=64)
def _whole_turn_shape(half: tuple[_Piece, ...], step_m: float) -> tuple[Point, ...]:
    """The whole turn (the first half and its mirror) relative to where it starts, densely
    sampled: what its depth is measured on."""
    turn_len = sum(p.length_m for p in half)
    dense = _sample(half, max(2, math.ceil(turn_len / (0.25 * step_m))))
    y_mid = dense[-1][1]
    return (*dense, *((x, 2.0 * y_mid - y) for x, y in reversed(dense[:-1])))


@functools.lru_cache(maxsize=512)
def _local_turn(
    half: tuple[_Piece, ...], lead: float, step_m: float, working_width_m: float
) -> tuple[Point, ...]:
    """The lead-in straight and the turn in the turn's own frame (x along the pass, y towards
    the next one), sampled every ``step_m`` or a little less: cached, as every turn of a field
    with square ends has the same lead and shape."""
    turn_len = sum(p.length_m for p in half)
    pieces = [_Piece(lead, 0.0, 0.0), *half] if lead > 0.0 else list(half)
    total = lead + turn_len
    intervals = max(1, math.ceil(total / step_m - 1e-9))
    first = _sample(pieces, intervals)
    y_mid = first[-1][1]
    second = [(x, 2.0 * y_mid - y) for x, y in reversed(first[:-1])]
    # Spread the residual lateral error (≈ 2 × the solver's) linearly over the second half.
    err = working_width_m - 2.0 * y_mid
    m = len(second)
    second = [(x, y + err * (i + 1) / m) for i, (x, y) in enumerate(second)]
    return (*first, *second)


@functools.lru_cache(maxsize=64)
def _whole_turn_shape_xy(half: tuple[_Piece, ...], step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_whole_turn_shape` as x and y arrays (cached too)."""
    x, y = np.asarray(_whole_turn_shape(half, step_m), dtype=float).T.copy()
    x.flags.writeable = False
    y.flags.writeable = False
    return x, y


@functools.lru_cache(maxsize=512)
def _local_turn_xy(
    half: tuple[_Piece, ...], lead: float, step_m: float, working_width_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_local_turn` without its first and last point, as x and y arrays (cached too)."""
    xy = np.asarray(_local_turn(half, lead, step_m, working_width_m)[1:-1], dtype=float)
    xy = xy.reshape(-1, 2)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    x.flags.writeable = False
    y.flags.writeable = False
    return x, y


@dataclass(frozen=True, slots=True)
class SmoothPath:
    """A smooth turn's path (:func:`smooth_headland`): a, the points between, d.

    Attributes:
        a: the first point.
        x, y: the points between a and d (read-only arrays).
        d: the last point.
    """

    a: Point
    x: np.ndarray
    y: np.ndarray
    d: Point

    def points(self) -> list[Point]:
        """The path as a list of points, from a to d."""
        return [self.a, *zip(self.x.tolist(), self.y.tolist(), strict=True), self.d]

    def xy(self) -> np.ndarray:
        """The path as an array, rows of x, y: the same numbers as :meth:`points`."""
        out = np.empty((len(self.x) + 2, 2))
        out[0] = self.a
        out[1:-1, 0] = self.x
        out[1:-1, 1] = self.y
        out[-1] = self.d
        return out


def smooth_length_floor(
    a: Point,
    heading_rad: float,
    boundary: Sequence[Point],
    working_width_m: float,
    turn: Literal["left", "right"],
    limits: TurnLimits,
    step_m: float = 0.05,
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> float | None:
    """A length :func:`smooth_headland_path` with these arguments is at least (m), found
    without building it; None when it is not found cheaply (a boundary of more than one
    segment, or a turn that cannot be built).

    The path's deepest point lies ``overshoot_m + extension_m`` (less 1 mm) past where the line
    through it along the heading crosses the boundary, and a point of the path within a step of
    it: the path runs from a there and back to d, which lie on the start line. On a straight
    boundary the crossing lies least deep at one side of the turn.
    """
    if len(boundary) != 2:
        return None
    try:
        half = _turn_half(working_width_m, limits)
    except ValueError:
        return None
    lo, hi = _turn_span(half, step_m)
    side = _side(turn)
    hx, hy = math.cos(heading_rad), math.sin(heading_rad)
    nx, ny = -hy * side, hx * side
    crossings = [
        t
        for lat in (lo, hi)
        for t in _line_crossings((a[0] + lat * nx, a[1] + lat * ny), (hx, hy), boundary)
    ]
    if len(crossings) != 2:
        return None
    deepest = overshoot_m + extension_m - _DEPTH_MARGIN_M + min(crossings)
    return 2.0 * (deepest - 2.0 * step_m)


@functools.lru_cache(maxsize=64)
def _turn_span(half: tuple[_Piece, ...], step_m: float) -> tuple[float, float]:
    """How far to each side of the start line the turn reaches (its least and greatest y)."""
    _, y = _whole_turn_shape_xy(half, step_m)
    return float(y.min()), float(y.max())


def smooth_headland_path(
    a: Point,
    heading_rad: float,
    boundary: Sequence[Point],
    working_width_m: float,
    turn: Literal["left", "right"],
    limits: TurnLimits,
    step_m: float = 0.05,
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> list[Point]:
    """A continuous-curvature headland U-turn for the robot middle, from a to d.

    Same start and end as :func:`paper_headland_path`: from a, heading ``heading_rad``, to d
    one working width to the turn side, heading reversed. The path is straight – turn – straight
    and symmetric: mirroring it across the line midway between the two pass lines and driving
    it backwards gives the same path. The turn is built from clothoids (curvature linear in arc
    length at ``limits.max_curvature_rate_per_m2``) and arcs (at most
    ``limits.max_curvature_per_m``):

    * working width below the tightest U-turn's width (the usual case: for the default
      vehicle the tightest continuous-curvature U-turn is 1.53 m wide at 0.3 m/s and 2.67 m at
      1 m/s, against a 1.5 m working width): an omega turn — turn away from the turn side by
      α, the big loop through π + 2α, and back by α — with α solved so the loop ends on the
      next pass line (α ≈ 1.0° at 0.3 m/s, 13.8° at 1 m/s, for 1.5 m);
    * wider: a plain U-turn (clothoid, arc, clothoid) whose peak curvature is lowered until
      its width is exactly the working width.

    Depth: the lead-in straight is as long as possible, so the turn lies as deep in the
    headland as the paper's path does: its deepest point is overshoot_m + extension_m
    (8 m by default, the depth of c and f) past the boundary, measured along the heading from
    where a line parallel to the heading through that point crosses the boundary, less 1 mm
    that covers the curve's bulge between sampled points. It never goes deeper. For the default
    vehicle and a 1.5 m working width the turn itself is 1.57 m deep at 0.3 m/s and 4.32 m at
    1 m/s, so it starts 6.43 m or 3.68 m past the boundary, with the robot's body already in
    the headland.

    Exactness: headings along clothoids and arcs are exact; positions come from Gauss–Legendre
    integration of (cos θ, sin θ) on sub-steps of at most 0.1 m (error ~1e-12 m). Only the
    first half is integrated, up to where the heading is exactly perpendicular to the passes;
    its lateral position is solved to w/2 (to ~1e-13 m) and the second half is its mirror
    image, driven backwards, so the path returns to a's station exactly. The remaining lateral
    residual (twice the root-finding error) is spread linearly over the second half, and the
    last point is set to d.

    Args:
        a: robot middle position at the start (field frame, m).
        heading_rad: robot heading at a, CCW from east.
        boundary: main-field/headland boundary polyline, as for :func:`headland_points`.
        working_width_m: offset to the next pass line (> 0).
        turn: side of the next pass line.
        limits: curvature and curvature-rate limits (see :func:`turn_limits`).
        step_m: point spacing; the actual spacing is the largest below it that fits evenly.
        overshoot_m: the paper's overshoot of b and e past the boundary.
        extension_m: the paper's extension of c and f beyond b and e.

    Returns:
        Points about ``step_m`` apart, the first exactly a and the last exactly d.

    Raises:
        ValueError: bad arguments, a pass line that does not cross the boundary ahead of a or
            d, or a start too deep in the headland for the turn to fit.
    """
    return smooth_headland(
        a,
        heading_rad,
        boundary,
        working_width_m,
        turn,
        limits,
        step_m,
        overshoot_m,
        extension_m,
    ).points()


def smooth_headland(
    a: Point,
    heading_rad: float,
    boundary: Sequence[Point],
    working_width_m: float,
    turn: Literal["left", "right"],
    limits: TurnLimits,
    step_m: float = 0.05,
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> SmoothPath:
    """:func:`smooth_headland_path` as a :class:`SmoothPath`: its points between a and d as
    arrays, listed only when asked for.

    Raises:
        ValueError: as :func:`smooth_headland_path`.
    """
    if working_width_m <= 0.0:
        raise ValueError("the working width must be positive")
    if step_m <= 0.0:
        raise ValueError("the point spacing must be positive")
    if limits.max_curvature_per_m <= 0.0 or limits.max_curvature_rate_per_m2 <= 0.0:
        raise ValueError("turn limits must be positive")
    pts = headland_points(a, heading_rad, boundary, working_width_m, turn, overshoot_m)
    side = _side(turn)
    hx, hy = math.cos(heading_rad), math.sin(heading_rad)
    nx, ny = -hy * side, hx * side

    half = _turn_half(working_width_m, limits)
    sx, sy = _whole_turn_shape_xy(half, step_m)
    t_a = _crossing_ahead(a, (hx, hy), boundary, "a")
    allowed = overshoot_m + extension_m - _DEPTH_MARGIN_M
    feet = np.column_stack([a[0] + sy * nx, a[1] + sy * ny])
    crossings = _line_crossings_many(feet, (hx, hy), boundary)
    if np.isnan(crossings).all(axis=1).any():
        raise ValueError("the turn runs parallel to the headland boundary")
    nearest = np.nanargmin(np.abs(np.where(np.isnan(crossings), np.inf, crossings - t_a)), axis=1)
    t_b = crossings[np.arange(len(feet)), nearest]
    lead = float(np.min(allowed + t_b - sx))
    if lead < 0.0:
        raise ValueError(
            f"the turn does not fit: it needs {-lead:.3f} m more headland than is left ahead of a"
        )

    lx, ly = _local_turn_xy(half, lead, step_m, working_width_m)
    # The same sums, point by point, as a[0] + x * hx + y * nx, ... in floats.
    xs = a[0] + lx * hx + ly * nx
    ys = a[1] + lx * hy + ly * ny
    xs.flags.writeable = False
    ys.flags.writeable = False
    return SmoothPath(a, xs, ys, pts.d)
