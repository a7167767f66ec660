"""The vehicle model (paper §2.1, §3.6): two virtual wheels to four wheels and back."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rowpilot.vehicle.kinematics import (
    MAX_VIRTUAL_ANGLE_RAD,
    STOP,
    BodyFromWheels,
    DriveCommand,
    SteeringMode,
    body_velocity,
    crab_and_turn,
    steer,
    wheel_setpoints,
)
from rowpilot.vehicle.params import WHEELS, VehicleParams

P = VehicleParams()
FROM_WHEELS = BodyFromWheels(P)
FL, FR, RL, RR = (WHEELS.index(w) for w in ("front_left", "front_right", "rear_left", "rear_right"))
LIMIT = P.max_wheel_angle_rad

angles = st.floats(-math.radians(80.0), math.radians(80.0), allow_nan=False)
speeds = st.floats(-1.5, 1.5, allow_nan=False)
commands = st.builds(DriveCommand, speeds, angles, angles)


def _assert_body(cmd: DriveCommand, sp) -> None:
    want = body_velocity(cmd, P)
    got = FROM_WHEELS(sp.angles_rad, sp.speeds_mps)
    assert got.vx_mps == pytest.approx(want.vx_mps, abs=1e-9)
    assert got.vy_mps == pytest.approx(want.vy_mps, abs=1e-9)
    assert got.yaw_rate_rad_s == pytest.approx(want.yaw_rate_rad_s, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(commands)
def test_wheels_realise_the_commanded_body_motion(cmd):
    sp = wheel_setpoints(cmd, P)
    _assert_body(cmd, sp)
    assert all(-LIMIT - 1e-12 <= a <= LIMIT + 1e-12 for a in sp.angles_rad)


@settings(max_examples=200, deadline=None)
@given(commands, st.tuples(*[st.floats(-LIMIT, LIMIT, allow_nan=False)] * 4))
def test_any_previous_angles_keep_the_motion_and_the_limit(cmd, previous):
    sp = wheel_setpoints(cmd, P, previous)
    _assert_body(cmd, sp)
    assert all(-LIMIT - 1e-12 <= a <= LIMIT + 1e-12 for a in sp.angles_rad)


def test_body_velocity_of_a_virtual_wheel_command():
    # Straight: the speed along x.
    bv = body_velocity(DriveCommand(0.3, 0.0, 0.0), P)
    assert (bv.vx_mps, bv.vy_mps, bv.yaw_rate_rad_s) == (0.3, 0.0, 0.0)
    # Crab: sideways at the wheel angle, no yaw; the speed is the middle's speed.
    bv = body_velocity(DriveCommand(0.3, 0.2, 0.2), P)
    assert math.hypot(bv.vx_mps, bv.vy_mps) == pytest.approx(0.3)
    assert math.atan2(bv.vy_mps, bv.vx_mps) == pytest.approx(0.2)
    assert bv.yaw_rate_rad_s == 0.0
    # Opposite: the middle moves straight ahead on curvature 2 tan δ / L.
    bv = body_velocity(DriveCommand(0.3, 0.4, -0.4), P)
    assert bv.vx_mps == pytest.approx(0.3) and bv.vy_mps == pytest.approx(0.0)
    assert bv.yaw_rate_rad_s / bv.vx_mps == pytest.approx(2.0 * math.tan(0.4) / P.wheelbase_m)


def test_straight_four_equal_angles_zero_and_equal_speeds():
    sp = wheel_setpoints(DriveCommand(0.7, 0.0, 0.0), P)
    assert sp.angles_rad == (0.0, 0.0, 0.0, 0.0)
    assert sp.speeds_mps == pytest.approx((0.7, 0.7, 0.7, 0.7))


def test_straight_backwards_keeps_the_angles_and_reverses_the_speeds():
    sp = wheel_setpoints(DriveCommand(-0.4, 0.0, 0.0), P)
    assert sp.angles_rad == (0.0, 0.0, 0.0, 0.0)
    assert sp.speeds_mps == pytest.approx((-0.4,) * 4)


def test_parallel_four_equal_angles():
    sp = wheel_setpoints(DriveCommand(0.5, 0.3, 0.3), P)
    assert sp.angles_rad == pytest.approx((0.3,) * 4, abs=1e-12)
    assert sp.speeds_mps == pytest.approx((0.5,) * 4)


def test_opposite_turn_left_ackermann_like():
    sp = wheel_setpoints(DriveCommand(0.5, 0.5, -0.5), P)
    a, s = sp.angles_rad, sp.speeds_mps
    assert a[FL] > 0.0 and a[FR] > 0.0
    assert a[RL] < 0.0 and a[RR] < 0.0
    # Turning left: the left wheels are inside and steer more, the right ones outside and faster.
    assert a[FL] > a[FR]
    assert -a[RL] > -a[RR]
    assert s[FR] > s[FL] and s[RR] > s[RL]
    assert a[FL] == pytest.approx(-a[RL]) and a[FR] == pytest.approx(-a[RR])
    # All wheels turn about the same centre: on the y axis at R = L / (2 tan δ).
    r = P.wheelbase_m / (2.0 * math.tan(0.5))
    for i, (x, y) in enumerate(P.wheel_positions):
        assert math.tan(a[i]) == pytest.approx(x / (r - y))


def test_standing_still_sets_the_angles_but_no_speed():
    sp = wheel_setpoints(DriveCommand(0.0, 0.3, -0.3), P)
    assert sp.speeds_mps == (0.0, 0.0, 0.0, 0.0)
    assert sp.angles_rad == pytest.approx(
        wheel_setpoints(DriveCommand(0.5, 0.3, -0.3), P).angles_rad
    )


def _raw_directions(cmd: DriveCommand) -> list[float]:
    """Each wheel's direction of travel for a forward command, in (−π, π]."""
    bv = body_velocity(DriveCommand(1.0, cmd.front_angle_rad, cmd.rear_angle_rad), P)
    return [
        math.atan2(bv.vy_mps + bv.yaw_rate_rad_s * x, bv.vx_mps - bv.yaw_rate_rad_s * y)
        for x, y in P.wheel_positions
    ]


