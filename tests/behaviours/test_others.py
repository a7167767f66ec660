"""Listen2RemoteControl, OperateHitch, OperateLamp, WheelSpeedControl and WheelAngleControl
(paper §3.6), each on its own (FollowRow: test_follow_row.py)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from rowpilot.behaviours.base import Decided
from rowpilot.behaviours.listen_remote import Listen2RemoteControl
from rowpilot.behaviours.operate_hitch import HITCH_DEADBAND_M, OperateHitch
from rowpilot.behaviours.operate_lamp import OperateLamp
from rowpilot.behaviours.wheel_control import WheelAngleControl, WheelSpeedControl
from rowpilot.robot import RemoteControl
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.kinematics import DriveCommand, SteeringMode, WheelSetpoints
from rowpilot.vehicle.lamps import LAMPS

from .conftest import VEHICLE, middle_pose, mission, sensed

POSE = middle_pose(mission().line(0), 20.0)
SETPOINTS = WheelSetpoints((0.1, 0.1, -0.1, -0.1), (0.3, 0.3, 0.3, 0.3))


def _decided(
    act_in_mid_field: bool = False,
    suppressed: bool = False,
    emergency: bool = False,
    setpoints: WheelSetpoints = SETPOINTS,
) -> Decided:
    return Decided(setpoints, act_in_mid_field, suppressed, emergency)


def _hitch(b: OperateHitch, act_in_mid_field: bool, height_m: float) -> int:
    return b.step(replace(sensed(POSE), hitch_height_m=height_m), _decided(act_in_mid_field))


def _lamps(
    suppressed: bool, emergency: bool, quality: FixQuality, autonomous: bool
) -> dict[str, bool]:
    tick = sensed(POSE, quality=quality, remote=RemoteControl(autonomous=autonomous))
    return OperateLamp().step(tick, _decided(suppressed=suppressed, emergency=emergency))


def _wheel_step(b, setpoints: WheelSetpoints, wheels) -> list[float]:
    return b.step(replace(sensed(POSE), wheels=wheels), _decided(setpoints=setpoints))


# --- Listen2RemoteControl -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mode", "front", "rear"),
    [
        (SteeringMode.FRONT, 0.3, 0.0),
        (SteeringMode.REAR, 0.0, 0.3),
        (SteeringMode.OPPOSITE, 0.3, -0.3),
        (SteeringMode.PARALLEL, 0.3, 0.3),
    ],
)
def test_remote_steering_modes(mode, front, rear):
    b = Listen2RemoteControl()
    b.set_state(True, False)
    remote = RemoteControl(autonomous=False, speed_mps=-0.4, steer_rad=0.3, mode=mode)
    m = b.step(sensed(POSE, remote=remote))
    assert m.command == DriveCommand(-0.4, front, rear)
    assert m.lateral_error_m == 0.0 and m.heading_error_rad == 0.0


def test_remote_works_without_a_position():
    b = Listen2RemoteControl()
    remote = RemoteControl(speed_mps=0.5, steer_rad=-0.2, mode=SteeringMode.OPPOSITE)
    assert b.step(sensed(None, remote=remote)).command == DriveCommand(0.5, -0.2, 0.2)


# --- OperateHitch ---------------------------------------------------------------------------


def test_hitch_deadband_is_1_cm():
    assert HITCH_DEADBAND_M == 0.01


@pytest.mark.parametrize(
    ("act_in_mid_field", "height_m", "valve"),
    [
        # In the main field: down to the minimum height (0.05 m).
        (True, 0.45, -1),
        (True, 0.061, -1),
        (True, 0.059, 0),
        (True, 0.05, 0),
        (True, 0.041, 0),
        (True, 0.039, 1),
        # Outside it: up to the maximum height (0.45 m).
        (False, 0.05, 1),
        (False, 0.439, 1),
        (False, 0.441, 0),
        (False, 0.459, 0),
        (False, 0.461, -1),
    ],
)
def test_hitch_on_off_control(act_in_mid_field, height_m, valve):
    b = OperateHitch(VEHICLE)
    assert _hitch(b, act_in_mid_field, height_m) == valve
    assert b.target_m == (VEHICLE.hitch_min_m if act_in_mid_field else VEHICLE.hitch_max_m)


def test_hitch_follows_the_actuator_flag():
    b = OperateHitch(VEHICLE)
    assert _hitch(b, False, 0.45) == 0
    assert _hitch(b, True, 0.45) == -1  # the hoe entered the main field: lower
    assert _hitch(b, True, 0.05) == 0
    assert _hitch(b, False, 0.05) == 1  # it left: lift


# --- OperateLamp ----------------------------------------------------------------------------


def test_five_lamps_with_colours():
    assert list(LAMPS) == [
        "headland_path_suppressed",
        "emergency",
        "gps_accurate",
        "manual",
        "autonomous",
    ]
    assert sorted(LAMPS.values()) == ["blue", "green", "red", "white", "yellow"]


def test_lamps_manual_mode_with_emergency_and_poor_fix():
    lamps = _lamps(True, True, FixQuality.RTK_FLOAT, False)
    assert lamps == {
        "headland_path_suppressed": True,
        "emergency": True,
        "gps_accurate": False,
        "manual": True,
        "autonomous": False,
    }


def test_lamps_autonomous_turning_with_rtk_fixed():
    lamps = _lamps(False, False, FixQuality.RTK_FIXED, True)
    assert lamps == {
        "headland_path_suppressed": False,
        "emergency": False,
        "gps_accurate": True,
        "manual": False,
        "autonomous": True,
    }


@pytest.mark.parametrize(
    "q", [FixQuality.RTK_FLOAT, FixQuality.DGPS, FixQuality.GPS, FixQuality.NONE]
)
def test_only_rtk_fixed_is_accurate(q):
    assert _lamps(False, False, q, True)["gps_accurate"] is False


# --- WheelSpeedControl / WheelAngleControl --------------------------------------------------


def _wheels(silent: int) -> tuple[WheelMeasurement | None, ...]:
    live = WheelMeasurement(angle_rad=0.0, speed_mps=0.1, pulses=10)
    return tuple(None if i == silent else live for i in range(4))


def test_speed_control_neutral_for_a_silent_wheel():
    b = WheelSpeedControl(VEHICLE, 0.1)
    b.set_state(True, False)
    out = _wheel_step(b, SETPOINTS, _wheels(silent=2))
    assert len(out) == 4
    assert out[2] == 0.0
    for i in (0, 1, 3):
        assert out[i] > 0.0  # 0.3 m/s wanted, driving forward
        assert -1.0 <= out[i] <= 1.0


def test_speed_control_live_wheel_error_moves_the_valve():
    slow = WheelSpeedControl(VEHICLE, 0.1)
    fast = WheelSpeedControl(VEHICLE, 0.1)
    sp = WheelSetpoints((0.0,) * 4, (0.3,) * 4)
    for _ in range(30):  # let the reference model settle at the setpoint
        u_slow = _wheel_step(slow, sp, tuple(WheelMeasurement(0.0, 0.2, 0) for _ in range(4)))
        u_fast = _wheel_step(fast, sp, tuple(WheelMeasurement(0.0, 0.4, 0) for _ in range(4)))
    assert u_slow[0] > u_fast[0]


def test_angle_control_neutral_for_a_silent_wheel():
    b = WheelAngleControl(VEHICLE, 0.1)
    b.set_state(True, False)
    out = _wheel_step(b, SETPOINTS, _wheels(silent=0))
    assert out[0] == 0.0
    assert out[1] > 0.0  # wants +0.1 rad, measures 0: steer CCW
    assert out[2] < 0.0 and out[3] < 0.0
    assert out[1] == pytest.approx(6.0 * 0.1)  # P gain 6 valve/rad, nothing in flight yet


def test_angle_control_silent_wheel_does_not_accumulate_commands():
    b = WheelAngleControl(VEHICLE, 0.1)
    ref = WheelAngleControl(VEHICLE, 0.1)
    for _ in range(5):
        _wheel_step(b, SETPOINTS, _wheels(silent=1))
    # Back on the bus: it acts like a fresh controller.
    live = _wheels(silent=-1)
    assert _wheel_step(b, SETPOINTS, live)[1] == pytest.approx(_wheel_step(ref, SETPOINTS, live)[1])


def test_the_hitch_holds_while_its_height_is_unknown():
    b = OperateHitch(VEHICLE)
    assert _hitch(b, True, float("nan")) == 0 and _hitch(b, False, float("nan")) == 0


def test_every_behaviour_steps_on_the_tick_and_what_the_deliberate_layer_gave_it():
    # One contract (issue 14): perceivers and movers step on the Sensed alone, actors on the
    # Sensed and what the tick decided; nothing else goes into a step.
    import inspect

    from rowpilot.behaviours.base import Actor, Mover, Perceiver
    from rowpilot.navigator import Navigator
    from rowpilot.sensors.camera import CameraParams

    nav = Navigator(mission(), VEHICLE, CameraParams(), 0.1)
    kinds = {}
    for b in nav._behaviours:
        kind = next(k for k in (Perceiver, Mover, Actor) if isinstance(b, k))
        params = list(inspect.signature(b.step).parameters)
        assert params == (["sensed", "decided"] if kind is Actor else ["sensed"]), b.name
        kinds[b.name] = kind.__name__
    assert kinds["OperateHitch"] == kinds["WheelAngleControl"] == "Actor"
    assert kinds["CheckActuatorInMidField"] == "Perceiver" and kinds["FollowPath"] == "Mover"


def test_the_gps_lamp_follows_the_gnss_policy_not_every_flicker():
    from rowpilot.behaviours.base import Decided
    from rowpilot.behaviours.operate_lamp import OperateLamp

    lamp = OperateLamp()
    waiting = Decided(None, False, False, False, gnss_working=False)  # type: ignore[arg-type]
    working = Decided(None, False, False, False, gnss_working=True)  # type: ignore[arg-type]
    # RTK fixed again, but not yet for the policy's time: the lamp stays off.
    assert lamp.step(sensed(None), waiting)["gps_accurate"] is False
    assert lamp.step(sensed(None), working)["gps_accurate"] is True
    assert lamp.step(sensed(None, quality=FixQuality.RTK_FLOAT), working)["gps_accurate"] is False
