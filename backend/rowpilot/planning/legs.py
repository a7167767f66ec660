"""Turns planned in legs: each leg driven with one steering set-up (a drive, a turn on the spot,
a curved path), the robot middle's poses along them, and how long they take.

The spin turn and the one that backs up (``planning/turns.py``) and the shift before the smooth
turn's loop (``planning/shift_turn.py``) are built of these legs; ``behaviours/manoeuvre.py``
drives them leg by leg. The robot stands at every change of steering set-up while its wheels
turn (at the hydraulic modules' rate), and :meth:`LegTurn.time_s` counts those stands.

Frame: the field frame; every pose is the robot middle (x, y, heading CCW from east).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rowpilot.geometry import normalize_angle
from rowpilot.planning import route
from rowpilot.vehicle.kinematics import (
    MAX_VIRTUAL_ANGLE_RAD,
    DriveCommand,
    wheel_setpoints,
)
from rowpilot.vehicle.params import VehicleParams

Point = tuple[float, float]

#: The virtual wheel angle the robot turns on the spot with (opposite steering).
SPIN_ANGLE_RAD = MAX_VIRTUAL_ANGLE_RAD
#: The fastest the outer wheels run while the robot turns on the spot.
SPIN_WHEEL_SPEED_MPS = 0.5
#: The fastest the robot backs up (m/s): its camera looks ahead, not behind.
REVERSE_MPS = 0.3
#: Settling time added to every stand-and-steer (valve delay, last degrees).
STEER_SETTLE_S = 0.3
#: Sampling of the poses along a drive (the contour moves straight along one: the route check
#: interpolates between the poses where it must).
_STEP_M = 0.25
_SPIN_STEP_RAD = math.radians(5.0)


def spin_radius_m(vehicle: VehicleParams) -> float:
    """How far beside the robot middle the point lies it turns about on the spot."""
    return vehicle.wheelbase_m / (2.0 * math.tan(SPIN_ANGLE_RAD))


@dataclass(frozen=True, slots=True)
class Leg:
    """One stretch of a turn planned in legs, driven with one steering set-up.

    Attributes:
        kind: ``drive`` (along ``path`` with the heading held at ``heading_rad``: straight
            when the path runs along the heading, crabbing when it runs at an angle to it,
            backing up when it runs against it), ``spin`` (turning on the spot about ``centre``
            until the heading is ``heading_rad``) or ``path`` (along a curved ``path``, the
            heading along its tangent, the steering fed forward from ``curvature``).
        path: the robot middle's waypoints (a drive or a path: at least two; a spin: where the
            middle is at the start and at the end).
        heading_rad: the heading held (drive) or reached (spin, path).
        centre: the point a spin turns about.
        sign: a spin's direction, +1 counter-clockwise, −1 clockwise.
        sweep_rad: how far a spin turns (signed; a half turn is ±π, which the headings alone
            cannot tell from a half turn the other way).
        curvature: a path's signed curvature (1/m, CCW positive) at each of its waypoints.
    """

    kind: Literal["drive", "spin", "path"]
    path: tuple[Point, ...]
    heading_rad: float
    centre: Point | None = None
    sign: float = 0.0
    sweep_rad: float = 0.0
    curvature: tuple[float, ...] = ()

    @property
    def reverses(self) -> bool:
        """Whether the leg is a drive backing up (its path runs against the heading)."""
        if self.kind != "drive":
            return False
        (x0, y0), (x1, y1) = self.path[0], self.path[-1]
        along = math.atan2(y1 - y0, x1 - x0) - self.heading_rad
        return abs(normalize_angle(along)) > 0.5 * math.pi

    def command(self, speed_mps: float, vehicle: VehicleParams) -> DriveCommand:
        """The virtual-wheel command the leg begins with (without corrections; a drive that
        backs up runs at minus the speed)."""
        return self._command(speed_mps, vehicle, 0)

    def end_command(self, speed_mps: float, vehicle: VehicleParams) -> DriveCommand:
        """The virtual-wheel command the leg ends with (a path's steering changes along it)."""
        return self._command(speed_mps, vehicle, -1)

    def _command(self, speed_mps: float, vehicle: VehicleParams, at: int) -> DriveCommand:
        if self.kind == "spin":
            return DriveCommand(speed_mps, self.sign * SPIN_ANGLE_RAD, -self.sign * SPIN_ANGLE_RAD)
        if self.kind == "path":
            turn = math.atan(0.5 * self.curvature[at] * vehicle.wheelbase_m)
            return DriveCommand(speed_mps, turn, -turn)
        (x0, y0), (x1, y1) = self.path[0], self.path[-1]
        crab = normalize_angle(math.atan2(y1 - y0, x1 - x0) - self.heading_rad)
        if self.reverses:
            crab = normalize_angle(crab - math.pi)
            return DriveCommand(-speed_mps, crab, crab)
        return DriveCommand(speed_mps, crab, crab)

    @property
    def length_m(self) -> float:
        """The distance the middle drives along the leg (a spin: none)."""
        if self.kind == "spin":
            return 0.0
        return sum(math.dist(p, q) for p, q in itertools.pairwise(self.path))

    def poses(self, start_heading_rad: float) -> np.ndarray:
        """The robot middle's poses along the leg, rows of (x, y, heading)."""
        out = np.empty((self.pose_count, 3))
        self._fill(out, start_heading_rad)
        return out

    @property
    def pose_count(self) -> int:
        """How many poses :meth:`poses` gives."""
        if self.kind == "drive":
            return 1 + sum(_steps(p, q) for p, q in itertools.pairwise(self.path))
        if self.kind == "path":
            return len(self.path)
        return max(2, math.ceil(abs(self.sweep_rad) / _SPIN_STEP_RAD) + 1)

    def _fill(self, out: np.ndarray, start_heading_rad: float) -> None:
        """Write :meth:`poses` into ``out`` (rows ``pose_count``, 3 columns)."""
        if self.kind == "path":
            xy = np.asarray(self.path, dtype=float)
            out[:, :2] = xy
            out[:, 2] = route.tangent_headings(xy)
            return
        if self.kind == "drive":
            # Every _STEP_M or a little less along each piece (p + t (q - p)), then the end.
            i = 0
            for (x0, y0), (x1, y1) in itertools.pairwise(self.path):
                n = _steps((x0, y0), (x1, y1))
                t = _fractions(n)[:, 0]
                out[i : i + n, 0] = x0 + t * (x1 - x0)
                out[i : i + n, 1] = y0 + t * (y1 - y0)
                i += n
            out[i, :2] = self.path[-1]
            out[:, 2] = self.heading_rad
            return
        assert self.centre is not None
        sweep = self.sweep_rad
        angles, c, s = _turned(sweep, len(out))
        cx, cy = self.centre
        x0, y0 = self.path[0][0] - cx, self.path[0][1] - cy
        out[:, 0] = cx + c * x0 - s * y0
        out[:, 1] = cy + s * x0 + c * y0
        out[:, 2] = start_heading_rad + angles


def _steps(p: Point, q: Point) -> int:
    """How many poses a drive from p towards q has before q (at most _STEP_M apart)."""
    return max(1, math.ceil(float(np.hypot(q[0] - p[0], q[1] - p[1])) / _STEP_M))


@functools.lru_cache(maxsize=64)
def _fractions(n: int) -> np.ndarray:
    """``n`` fractions from 0 up to (not including) 1, as a column (the same for every drive
    of that many poses: worked out once)."""
    t = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
    t.flags.writeable = False
    return t


@functools.lru_cache(maxsize=16)
def _turned(sweep_rad: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The angles of ``n`` poses turning through ``sweep_rad``, their cosines and sines (every
    turn on the spot of a field turns through ±π: worked out once)."""
    angles = np.linspace(0.0, sweep_rad, n)
    out = (angles, np.cos(angles), np.sin(angles))
    for a in out:
        a.flags.writeable = False
    return out


@dataclass(frozen=True, slots=True)
class LegTurn:
    """A turn planned in legs (the spin turn, the one that backs up, the shift before the loop):
    its legs, from a to d, and what they take.

    Attributes:
        legs: in driving order.
        start_heading_rad: the heading at a.
        shift_m: how far beside the pass it leaves, towards the next, the robot turns on the
            spot (``spin``, ``reverse``) or begins its loop (``shift``).
        kind: the turn's type: ``spin``, ``reverse`` (a spin turn that backs up to where it
            turns) or ``shift`` (``planning/shift_turn.py``).
    """

    legs: tuple[Leg, ...]
    start_heading_rad: float
    shift_m: float
    kind: Literal["spin", "reverse", "shift"] = "spin"

    def poses(self) -> np.ndarray:
        """The robot middle's poses along the whole turn, rows of (x, y, heading)."""
        return _spin_poses(self).copy()

    @property
    def path(self) -> list[Point]:
        """The robot middle's path (the legs' waypoints, joined)."""
        out: list[Point] = []
        for leg in self.legs:
            for q in leg.path:
                if not out or math.dist(out[-1], q) > 1e-9:
                    out.append(q)
        return out

    @property
    def length_m(self) -> float:
        """The distance the middle drives (the turns on the spot count nothing)."""
        return sum(leg.length_m for leg in self.legs)

    def time_s(self, speed_mps: float, vehicle: VehicleParams) -> float:
        """How long the turn takes: the drives at ``speed_mps`` (backing up at most at
        ``REVERSE_MPS``), the turns on the spot with the outer wheels at up to
        ``SPIN_WHEEL_SPEED_MPS``, and the stands while the wheels steer from one leg's set-up to
        the next's at the modules' top rate."""
        return _spin_time_s(self, speed_mps, vehicle)


@functools.lru_cache(maxsize=16)
def _spin_poses(turn: LegTurn) -> np.ndarray:
    """:meth:`LegTurn.poses`, cached (read-only): a turn's poses are asked for when it is
    measured, again when it is chosen, and when it is swept."""
    counts = [leg.pose_count for leg in turn.legs]
    poses = np.empty((sum(counts), 3))
    heading = turn.start_heading_rad
    i = 0
    for leg, n in zip(turn.legs, counts, strict=True):
        leg._fill(poses[i : i + n], heading)
        heading = float(poses[i + n - 1, 2])
        i += n
    poses.flags.writeable = False
    return poses


@functools.lru_cache(maxsize=16)
def _spin_time_s(turn: LegTurn, speed_mps: float, vehicle: VehicleParams) -> float:
    """:meth:`LegTurn.time_s`, cached: a turn's time is asked for when it is chosen and again
    when it is checked."""
    t = 0.0
    angles: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    for leg in turn.legs:
        t += leg.length_m / (min(speed_mps, REVERSE_MPS) if leg.reverses else speed_mps)
        cmd = leg.command(1.0, vehicle)
        nxt = wheel_setpoints(cmd, vehicle, angles).angles_rad
        change = max(abs(a - b) for a, b in zip(nxt, angles, strict=True))
        if change > math.radians(1.0):
            t += change / vehicle.steering_rate_max_rad_s + STEER_SETTLE_S
        angles = wheel_setpoints(leg.end_command(1.0, vehicle), vehicle, nxt).angles_rad
        if leg.kind == "spin":
            t += abs(leg.sweep_rad) / spin_yaw_rate(speed_mps, vehicle)
    return t


@functools.lru_cache(maxsize=64)
def spin_middle_speed(speed_mps: float, vehicle: VehicleParams) -> float:
    """The robot middle's speed while turning on the spot, so that no wheel runs faster than
    ``min(speed_mps, SPIN_WHEEL_SPEED_MPS)``."""
    wheel = min(speed_mps, SPIN_WHEEL_SPEED_MPS)
    per_unit = max(
        abs(s)
        for s in wheel_setpoints(
            DriveCommand(1.0, SPIN_ANGLE_RAD, -SPIN_ANGLE_RAD), vehicle
        ).speeds_mps
    )
    return wheel / per_unit


def spin_yaw_rate(speed_mps: float, vehicle: VehicleParams) -> float:
    """The yaw rate of the turn on the spot (rad/s)."""
    return spin_middle_speed(speed_mps, vehicle) / spin_radius_m(vehicle)
