"""The headland turn only a four-wheel-steered robot can make: shift sideways, turn about the
robot's middle, shift onto the next pass.

The paper's B-spline turn and the smooth omega turn swing the 2.80 m robot's rear corner up to
~1.5 m beyond the pass it leaves (``planning/route.turn_sweep_m``): on a pass surveyed as the
paper did, 0.75 m from the field edge, no loop fits beside it. The platform steers every wheel
to ±111°, so it need not loop at all (§2.1). The *spin* turn:

1. drives on along the pass until the hoe is out of the main field (the hoe is raised, nothing
   is dragged sideways through the crop);
2. crabs (all wheels parallel, the heading held) at ``CRAB_ANGLE_RAD`` to a point ``shift``
   beside the pass towards the next one, deep enough that the robot can turn there without
   reaching back over the main field;
3. stands, steers the wheels for turning on the spot, and turns through 180° about a point
   ``SPIN_RADIUS_M`` beside its middle (opposite steering at the virtual wheels' limit, 85°: the
   wheels then stand ~55° from straight, well within ±111°);
4. stands, steers, and crabs back towards the field onto the next pass;
5. drives the next pass to d, beside a, where the path ends as the paper's does.

In a headland too shallow for the 45° crabs (they take the contour 4.4 m past the main field),
the crabs are ``STEEP_CRAB_ANGLE_RAD`` and the crab back ends ``STEEP_APPROACH_M`` out: about
3.65 m deep, near the 3.62 m any turn on the spot needs (the hoe out, the disc clear). Where
that does not fit either, the turn is built again backing up (``reverse``): the robot stands
where it has braked and backs up along the pass, the hoe still out, so the braking distance (0.42
m at 0.5 m/s) no longer adds to the turn's depth.

The robot stands at every change of steering set-up while its wheels turn (at the hydraulic
modules' rate): every stretch is driven with the steering it was planned with.

``shift`` is halfway between the passes where that keeps ``ROOMY_M`` of room (between inner
passes), else where the swept contour keeps the most room to the edge of where the robot may be:
beside an edge pass past halfway to the next pass (the contour's 1.76 m disc then reaches less
than 0.8 m beyond the edge pass, against 1.5 m in the paper's spline), before the last pass at
the far edge on the current pass's side. The crab back onto the next pass is over
``APPROACH_M`` before the main field, before the row camera's view reaches it (Table 1 then
hands the robot to FollowPath).

Frame: the field frame; every pose is the robot middle (x, y, heading CCW from east).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from rowpilot.geometry import normalize_angle
from rowpilot.planning import headland, route
from rowpilot.vehicle.kinematics import (
    MAX_VIRTUAL_ANGLE_RAD,
    DriveCommand,
    wheel_setpoints,
)
from rowpilot.vehicle.params import VehicleParams

Point = tuple[float, float]

#: The crab angle of the sideways shifts (the heading held, the middle moving at this angle).
CRAB_ANGLE_RAD = math.radians(45.0)
#: The virtual wheel angle the robot turns on the spot with (opposite steering).
SPIN_ANGLE_RAD = MAX_VIRTUAL_ANGLE_RAD
#: How far past the main field the hoe is when the first shift begins.
HOE_CLEAR_M = 0.1
#: Room kept between the contour turning on the spot and the main field.
SPIN_CLEAR_M = 0.1
#: The robot is back on the next pass, its wheels straight, this far out of the main field:
#: the row camera's view (its near edge 1.26 m ahead of the middle) enters the main field before
#: the middle does, and Table 1 then hands the robot to FollowPath, so the crab back onto the
#: pass must be done by then, with a metre to spare for the wheels to straighten and the robot
#: to settle on the line.
APPROACH_M = 2.3
#: Where the headland is too shallow for that (the 45° crabs reach 4.4 m past the main field),
#: the crabs are this steep (the virtual wheels' limit is 85°: some is left for correcting) ...
STEEP_CRAB_ANGLE_RAD = math.radians(75.0)
#: ... and the crab back ends this far out: the rows' area (its near edge 1.26 m ahead of the
#: middle) still outside the main field with its 5 cm band, the robot standing while its wheels
#: straighten (no settling distance needed: the hoe enters the field 2.9 m later).
STEEP_APPROACH_M = 1.5
#: The fastest the outer wheels run while the robot turns on the spot.
SPIN_WHEEL_SPEED_MPS = 0.5
#: A drive that ends in a stand brakes at this deceleration (m/s²), so that it stops where the
#: next set-up begins and not a drive lag past it.
BRAKE_MPS2 = 0.3
#: The fastest the robot backs up (m/s): its camera looks ahead, not behind.
REVERSE_MPS = 0.3
#: Settling time added to every stand-and-steer (valve delay, last degrees).
STEER_SETTLE_S = 0.3
#: Sampling of the poses along a drive (the contour moves straight along one: the route check
#: interpolates between the poses where it must).
_STEP_M = 0.25
#: How many places between the passes the turn on the spot is tried at (an odd number: the
#: middle is one of them) ...
_SHIFTS = 5
#: ... unless the middle one keeps this much room (m).
ROOMY_M = 0.5
_SPIN_STEP_RAD = math.radians(5.0)
#: A turn backs up only where its braking distance is more than this (m).
_BACK_UP_MIN_M = 0.1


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


def _disc_radius(vehicle: VehicleParams, centre_y: float) -> float:
    """The farthest any contour point lies from the point (0, centre_y) of the vehicle frame."""
    return max(math.hypot(x, y - centre_y) for x, y in vehicle.contour)


def spin_turn(
    a: Point,
    heading_rad: float,
    start: Point,
    boundary: Sequence[Point],
    main: Polygon,
    working_width_m: float,
    turn: Literal["left", "right"],
    vehicle: VehicleParams,
    shift_m: float,
    speed_mps: float = 0.3,
    *,
    crab_angle_rad: float = CRAB_ANGLE_RAD,
    approach_m: float = APPROACH_M,
    reverse: bool = False,
) -> LegTurn:
    """A spin turn from a, near the pass through ``start`` with heading ``heading_rad``, to the
    next pass one working width to the ``turn`` side.

    Args:
        a: the robot middle where the turn is generated (its foot on the pass is where the
            turn starts).
        heading_rad: the pass's heading.
        start: a point of the pass line (its start).
        boundary: the main-field edge the pass ends at (as for the paper's turn).
        main: the main field; the turn on the spot stays ``SPIN_CLEAR_M`` clear of it.
        working_width_m: the offset to the next pass.
        turn: the side of the next pass.
        vehicle: the robot.
        shift_m: where the robot turns on the spot: its middle this far beside the pass it
            leaves, towards the next (it ends ``2 · spin_radius_m`` further on).
        speed_mps: the speed the robot comes out of the pass at: the first shift begins
            the braking distance later (FollowHeadlandPath takes over from FollowPath only as
            the hoe leaves the main field).
        crab_angle_rad: the crabs' angle (``CRAB_ANGLE_RAD``, or ``STEEP_CRAB_ANGLE_RAD`` in
            a shallow headland).
        approach_m: how far out of the main field the crab back onto the next pass ends.
        reverse: back up after the braking: the robot stands where it has braked (the hoe
            out of the main field) and backs up along the pass to where the hoe was just out,
            so the crab, the turn on the spot and the crab back lie as near the main field as
            they can (in a shallow headland at speed: the braking distance no longer adds to
            the turn's depth). A turn ``reverse``; without braking to take back, the spin turn.

    Raises:
        ValueError: the pass does not cross the boundary ahead.
    """
    side = 1.0 if turn == "left" else -1.0
    ux, uy = math.cos(heading_rad), math.sin(heading_rad)
    nx, ny = -uy * side, ux * side  # towards the next pass

    def at(t: float, lat: float) -> Point:
        return (start[0] + t * ux + lat * nx, start[1] + t * uy + lat * ny)

    t_a = (a[0] - start[0]) * ux + (a[1] - start[1]) * uy
    to_edge = headland.distance_to_boundary(start, heading_rad, boundary)
    if to_edge is None:
        raise ValueError("the pass does not cross the headland boundary ahead")
    r0 = spin_radius_m(vehicle)
    # The hoe HOE_CLEAR_M past the main field, and room to brake from the pass's speed.
    t_out = to_edge - vehicle.hoe_x_m + HOE_CLEAR_M
    t_stop = t_out + speed_mps**2 / (2.0 * BRAKE_MPS2)
    backs = reverse and t_stop - t_out > _BACK_UP_MIN_M
    t1 = t_out if backs else t_stop
    crab_run = abs(shift_m) / math.tan(crab_angle_rad)
    # The turn on the spot: its contour disc clear of the main field. Its centre lies r0 beside
    # the middle towards the turn side (the middle ends 2 r0 further over).
    disc = _disc_radius(vehicle, r0) + SPIN_CLEAR_M
    t2 = t1 + crab_run
    for _ in range(200):
        centre = at(t2, shift_m + r0)
        if main.distance(ShapelyPoint(centre)) >= disc - 1e-6:
            break
        t2 += 0.05
    else:
        raise ValueError("no room to turn on the spot within 10 m past the main field")
    back = working_width_m - shift_m - 2.0 * r0
    back_run = abs(back) / math.tan(crab_angle_rad)
    next_start = at(0.0, working_width_m)
    to_next_edge = headland.distance_to_boundary(next_start, heading_rad, boundary)
    if to_next_edge is not None:
        t2 = max(t2, to_next_edge + approach_m + back_run)
    centre = at(t2, shift_m + r0)
    t1 = t2 - crab_run
    t3 = t2 - back_run
    back_heading = normalize_angle(heading_rad + math.pi)
    foot = at(t_a, 0.0)
    # The turn on the spot goes towards the next pass: clockwise for a right turn.
    # Backing up: stand where braked, back to where the crab begins (if it begins before that).
    back_up = (
        (Leg("drive", (at(t_stop, 0.0), at(t1, 0.0)), heading_rad),)
        if backs and t1 < t_stop - 1e-6
        else ()
    )
    legs = (
        Leg("drive", (foot, at(t_stop if back_up else t1, 0.0)), heading_rad),
        *back_up,
        Leg("drive", (at(t1, 0.0), at(t2, shift_m)), heading_rad),
        Leg(
            "spin",
            (at(t2, shift_m), at(t2, shift_m + 2.0 * r0)),
            back_heading,
            centre,
            side,
            side * math.pi,
        ),
        Leg("drive", (at(t2, shift_m + 2.0 * r0), at(t3, working_width_m)), back_heading),
        Leg("drive", (at(t3, working_width_m), at(t_a, working_width_m)), back_heading),
    )
    kept = tuple(
        leg for leg in legs if leg.kind == "spin" or math.dist(leg.path[0], leg.path[-1]) > 1e-6
    )
    return LegTurn(kept, heading_rad, shift_m, "reverse" if back_up else "spin")


def best_spin_turn(
    a: Point,
    heading_rad: float,
    start: Point,
    boundary: Sequence[Point],
    main: Polygon,
    region: BaseGeometry | route.RegionEdges,
    working_width_m: float,
    turn: Literal["left", "right"],
    vehicle: VehicleParams,
    speed_mps: float = 0.3,
    *,
    roomy_floor: bool = False,
) -> tuple[LegTurn, float]:
    """Where to turn on the spot: halfway between the two passes when the contour keeps
    ``ROOMY_M`` there (between inner passes), else of ``_SHIFTS`` places from on the pass to
    beside the next the one whose contour keeps the most room to ``region``'s edge (the middle
    one on a tie, the robot beside an edge pass): the turn and that room (m, signed).

    The 45° crabs first; where none of their places fits (its room less the tracking allowance
    negative), the steep crabs; then each again backing up after braking (``reverse``), where
    there is braking to take back. A later variant is taken only where it keeps more room.

    With ``roomy_floor``, a turn halfway that keeps ``ROOMY_M`` for sure without its contour
    measured (:func:`_room_floor`) is given with that floor of its room, at least ``ROOMY_M``,
    instead of the room (for a caller that asks only whether the turn fits).
    """
    r0 = spin_radius_m(vehicle)
    top = working_width_m - 2.0 * r0
    mid = 0.5 * top
    shifts = sorted(np.linspace(0.0, top, _SHIFTS).tolist(), key=lambda s: abs(s - mid))
    best: tuple[float, float, LegTurn] | None = None
    for crab, approach, reverse in _VARIANTS:
        if best is not None and best[0] >= route.TRACKING_ALLOWANCE_M[best[2].kind]:
            break  # the 45° crabs fit: the steep ones, then backing up, only where shallow
        if reverse and speed_mps**2 / (2.0 * BRAKE_MPS2) <= _BACK_UP_MIN_M:
            continue  # nothing to back up
        for shift in shifts:
            st = spin_turn(
                a,
                heading_rad,
                start,
                boundary,
                main,
                working_width_m,
                turn,
                vehicle,
                shift,
                speed_mps,
                crab_angle_rad=crab,
                approach_m=approach,
                reverse=reverse,
            )
            halfway = abs(shift - mid) < 1e-9
            if roomy_floor and halfway and isinstance(region, route.RegionEdges):
                floor = _room_floor(st, region, vehicle)
                if floor >= ROOMY_M:
                    return st, floor
            px, py = route.contour_at_poses(st.poses(), vehicle)
            room = route.clearance(region, px, py).clearance_m
            if best is None or room > best[0] + 1e-3:
                best = (room, shift, st)
            if halfway and room >= ROOMY_M:
                break
    assert best is not None
    return best[2], best[0]


#: The spin turn's variants, tried in turn until one fits: 45° crabs, steep crabs (a shallow
#: headland), and each again backing up after braking (a shallow headland at speed).
_VARIANTS = (
    (CRAB_ANGLE_RAD, APPROACH_M, False),
    (STEEP_CRAB_ANGLE_RAD, STEEP_APPROACH_M, False),
    (CRAB_ANGLE_RAD, APPROACH_M, True),
    (STEEP_CRAB_ANGLE_RAD, STEEP_APPROACH_M, True),
)


def _room_floor(turn: LegTurn, region: route.RegionEdges, vehicle: VehicleParams) -> float:
    """A room the turn's contour keeps to the edge of ``region`` at least, found without
    measuring it: the robot middle stays within the box of the drives' ends and the circles
    turned on the spot, the contour within ``reach`` of the middle, and the clearance of any
    point of the box grown by that is at least its middle's less its half diagonal."""
    xs: list[float] = []
    ys: list[float] = []
    for leg in turn.legs:
        if leg.kind == "drive":
            xs.extend(p[0] for p in leg.path)
            ys.extend(p[1] for p in leg.path)
        else:
            assert leg.centre is not None
            (cx, cy), (x0, y0) = leg.centre, leg.path[0]
            r = math.hypot(x0 - cx, y0 - cy)
            xs.extend((cx - r, cx + r))
            ys.extend((cy - r, cy + r))
    reach = _reach_m(vehicle) + 1e-9
    x0, x1, y0, y1 = min(xs) - reach, max(xs) + reach, min(ys) - reach, max(ys) + reach
    middle = region.signed_at((x0 + x1) / 2.0, (y0 + y1) / 2.0)
    return middle - math.hypot(x1 - x0, y1 - y0) / 2.0 - 1e-9


@functools.lru_cache(maxsize=16)
def _reach_m(vehicle: VehicleParams) -> float:
    """How far a contour point lies from the robot middle at most."""
    return max(math.hypot(x, y) for x, y in vehicle.contour)
