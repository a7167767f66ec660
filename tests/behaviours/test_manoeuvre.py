"""Driving a spin turn leg by leg (behaviours/manoeuvre.py): it stands while the wheels steer
for the next set-up, brakes before a stand, turns on the spot through the half turn (not a half
turn the other way), and follows the drives with the heading held."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import box

from rowpilot.behaviours.manoeuvre import LegFollower
from rowpilot.geometry import Pose
from rowpilot.planning import turns
from rowpilot.robot import RemoteControl, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.params import VehicleParams

V = VehicleParams()


def _turn() -> turns.LegTurn:
    return turns.spin_turn(
        (0.75, 47.0),
        math.pi / 2,
        (0.75, 0.0),
        [(-10.0, 50.0), (40.0, 50.0)],
        box(0.0, 0.0, 24.0, 50.0),
        1.5,
        "right",
        V,
        0.5,
    )


def _sensed(pose: Pose, angle_deg: float | tuple[float, ...] = 0.0) -> Sensed:
    angles = angle_deg if isinstance(angle_deg, tuple) else (angle_deg,) * 4
    return Sensed(
        t_s=0.0,
        pose=pose,
        gnss_quality=FixQuality.RTK_FIXED,
        gnss_age_s=0.0,
        wheels=tuple(WheelMeasurement(math.radians(a), 0.0, 0) for a in angles),
        wheel_silence_s=(0.0,) * 4,
        remote=RemoteControl(),
    )


def _follower() -> LegFollower:
    return LegFollower(_turn(), V, 0.3, -2.0, math.radians(45), math.radians(80))


def test_it_drives_the_first_leg_then_stands_until_the_wheels_are_at_the_crab_angle():
    f = _follower()
    crab_start = f.turn.legs[0].path[-1]
    m = f.step(_sensed(Pose(0.75, 48.0, math.pi / 2)), 0.1)
    assert m.command.speed_mps == pytest.approx(0.3) and f.leg == 0
    # Near the end of the drive it brakes: sqrt(2 · 0.3 m/s² · 0.05 m) = 0.17 m/s.
    m = f.step(_sensed(Pose(0.75, crab_start[1] - 0.05, math.pi / 2)), 0.1)
    assert m.command.speed_mps == pytest.approx(math.sqrt(2 * turns.BRAKE_MPS2 * 0.05), abs=1e-3)
    # Past it: on to the crab, standing while the wheels are still straight.
    at_crab = Pose(0.75, crab_start[1] + 0.01, math.pi / 2)
    m = f.step(_sensed(at_crab, 0.0), 0.1)
    assert f.leg == 1 and m.command.speed_mps == 0.0
    assert m.command.front_angle_rad == pytest.approx(-math.pi / 4)  # steering for the crab
    m = f.step(_sensed(at_crab, -30.0), 0.1)
    assert m.command.speed_mps == 0.0
    m = f.step(_sensed(at_crab, -44.0), 0.1)  # within 3°: drive
    assert m.command.speed_mps > 0.0
    assert m.command.front_angle_rad == pytest.approx(m.command.rear_angle_rad, abs=0.05)
    assert math.degrees(m.command.front_angle_rad) == pytest.approx(-45.0, abs=3.0)


def test_it_drives_on_after_four_seconds_if_a_wheel_never_gets_there():
    f = _follower()
    crab_start = f.turn.legs[0].path[-1]
    at_crab = Pose(0.75, crab_start[1] + 0.01, math.pi / 2)
    f.step(_sensed(at_crab, 0.0), 0.1)
    speeds = [
        f.step(_sensed(at_crab, (-45.0, -45.0, -45.0, 0.0)), 0.1).command.speed_mps
        for _ in range(45)
    ]
    assert speeds[:38] == [0.0] * 38 and speeds[-1] > 0.0


def test_the_half_turn_on_the_spot_turns_through_180_degrees_whatever_the_noise_at_the_end():
    f = _follower()
    spin = f.turn.legs[2]
    f.leg = 2
    f._steering = False
    x, y = spin.path[0]
    heading = math.pi / 2
    seen = []
    for _ in range(2000):
        m = f.step(_sensed(Pose(x, y, heading)), 0.1)
        if f.leg != 2:
            break
        seen.append(m.command.speed_mps)
        # What is left to turn is no heading error; the lateral error is the middle's offset
        # from the circle about the centre one spin radius beside where it began (here it
        # stays there: on the circle).
        assert m.heading_error_rad == 0.0
        assert m.lateral_error_m == pytest.approx(0.0, abs=1e-9)
        # Clockwise: the heading falls; step it as the robot would (noise ±0.3°).
        heading -= 0.02 + math.radians(0.3) * (-1) ** len(seen)
    assert f.leg == 3
    turned = math.pi / 2 - heading
    assert turned == pytest.approx(math.pi, abs=math.radians(1.5))
    assert min(seen) < 0.3 * max(seen)  # it slowed over the last 20°
    # Exactly 180° from the start is not taken as already there (a half turn either way).
    g = _follower()
    g.leg, g._steering = 2, False
    g.step(_sensed(Pose(x, y, math.pi / 2)), 0.1)
    assert g.leg == 2


def test_a_crab_drive_holds_the_heading_and_corrects_sideways():
    f = _follower()
    crab = f.turn.legs[1]
    f.leg, f._steering = 1, False
    (x0, y0), (x1, y1) = crab.path
    mid = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
    on = f.step(_sensed(Pose(*mid, math.pi / 2), -45.0), 0.1)
    left = f.step(_sensed(Pose(mid[0] - 0.05, mid[1] + 0.05, math.pi / 2), -45.0), 0.1)
    # On the line: a pure 45° crab to the right; 7 cm left of it: more to the right.
    assert math.degrees(on.command.front_angle_rad) == pytest.approx(-45.0, abs=0.5)
    assert left.command.front_angle_rad < on.command.front_angle_rad
    assert left.lateral_error_m == pytest.approx(math.hypot(0.05, 0.05), abs=1e-6)
    assert left.command.rear_angle_rad == pytest.approx(left.command.front_angle_rad)  # no turn


def _reverse_follower() -> LegFollower:
    # At 0.5 m/s in a 3.6 m headland: brake, back up, then the steep crab (planning/turns.py).
    st, _ = turns.best_spin_turn(
        (0.75, 47.0),
        math.pi / 2,
        (0.75, 0.0),
        [(-10.0, 50.0), (40.0, 50.0)],
        box(0.0, 0.0, 24.0, 50.0),
        box(-0.3, -3.9, 24.3, 53.9),
        1.5,
        "right",
        V,
        0.5,
    )
    assert st.kind == "reverse"
    return LegFollower(st, V, 0.5, -2.0, math.radians(45), math.radians(80))


def test_it_brakes_to_a_stand_then_backs_up_slowly_steering_the_other_way():
    f = _reverse_follower()
    stop, back_to = f.turn.legs[1].path
    # Before the back-up it brakes as before any stand (the direction changes).
    m = f.step(_sensed(Pose(0.75, stop[1] - 0.05, math.pi / 2)), 0.1)
    assert 0.0 < m.command.speed_mps < 0.2
    f.leg, f._steering, f._projector = 1, False, None
    mid = 0.5 * (stop[1] + back_to[1])
    on = f.step(_sensed(Pose(0.75, mid, math.pi / 2)), 0.1)
    assert on.command.speed_mps == pytest.approx(-turns.REVERSE_MPS)
    assert on.command.front_angle_rad == pytest.approx(0.0, abs=1e-9)
    # Turned 2° to the left (CCW) while backing up: the robot turns right again (CW), which
    # backing up takes the front wheels to the left and the rear ones to the right.
    turned = f.step(_sensed(Pose(0.75, mid, math.pi / 2 + math.radians(2.0))), 0.1)
    assert turned.heading_error_rad == pytest.approx(math.radians(2.0))
    assert turned.command.front_angle_rad > 0.0 > turned.command.rear_angle_rad
    # 5 cm to the left of the line (west), backing up south: the crab corrects to the east.
    aside = f.step(_sensed(Pose(0.70, mid, math.pi / 2)), 0.1)
    assert aside.lateral_error_m == pytest.approx(-0.05, abs=1e-6)  # right of the way back
    assert aside.command.front_angle_rad == pytest.approx(aside.command.rear_angle_rad)
    vx = aside.command.speed_mps * math.cos(math.pi / 2 + aside.command.front_angle_rad)
    assert vx > 0.0  # moving east


def test_the_loop_of_a_shift_turn_is_followed_with_its_curvature_fed_forward():
    from rowpilot.planning import headland, shift_turn

    st = shift_turn.shift_turn(
        (0.75, 47.0),
        math.pi / 2,
        (0.75, 0.0),
        [(-10.0, 50.0), (40.0, 50.0)],
        1.5,
        "right",
        V,
        0.9,
        headland.turn_limits(V, 0.3),
    )
    f = LegFollower(st, V, 0.3, -2.0, math.radians(45), math.radians(80))
    loop = st.legs[2]
    f.leg, f._steering = 2, False
    i = int(max(range(len(loop.curvature)), key=lambda j: abs(loop.curvature[j])))
    (x0, y0), (x1, y1) = loop.path[i], loop.path[i + 1]
    heading = math.atan2(y1 - y0, x1 - x0)
    # Walk the follower along the loop to that point (it keeps its place on the path).
    for j in range(0, i + 1, 5):
        (a0, b0), (a1, b1) = loop.path[j], loop.path[j + 1]
        f.step(_sensed(Pose(a0, b0, math.atan2(b1 - b0, a1 - a0))), 0.1)
    m = f.step(_sensed(Pose(0.5 * (x0 + x1), 0.5 * (y0 + y1), heading)), 0.1)
    assert m.lateral_error_m == pytest.approx(0.0, abs=1e-6)
    want = math.atan(0.5 * loop.curvature[i] * V.wheelbase_m)
    assert m.command.front_angle_rad == pytest.approx(want, abs=1e-3)
    assert m.command.rear_angle_rad == pytest.approx(-want, abs=1e-3)
