"""The turn that crabs inward before the smooth turn's loop (planning/shift_turn.py): for the edge
pass, where the omega's outward swing leaves the field."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from shapely.geometry import box

from rowpilot.planning import headland, route, shift_turn, turns
from rowpilot.vehicle.params import VehicleParams

V = VehicleParams()
# Rows north, the main field's north edge at y = 50 m, the edge pass 0.75 m from the west edge, a
# 0.3 m margin, 18 m headlands; the turn to the right (east), onto the pass at x = 2.25 m.
NORTH = [(-10.0, 50.0), (40.0, 50.0)]
REGION = route.RegionEdges(box(-0.3, -18.3, 24.3, 68.3))
A, START = (0.75, 47.0), (0.75, 0.0)


def _shift(shift: float, speed: float = 0.3) -> turns.LegTurn:
    limits = headland.turn_limits(V, speed)
    return shift_turn.shift_turn(
        A, math.pi / 2, START, NORTH, 1.5, "right", V, shift, limits, speed
    )


def _room(poses: np.ndarray, allowance_kind: str) -> float:
    px, py = route.contour_at_poses(poses, V)
    return route.clearance(REGION, px, py).clearance_m - route.TRACKING_ALLOWANCE_M[allowance_kind]


def _smooth_poses(speed: float) -> np.ndarray:
    xy = headland.smooth_headland(
        A, math.pi / 2, NORTH, 1.5, "right", headland.turn_limits(V, speed)
    ).xy()
    return np.column_stack([xy, route.tangent_headings(xy)])


def test_it_crabs_once_the_hoe_is_out_then_loops_onto_the_next_pass_heading_back():
    t = _shift(0.9)
    assert t.kind == "shift"
    assert [leg.kind for leg in t.legs] == ["drive", "drive", "path"]
    crab = t.legs[1].path
    # The hoe (1.40 m behind the middle) 0.1 m out of the main field and braked from 0.3 m/s.
    assert crab[0][1] + V.hoe_x_m - 50.0 == pytest.approx(
        turns.HOE_CLEAR_M + 0.3**2 / (2 * turns.BRAKE_MPS2)
    )
    # 45°, the heading held north, 0.9 m towards the next pass.
    assert crab[1][0] - crab[0][0] == pytest.approx(0.9)
    assert crab[1][1] - crab[0][1] == pytest.approx(0.9)
    assert t.legs[1].heading_rad == pytest.approx(math.pi / 2)
    poses = t.poses()
    assert poses[-1, :2] == pytest.approx((2.25, 47.0))  # on the next pass, beside a
    assert abs(math.remainder(poses[-1, 2] + math.pi / 2, 2 * math.pi)) < 0.01  # heading south
    # The loop starts where the crab ends and is driven with its curvature fed forward, within
    # the smooth turn's limit.
    loop = t.legs[2]
    assert loop.path[0] == pytest.approx(crab[1])
    assert len(loop.curvature) == len(loop.path)
    limits = headland.turn_limits(V, 0.3)
    assert max(abs(k) for k in loop.curvature) <= limits.max_curvature_per_m * 1.05


def test_the_further_it_shifts_the_less_the_loop_swings_out_over_the_field_edge():
    # The smooth turn's omega leaves the field beside the edge pass: 0.45 m short of room.
    smooth = _room(_smooth_poses(0.3), "smooth")
    assert smooth == pytest.approx(-0.45, abs=0.01)
    rooms = [_room(_shift(s).poses(), "shift") for s in shift_turn.shifts_m(1.5)]
    # The room grows with the shift until the pass itself (0.175 m less the allowance) bounds it.
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(rooms))
    assert rooms[0] > smooth + 0.1
    assert rooms[2] > 0.0  # 0.9 m: fits
    assert rooms[-1] == pytest.approx(0.175 - 0.12, abs=0.005)
    # It drives the same loop further over: never quicker than the smooth turn.
    for s in shift_turn.shifts_m(1.5):
        assert _shift(s).time_s(0.3, V) > 22.78 / 0.3


def test_at_speed_the_loop_is_laid_deeper_so_that_it_begins_after_the_crab():
    # At 1.0 m/s the braking and the crab take the robot 3.6-4.5 m past the main field, where
    # the smooth turn's loop has begun already (3.68 m): the loop is laid that much deeper.
    for s in (0.3, 1.35):
        t = _shift(s, 1.0)
        crab_end = t.legs[1].path[-1]
        loop = np.asarray(t.legs[2].path)
        lead = loop[: int(np.argmax(loop[:, 1] > crab_end[1] + 0.1))]  # up to 0.1 m past it
        assert len(lead) >= 2 and np.allclose(lead[:, 0], 0.75 + s)  # on the shifted line
        deepest = float(loop[:, 1].max()) - 50.0
        plain = float(_smooth_poses(1.0)[:, 1].max()) - 50.0
        assert deepest > plain
        assert t.poses()[-1, :2] == pytest.approx((2.25, 47.0))


def test_a_shift_outside_the_working_width_is_refused():
    for s in (0.0, 1.5, -0.2):
        with pytest.raises(ValueError, match=r"the shift must lie between 0 and 1\.5 m"):
            _shift(s)
