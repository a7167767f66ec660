"""The wheels' odometry (``sensors/odometry.py``): a robot driving straight on wheels whose angle
sensors read a few tenths of a degree off, its fixes scattered as an RTK receiver's. The filter
learns the crab the offsets put into the odometry, and the corrected odometry then moves with the
robot to the millimetre over the robot's length, the fixes' scatter kept out of it."""

from __future__ import annotations

import math
import random

import pytest

from rowpilot.geometry import Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.odometry import Fix, WheelOdometry
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.params import VehicleParams

#: The four angle sensors' offsets (rad; front left, front right, rear left, rear right): their
#: mean, 0.2°, is the crab the odometry sees, the fronts' excess over the rears a turn.
OFFSETS = tuple(math.radians(d) for d in (0.45, 0.25, 0.05, 0.05))
SPEED = 0.5
DT = 0.1


def _drive(odo: WheelOdometry, seconds: float, offsets: tuple[float, ...] = OFFSETS, seed: int = 3):
    """Straight along x at SPEED; the wheels read the offsets, the fixes scatter 1.5 cm and
    0.3° (white). Returns (true pose, odometry pose) per tick."""
    rng = random.Random(seed)
    pose = Pose(0.0, 0.0, 0.0)
    out = []
    for k in range(round(seconds / DT)):
        t = k * DT
        if k:
            pose = Pose(
                pose.x + SPEED * DT * math.cos(pose.heading),
                pose.y + SPEED * DT * math.sin(pose.heading),
                pose.heading,
            )
        wheels = tuple(WheelMeasurement(o, SPEED, 0) for o in offsets)
        fix = Fix(
            t,
            Pose(
                pose.x + rng.gauss(0, 0.015),
                pose.y + rng.gauss(0, 0.015),
                pose.heading + rng.gauss(0, math.radians(0.3)),
            ),
            FixQuality.RTK_FIXED,
        )
        out.append((pose, odo.step(t, wheels, [fix])))
    return out


def _sideways(a: Pose, b: Pose) -> float:
    """b's offset to the left of a's heading."""
    return -math.sin(a.heading) * (b.x - a.x) + math.cos(a.heading) * (b.y - a.y)


def test_the_crab_of_the_wheels_offsets_is_learnt_and_taken_out_of_the_odometry():
    odo = WheelOdometry(VehicleParams())
    track = _drive(odo, 200.0)  # 100 m
    mean_offset = sum(OFFSETS) / 4.0
    assert odo.crab_bias_rad == pytest.approx(mean_offset, abs=math.radians(0.03))
    v = VehicleParams()
    hx, hy = v.wheelbase_m / 2.0, v.track_m / 2.0
    turn = hx * (OFFSETS[0] + OFFSETS[1] - OFFSETS[2] - OFFSETS[3]) / (4.0 * (hx**2 + hy**2))
    assert odo.curvature_bias_per_m == pytest.approx(turn, abs=1e-4)
    # Over the last 40 m: over 3.4 m (34 ticks) the odometry moves sideways as the robot does,
    # to a millimetre, while each fix is 1.5 cm off.
    errs = [
        _sideways(o0, o1) - _sideways(t0, t1)
        for (t0, o0), (t1, o1) in zip(track[-800:-34], track[-766:], strict=True)
    ]
    assert max(abs(e) for e in errs) < 0.002, max(abs(e) for e in errs)
    # The raw wheels would have put it 3.4 m × 0.2° = 1.2 cm aside.
    assert 3.4 * mean_offset > 0.011


def test_a_fix_it_cannot_believe_begins_a_new_frame_and_losing_the_fixes_clears_it():
    odo = WheelOdometry(VehicleParams())
    _drive(odo, 20.0)
    learnt = odo.crab_bias_rad
    wheels = tuple(WheelMeasurement(o, SPEED, 0) for o in OFFSETS)
    moved = Pose(30.0, 5.0, 1.0)  # the robot put 5 m aside
    assert odo.step(20.0, wheels, [Fix(20.0, moved, FixQuality.RTK_FIXED)]) == moved
    assert odo.resets == 1 and odo.crab_bias_rad == learnt
    assert odo.fused == moved
    odo.clear()
    assert odo.pose is None and odo.fused is None
    assert odo.step(20.1, wheels, []) is None  # nothing to go on until a fix
