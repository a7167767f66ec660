"""The vehicle model (paper §2.1, §3.6; Bakker et al. 2010a): two virtual wheels, one between
the front wheels and one between the rear wheels, mapped to the four steered and driven wheels,
and the body motion that four measured wheels imply.

Rigid-body kinematics without slip: a point (x, y) of the vehicle moves with
(vx - ω y, vy + ω x) in the vehicle frame. The virtual front wheel sits at (+L/2, 0) and the
virtual rear wheel at (-L/2, 0), so tan δf = (vy + ω L/2) / vx and tan δr = (vy - ω L/2) / vx.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from rowpilot.vehicle.params import VehicleParams


class SteeringMode(StrEnum):
    """Steering modes of the remote control (§3.6)."""

    FRONT = "front"
    REAR = "rear"
    OPPOSITE = "opposite"
    PARALLEL = "parallel"


@dataclass(frozen=True, slots=True)
class DriveCommand:
    """Setpoints for the two virtual wheels.

    Attributes:
        speed_mps: speed of the robot middle (negative drives backwards).
        front_angle_rad: virtual front wheel angle, CCW positive.
        rear_angle_rad: virtual rear wheel angle, CCW positive.
    """

    speed_mps: float = 0.0
    front_angle_rad: float = 0.0
    rear_angle_rad: float = 0.0


STOP = DriveCommand()


@dataclass(frozen=True, slots=True)
class WheelSetpoints:
    """Angle and speed setpoints for the four wheels, in WHEELS order."""

    angles_rad: tuple[float, float, float, float]
    speeds_mps: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class BodyVelocity:
    """Velocity of the robot middle in the vehicle frame and the yaw rate."""

    vx_mps: float
    vy_mps: float
    yaw_rate_rad_s: float


def steer(mode: SteeringMode, speed_mps: float, angle_rad: float) -> DriveCommand:
    """Joystick speed and steering angle to virtual wheels for a steering mode (§3.6)."""
    if mode is SteeringMode.FRONT:
        return DriveCommand(speed_mps, angle_rad, 0.0)
    if mode is SteeringMode.REAR:
        return DriveCommand(speed_mps, 0.0, angle_rad)
    if mode is SteeringMode.OPPOSITE:
        return DriveCommand(speed_mps, angle_rad, -angle_rad)
    return DriveCommand(speed_mps, angle_rad, angle_rad)


#: Virtual wheel angles stay inside ±85°: at ±90° the virtual-wheel model is singular (tan δ).
MAX_VIRTUAL_ANGLE_RAD = math.radians(85.0)


def crab_and_turn(
    speed_mps: float, crab_rad: float, turn_rad: float, limit_rad: float = MAX_VIRTUAL_ANGLE_RAD
) -> DriveCommand:
    """Virtual wheels from a parallel (crab) and an opposite (turn) steering part:
    δf = crab + turn, δr = crab − turn, each kept within ±limit."""
    f = max(-limit_rad, min(limit_rad, crab_rad + turn_rad))
    r = max(-limit_rad, min(limit_rad, crab_rad - turn_rad))
    return DriveCommand(speed_mps, f, r)


def body_velocity(cmd: DriveCommand, params: VehicleParams) -> BodyVelocity:
    """The rigid-body motion that two virtual wheel setpoints ask for."""
    tf, tr = math.tan(cmd.front_angle_rad), math.tan(cmd.rear_angle_rad)
    slip = 0.5 * (tf + tr)  # vy / vx
    vx = cmd.speed_mps / math.sqrt(1.0 + slip * slip)
    return BodyVelocity(vx, vx * slip, vx * (tf - tr) / params.wheelbase_m)


def _best_angle(angle: float, speed: float, previous: float, limit: float) -> tuple[float, float]:
    """Of a wheel direction and its reverse (speed negated), the one within the angle limit
    nearest to the previous angle."""
    best: tuple[float, float] | None = None
    for a, s in ((angle, speed), (angle - math.pi, -speed), (angle + math.pi, -speed)):
        if -limit <= a <= limit and (best is None or abs(a - previous) < abs(best[0] - previous)):
            best = (a, s)
    if best is None:  # cannot happen for limit >= 90°, kept for smaller limits
        a = max(-limit, min(limit, angle))
        return a, speed * math.cos(angle - a)
    return best


def wheel_setpoints(
    cmd: DriveCommand,
    params: VehicleParams,
    previous_angles: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
) -> WheelSetpoints:
    """The four wheels' angles and speeds that realise a virtual-wheel command.

    A standing robot keeps its wheel angles where the command puts them, so steering can be
    set before driving off. Angles are kept within ±max_wheel_angle, choosing a reversed wheel
    where that keeps the angle in range and nearer to the previous one.
    """
    bv = body_velocity(DriveCommand(1.0, cmd.front_angle_rad, cmd.rear_angle_rad), params)
    sign = 1.0 if cmd.speed_mps >= 0.0 else -1.0
    v = abs(cmd.speed_mps)
    limit = params.max_wheel_angle_rad
    angles = []
    speeds = []
    for (x, y), prev in zip(params.wheel_positions, previous_angles, strict=True):
        wx = bv.vx_mps - bv.yaw_rate_rad_s * y
        wy = bv.vy_mps + bv.yaw_rate_rad_s * x
        a, s = _best_angle(math.atan2(wy, wx), sign * v * math.hypot(wx, wy), prev, limit)
        angles.append(a)
        speeds.append(s)
    return WheelSetpoints(
        (angles[0], angles[1], angles[2], angles[3]), (speeds[0], speeds[1], speeds[2], speeds[3])
    )


class BodyFromWheels:
    """Least-squares body velocity from four measured wheel angles and speeds.

    Each wheel gives two equations, (vx - ω y_i, vy + ω x_i) = s_i (cos θ_i, sin θ_i); with the
    wheels symmetric about the middle the normal equations decouple, so the solution is a few
    sums (slip between disagreeing wheels is averaged away as the chassis would).
    """

    def __init__(self, params: VehicleParams) -> None:
        self._pos = params.wheel_positions
        self._r2 = sum(x * x + y * y for x, y in self._pos)

    def __call__(
        self, angles: tuple[float, ...] | list[float], speeds: tuple[float, ...] | list[float]
    ) -> BodyVelocity:
        """Body velocity of the robot middle from the wheels."""
        sx = sy = sw = 0.0
        for (x, y), a, s in zip(self._pos, angles, speeds, strict=True):
            ux, uy = s * math.cos(a), s * math.sin(a)
            sx += ux
            sy += uy
            sw += x * uy - y * ux
        return BodyVelocity(sx / 4.0, sy / 4.0, sw / self._r2)