@pytest.mark.parametrize("delta_deg", [60.0, 70.0, 80.0, 84.0, 85.0])
def test_near_spot_turns_flip_wheels_into_range(delta_deg):
    d = math.radians(delta_deg)
    cmd = DriveCommand(0.3, d, -d)
    sp = wheel_setpoints(cmd, P)
    assert all(abs(a) <= LIMIT for a in sp.angles_rad)
    _assert_body(cmd, sp)
    raw = _raw_directions(cmd)
    # Beyond ±111° a wheel is reversed: pointing the other way with a negative speed.
    for i in range(4):
        if abs(raw[i]) > LIMIT:
            assert sp.speeds_mps[i] < 0.0
            assert sp.angles_rad[i] == pytest.approx(raw[i] - math.copysign(math.pi, raw[i]))
    if delta_deg >= 70.0:  # the inner (left) wheels point past 111° here
        assert abs(raw[FL]) > LIMIT and abs(raw[RL]) > LIMIT
        assert sp.speeds_mps[FL] < 0.0 and sp.speeds_mps[RL] < 0.0
        assert sp.speeds_mps[FR] > 0.0 and sp.speeds_mps[RR] > 0.0


def test_reverse_flip_respects_the_previous_angle():
    # The inner front wheel wants about 102°: reachable directly or reversed (about −78°).
    cmd = DriveCommand(0.3, math.radians(60.0), math.radians(-60.0))
    direct = wheel_setpoints(cmd, P, (math.radians(100.0),) * 4)
    fresh = wheel_setpoints(cmd, P)
    fl_raw = direct.angles_rad[FL]
    assert fl_raw == pytest.approx(_raw_directions(cmd)[FL])
    assert math.radians(90.0) < fl_raw < LIMIT and direct.speeds_mps[FL] > 0.0
    assert fresh.angles_rad[FL] == pytest.approx(fl_raw - math.pi)
    assert fresh.speeds_mps[FL] == pytest.approx(-direct.speeds_mps[FL])
    _assert_body(cmd, direct)
    _assert_body(cmd, fresh)


