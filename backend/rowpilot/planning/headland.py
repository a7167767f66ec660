"""Headland paths: the paper's B-spline U-turn (§3.4) and a continuous-curvature alternative.

Field frame: x east, y north, metres; headings in radians CCW from east. Every path is a list of
positions of the robot middle (exactly between the four wheels), driven from the first to the
last point.

The paper builds the turn from six points a–f (Fig. 3) and a quadratic uniform B-spline over
{b, c, f, e}. That path turns with a radius of about 0.53 m and its curvature jumps (a
quadratic B-spline is only tangent-continuous), so a robot whose hydraulic steering has a
finite rate and a delay cannot follow it: the paper reports up to 52 cm lateral error in the
turn (§4.2). :func:`smooth_headland_path` builds a turn for the same start and end from
straights, clothoids and arcs whose curvature and curvature rate stay within limits derived
from the vehicle by :func:`turn_limits`.

Between curved passes, :func:`pass_ends` puts the same points on the passes' tangents — b and c
on the current pass's end tangent, e and f on the next pass's start tangent — and the turn
follows the passes themselves up to the boundary and back from it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rowpilot.geometry import polyline
from rowpilot.vehicle.kinematics import DriveCommand, body_velocity, wheel_setpoints
from rowpilot.vehicle.params import VehicleParams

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


@dataclass(frozen=True, slots=True)
class TurnLimits:
    """What the robot middle's path may ask of the steering.

    Attributes:
        max_curvature_per_m: largest |curvature| of the path (1 / minimum radius).
        max_curvature_rate_per_m2: largest |d curvature / d arc length|.
    """

    max_curvature_per_m: float
    max_curvature_rate_per_m2: float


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


def _continuous_wheel_angles(
    delta_rad: float, params: VehicleParams, previous: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    cmd = DriveCommand(1.0, delta_rad, -delta_rad)
    return wheel_setpoints(cmd, params, previous).angles_rad


@functools.lru_cache(maxsize=64)
def turn_limits(
    params: VehicleParams,
    speed_mps: float,
    angle_margin_rad: float = math.radians(15),
    rate_margin: float = 0.5,
) -> TurnLimits:
    """Curvature limits of the robot middle's path, derived from the vehicle.

    With four-wheel opposite steering (virtual front angle δ = −rear angle) the robot middle
    moves along its heading with curvature κ = 2·tan δ / L. The curvature limit is the κ at
    which the most deflected wheel (the inner one, past 90° on tight turns) reaches
    ``max_wheel_angle_rad − angle_margin_rad``; wheel angles come from
    :func:`~rowpilot.vehicle.kinematics.wheel_setpoints`, followed continuously from straight
    ahead (no wheel flips to its reverse direction on the way).

    The curvature-rate limit: a wheel angle θ changes at dθ/dt = (dθ/dκ)·(dκ/ds)·v, and must
    stay within ``rate_margin · steering_rate_max_rad_s`` (the margin also covers the valve
    delay). The binding wheel and curvature is where θ(κ) is steepest over [0, κ_max] (for the
    default vehicle the inner wheel near κ ≈ 0.5 /m, dθ/dκ ≈ 1.54 m, steeper than the virtual
    wheel's dδ/dκ ≤ L/2), so dκ/ds ≤ rate_margin·rate_max / (v · max dθ/dκ).

    Args:
        params: the vehicle.
        speed_mps: driving speed in the turn (> 0).
        angle_margin_rad: kept free below the maximum wheel angle.
        rate_margin: fraction of the top steering rate a path may use.

    Returns:
        The limits for paths driven at ``speed_mps`` (cached: a pure function of its arguments,
        asked for by every route check and every FollowHeadlandPath).

    Raises:
        ValueError: a non-positive speed, margin or resulting angle limit.
    """
    if speed_mps <= 0.0:
        raise ValueError("turn limits need a positive speed")
    if not 0.0 < rate_margin <= 1.0:
        raise ValueError("rate_margin must be in (0, 1]")
    limit = params.max_wheel_angle_rad - angle_margin_rad
    if limit <= 0.0:
        raise ValueError("the angle margin leaves no wheel angle to steer with")

    def worst(angles: tuple[float, float, float, float]) -> float:
        return max(abs(x) for x in angles)

    # March the virtual angle up from straight ahead, then bisect the step that crosses.
    step = math.radians(0.25)
    cap = math.radians(85.0)  # a tighter virtual angle than this turns nearly on the spot
    prev: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    delta_max = cap
    delta = 0.0
    while delta < cap:
        nxt = min(cap, delta + step)
        angles = _continuous_wheel_angles(nxt, params, prev)
        if worst(angles) > limit:
            lo, hi = delta, nxt
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                if worst(_continuous_wheel_angles(mid, params, prev)) > limit:
                    hi = mid
                else:
                    lo = mid
            delta_max = lo
            break
        prev, delta = angles, nxt
    bv = body_velocity(DriveCommand(1.0, delta_max, -delta_max), params)
    kappa_max = bv.yaw_rate_rad_s / bv.vx_mps  # = 2 tan δ / L

    # Steepest dθ/dκ of any wheel (physical or virtual) over [0, κ_max], by finite differences.
    samples = 400
    prev = (0.0, 0.0, 0.0, 0.0)
    prev_kappa, prev_delta = 0.0, 0.0
    steepest = params.wheelbase_m / 2.0  # virtual wheel's dδ/dκ at κ = 0
    for i in range(1, samples + 1):
        kappa = kappa_max * i / samples
        d = math.atan(kappa * params.wheelbase_m / 2.0)
        angles = _continuous_wheel_angles(d, params, prev)
        dk = kappa - prev_kappa
        slope = max(abs(x - y) for x, y in zip(angles, prev, strict=True)) / dk
        steepest = max(steepest, slope, abs(d - prev_delta) / dk)
        prev, prev_kappa, prev_delta = angles, kappa, d
    rate = rate_margin * params.steering_rate_max_rad_s / (speed_mps * steepest)
    return TurnLimits(max_curvature_per_m=kappa_max, max_curvature_rate_per_m2=rate)


# --- continuous-curvature turn ------------------------------------------------------------------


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


def path_curvature(points: Sequence[Point] | np.ndarray) -> list[float]:
    """Discrete signed curvature (CCW positive) at each interior point.

    The curvature at point i is that of the circle through points i − 1, i and i + 1; collinear
    or repeated points give 0.

    Args:
        points: a path of at least three points.

    Returns:
        len(points) − 2 curvatures, in 1/m.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 3:
        return []
    a, b, c = p[1:-1] - p[:-2], p[2:] - p[1:-1], p[2:] - p[:-2]
    den = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1]) * np.hypot(c[:, 0], c[:, 1])
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    safe = np.where(den == 0.0, 1.0, den)
    return np.where(den == 0.0, 0.0, 2.0 * cross / safe).tolist()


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


def _crossing_nearest(
    origin: Point, direction: Point, boundary: Sequence[Point], name: str
) -> float:
    """Distance along ``direction`` to the boundary crossing nearest to ``origin`` (negative
    when it lies behind: a pass beyond the plan ends outside the field)."""
    crossings = _line_crossings(origin, direction, boundary)
    if not crossings:
        raise ValueError(f"the tangent at {name} runs parallel to the headland boundary")
    return min(crossings, key=abs)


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
