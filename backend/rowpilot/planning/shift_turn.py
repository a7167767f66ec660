"""The turn that shifts inward before its loop: for an edge pass, where the smooth (omega) turn's
outward swing leaves the field.

The smooth turn from a 1.5 m working width is an omega: it first turns away from the next pass and
swings the 2.80 m robot's rear corner 1.4–1.7 m beyond the pass it leaves (``planning/route``). A
four-wheel-steered robot can first move sideways, towards the next pass, with its heading held:

1. straight on along the pass until the hoe is out of the main field, and braked (as the spin
   turn, ``planning/turns.py``);
2. a crab at ``turns.CRAB_ANGLE_RAD`` to a line ``shift`` beside the pass, towards the next one;
3. the smooth turn's loop from that line to the next pass, an omega ``working width − shift``
   wide, built by the smooth turn's own generator (``headland.smooth_headland``) and followed as
   the smooth turn is (heading along the tangent, the curvature fed forward).

The loop lies as deep in the headland as the smooth turn's (its deepest point 8 m past the
boundary by default): the shift only moves it away from the field edge. It is never quicker than
the smooth turn from the same pass (it drives as deep, and adds the crab and two stands), so it is
built only where the smooth turn does not fit (``behaviours/follow_headland_path.choose_turn``).

Frame: the field frame; every pose is the robot middle (x, y, heading CCW from east).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np

from rowpilot.planning import headland
from rowpilot.planning.turns import CRAB_ANGLE_RAD, Leg, LegTurn, PassEnd
from rowpilot.vehicle.params import VehicleParams

Point = tuple[float, float]

#: The loop begins at least this far past where the crab ends (m): the robot stands there to
#: straighten its wheels.
_LOOP_LEAD_M = 0.1
#: The shifts tried, as fractions of the working width (the loop's width is what is left).
SHIFT_FRACTIONS = (0.2, 0.4, 0.6, 0.7, 0.8, 0.9)


def shift_turn(
    a: Point,
    heading_rad: float,
    start: Point,
    boundary: Sequence[Point],
    working_width_m: float,
    turn: Literal["left", "right"],
    vehicle: VehicleParams,
    shift_m: float,
    limits: headland.TurnLimits,
    speed_mps: float = 0.3,
    *,
    overshoot_m: float = 6.5,
    extension_m: float = 1.5,
) -> LegTurn:
    """The turn from a, near the straight pass through ``start`` with heading ``heading_rad``,
    that crabs ``shift_m`` towards the next pass (one working width to the ``turn`` side) once
    the hoe is out of the main field, then loops onto the next pass.

    Args:
        a: the robot middle where the turn is generated (its foot on the pass is where the
            turn starts).
        heading_rad: the pass's heading.
        start: a point of the pass line (its start).
        boundary: the main-field edge the pass ends at.
        working_width_m: the offset to the next pass.
        turn: the side of the next pass.
        vehicle: the robot.
        shift_m: how far the crab goes (0 < shift < working width).
        limits: the smooth turn's curvature limits at this speed (``headland.turn_limits``).
        speed_mps: the speed the robot comes out of the pass at (it brakes before the crab).
        overshoot_m, extension_m: as for the smooth turn (how deep its loop lies).

    Raises:
        ValueError: the pass does not cross the boundary ahead, or the shift is out of range.
    """
    if not 0.0 < shift_m < working_width_m:
        raise ValueError(f"the shift must lie between 0 and {working_width_m} m, not {shift_m}")
    end = PassEnd.of(a, heading_rad, start, boundary, turn, vehicle, speed_mps)
    at, t_a, t1 = end.at, end.t_a, end.t_stop
    ux, uy, nx, ny = end.ux, end.uy, end.nx, end.ny
    t2 = t1 + shift_m / math.tan(CRAB_ANGLE_RAD)
    # The loop from the shifted line, a's station on it: its lead-in runs along that line, and
    # the loop is kept from where the crab ends. Where the loop would begin before that (at
    # speed the braking and the crab take the robot deeper than the loop's lead-in), it is laid
    # that much deeper (the route check then says whether the headland has room for it).
    deeper = 0.0
    for _ in range(3):
        loop = headland.smooth_headland(
            at(t_a, shift_m),
            heading_rad,
            boundary,
            working_width_m - shift_m,
            turn,
            limits,
            overshoot_m=overshoot_m,
            extension_m=extension_m + deeper,
        ).xy()
        along = (loop[:, 0] - start[0]) * ux + (loop[:, 1] - start[1]) * uy
        lateral = (loop[:, 0] - start[0]) * nx + (loop[:, 1] - start[1]) * ny
        on_line = np.abs(lateral - shift_m) <= 1e-6
        lead = int(np.argmin(on_line)) if not on_line.all() else len(loop)  # the loop's start
        short = t2 + _LOOP_LEAD_M - float(along[lead - 1]) if lead > 0 else math.inf
        if short <= 0.0:
            break
        deeper += short + 0.01
    else:
        raise ValueError(f"the loop cannot begin after the {shift_m:.2f} m crab ends")
    first = int(np.argmax(along > t2 + 1e-9))
    path = np.vstack([np.asarray(at(t2, shift_m)), loop[first:]])
    curvature = headland.path_curvature(path)
    legs = (
        Leg("drive", (at(t_a, 0.0), at(t1, 0.0)), heading_rad),
        Leg("drive", (at(t1, 0.0), at(t2, shift_m)), heading_rad),
        Leg(
            "path",
            tuple((float(x), float(y)) for x, y in path),
            heading_rad + math.pi,
            curvature=(curvature[0], *curvature, curvature[-1]),
        ),
    )
    kept = tuple(
        leg for leg in legs if leg.kind == "path" or math.dist(leg.path[0], leg.path[-1]) > 1e-6
    )
    return LegTurn(kept, heading_rad, shift_m, "shift")


def shifts_m(working_width_m: float) -> list[float]:
    """The shifts :func:`shift_turn` is tried with, smallest first."""
    return [f * working_width_m for f in SHIFT_FRACTIONS]