@pytest.mark.parametrize(
    ("mode", "front", "rear"),
    [
        (SteeringMode.FRONT, 0.25, 0.0),
        (SteeringMode.REAR, 0.0, 0.25),
        (SteeringMode.OPPOSITE, 0.25, -0.25),
        (SteeringMode.PARALLEL, 0.25, 0.25),
    ],
)
def test_steer_per_mode(mode, front, rear):
    assert steer(mode, 0.6, 0.25) == DriveCommand(0.6, front, rear)


def test_front_steering_turns_about_the_rear_axle():
    bv = body_velocity(steer(SteeringMode.FRONT, 0.3, 0.3), P)
    # The virtual rear wheel (x = −L/2) has no lateral velocity.
    assert bv.vy_mps + bv.yaw_rate_rad_s * (-P.wheelbase_m / 2) == pytest.approx(0.0, abs=1e-12)
    assert bv.yaw_rate_rad_s > 0.0


def test_crab_and_turn_sum_and_difference():
    assert crab_and_turn(0.3, 0.1, 0.05) == DriveCommand(
        0.3, pytest.approx(0.15), pytest.approx(0.05)
    )


@pytest.mark.parametrize(
    ("crab", "turn", "front", "rear"),
    [
        (1.0, 1.0, MAX_VIRTUAL_ANGLE_RAD, 0.0),
        (-1.0, 1.0, 0.0, -MAX_VIRTUAL_ANGLE_RAD),
        (0.0, 2.0, MAX_VIRTUAL_ANGLE_RAD, -MAX_VIRTUAL_ANGLE_RAD),
        (-2.0, 0.0, -MAX_VIRTUAL_ANGLE_RAD, -MAX_VIRTUAL_ANGLE_RAD),
    ],
)
def test_crab_and_turn_clamps_to_85_degrees(crab, turn, front, rear):
    assert math.degrees(MAX_VIRTUAL_ANGLE_RAD) == pytest.approx(85.0)
    cmd = crab_and_turn(0.3, crab, turn)
    assert cmd.front_angle_rad == pytest.approx(front)
    assert cmd.rear_angle_rad == pytest.approx(rear)
    assert cmd.speed_mps == 0.3


def test_crab_and_turn_custom_limit():
    cmd = crab_and_turn(0.3, 0.5, 0.0, limit_rad=0.2)
    assert (cmd.front_angle_rad, cmd.rear_angle_rad) == (0.2, 0.2)


def test_stop_is_all_zero():
    assert (STOP.speed_mps, STOP.front_angle_rad, STOP.rear_angle_rad) == (0.0, 0.0, 0.0)
    sp = wheel_setpoints(STOP, P)
    assert sp.angles_rad == (0.0,) * 4 and sp.speeds_mps == (0.0,) * 4


def test_the_wheel_order_is_front_left_front_right_rear_left_rear_right():
    """The order of WHEELS, of wheel_positions, of the wheel setpoints and of the telemetry's
    'wheels' (and the stored wheel_fl/fr/rl/rr_rad columns): x forward, y left."""
    from rowpilot.runs.store import WHEEL_ANGLE_COLUMNS
    from rowpilot.vehicle.kinematics import DriveCommand, wheel_setpoints
    from rowpilot.vehicle.params import WHEELS, VehicleParams

    v = VehicleParams()
    assert WHEELS == ("front_left", "front_right", "rear_left", "rear_right")
    assert WHEEL_ANGLE_COLUMNS == ("wheel_fl_rad", "wheel_fr_rad", "wheel_rl_rad", "wheel_rr_rad")
    (fl, fr, rl, rr) = v.wheel_positions
    assert fl[0] > 0 and fl[1] > 0 and fr[0] > 0 and fr[1] < 0
    assert rl[0] < 0 and rl[1] > 0 and rr[0] < 0 and rr[1] < 0
    # A left turn with front steering: the inner (left) front wheel steers more than the right.
    a = wheel_setpoints(DriveCommand(0.5, 0.3, 0.0), v).angles_rad
    assert a[0] > a[1] > 0.0 and a[2] == pytest.approx(0.0) and a[3] == pytest.approx(0.0)
