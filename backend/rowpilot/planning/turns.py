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

The turn's legs, their poses and their timing are ``planning/legs.py``'s (:class:`Leg`,
:class:`LegTurn`, re-exported here).

Frame: the field frame; every pose is the robot middle (x, y, heading CCW from east).
"""

from __future__ import annotations

import functools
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
from rowpilot.planning.legs import (
    REVERSE_MPS,
    SPIN_ANGLE_RAD,
    SPIN_WHEEL_SPEED_MPS,
    STEER_SETTLE_S,
    Leg,
    LegTurn,
    spin_middle_speed,
    spin_radius_m,
    spin_yaw_rate,
)
from rowpilot.vehicle.params import VehicleParams

__all__ = [
    "APPROACH_M",
    "BRAKE_MPS2",
    "CRAB_ANGLE_RAD",
    "HOE_CLEAR_M",
    "REVERSE_MPS",
    "ROOMY_M",
    "SPIN_ANGLE_RAD",
    "SPIN_CLEAR_M",
    "SPIN_WHEEL_SPEED_MPS",
    "STEEP_APPROACH_M",
    "STEEP_CRAB_ANGLE_RAD",
    "STEER_SETTLE_S",
    "Leg",
    "LegTurn",
    "best_spin_turn",
    "spin_middle_speed",
    "spin_radius_m",
    "spin_turn",
    "spin_yaw_rate",
]

Point = tuple[float, float]

#: The crab angle of the sideways shifts (the heading held, the middle moving at this angle).
CRAB_ANGLE_RAD = math.radians(45.0)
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
#: A drive that ends in a stand brakes at this deceleration (m/s²), so that it stops where the
#: next set-up begins and not a drive lag past it.
BRAKE_MPS2 = 0.3
#: How many places between the passes the turn on the spot is tried at (an odd number: the
#: middle is one of them) ...
_SHIFTS = 5
#: ... unless the middle one keeps this much room (m).
ROOMY_M = 0.5
#: A turn backs up only where its braking distance is more than this (m).
_BACK_UP_MIN_M = 0.1


def _disc_radius(vehicle: VehicleParams, centre_y: float) -> float:
    """The farthest any contour point lies from the point (0, centre_y) of the vehicle frame."""
    return max(math.hypot(x, y - centre_y) for x, y in vehicle.contour)


@dataclass(frozen=True, slots=True)
class PassEnd:
    """Where a turn planned in legs leaves its pass: the pass's axes and stations along it.

    Attributes:
        start: a point of the pass line (its start).
        ux, uy: along the pass; nx, ny: across it, towards the next pass.
        t_a: the station of a (where the turn is generated).
        t_out: the station where the hoe is ``HOE_CLEAR_M`` out of the main field ...
        t_stop: ... and where the robot has braked from the pass's speed after that.
    """

    start: Point
    ux: float
    uy: float
    nx: float
    ny: float
    t_a: float
    t_out: float
    t_stop: float

    @classmethod
    def of(
        cls,
        a: Point,
        heading_rad: float,
        start: Point,
        boundary: Sequence[Point],
        turn: Literal["left", "right"],
        vehicle: VehicleParams,
        speed_mps: float,
    ) -> PassEnd:
        """The end of the pass through ``start`` with heading ``heading_rad`` at ``boundary``.

        Raises:
            ValueError: the pass does not cross the boundary ahead.
        """
        side = 1.0 if turn == "left" else -1.0
        ux, uy = math.cos(heading_rad), math.sin(heading_rad)
        to_edge = headland.distance_to_boundary(start, heading_rad, boundary)
        if to_edge is None:
            raise ValueError("the pass does not cross the headland boundary ahead")
        t_a = (a[0] - start[0]) * ux + (a[1] - start[1]) * uy
        # The hoe HOE_CLEAR_M past the main field, and room to brake from the pass's speed.
        t_out = to_edge - vehicle.hoe_x_m + HOE_CLEAR_M
        t_stop = t_out + speed_mps**2 / (2.0 * BRAKE_MPS2)
        return cls(start, ux, uy, -uy * side, ux * side, t_a, t_out, t_stop)

    def at(self, t: float, lat: float) -> Point:
        """The point at station t along the pass, ``lat`` towards the next pass."""
        return (
            self.start[0] + t * self.ux + lat * self.nx,
            self.start[1] + t * self.uy + lat * self.ny,
        )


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
    end = PassEnd.of(a, heading_rad, start, boundary, turn, vehicle, speed_mps)
    at, t_a, t_out, t_stop = end.at, end.t_a, end.t_out, end.t_stop
    side = 1.0 if turn == "left" else -1.0
    r0 = spin_radius_m(vehicle)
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
