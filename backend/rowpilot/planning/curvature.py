"""What a headland path may ask of the steering: the curvature and curvature-rate limits of the
robot middle's path, derived from the vehicle (:func:`turn_limits`), and the discrete curvature
of a path to hold it to them (:func:`path_curvature`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rowpilot.vehicle.kinematics import DriveCommand, body_velocity, wheel_setpoints
from rowpilot.vehicle.params import VehicleParams

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class TurnLimits:
    """What the robot middle's path may ask of the steering.

    Attributes:
        max_curvature_per_m: largest |curvature| of the path (1 / minimum radius).
        max_curvature_rate_per_m2: largest |d curvature / d arc length|.
    """

    max_curvature_per_m: float
    max_curvature_rate_per_m2: float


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
