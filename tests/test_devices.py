"""The one robot over its devices (devices.DeviceRobot): the simulated platform's devices called
directly behave as the CAN devices do behind it — sense builds the tick's Sensed from them,
actuate sends the tick's commands, a command a device cannot take puts the wheels in neutral,
and every device is closed once."""

from __future__ import annotations

import math

import pytest

from rowpilot.devices import DeviceRobot
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.robot import Actuation, RemoteControl
from rowpilot.sensors.gnss_sim import default_gnss
from rowpilot.sim.robot import SimImplements, SimPlatform, SimRobot, SimWheelModules
from rowpilot.vehicle.kinematics import STOP, WheelSetpoints
from rowpilot.vehicle.params import VehicleParams

V = VehicleParams()
FRAME = FieldFrame(51.9875, 5.6610)
START = Pose(10.0, 10.0, math.pi / 2)


def _actuation(steer: list[float], drive: list[float], hitch: int, speed: float) -> Actuation:
    setpoints = WheelSetpoints((0.0,) * 4, (speed,) * 4)
    return Actuation(steer, drive, hitch, {"green": True}, setpoints, None, None, STOP)


def _platform() -> SimPlatform:
    return SimPlatform(V, FRAME, default_gnss(), START, seed=3)


def test_the_simulated_wheel_modules_report_silence_as_the_can_ones_do():
    p = _platform()
    wheels = SimWheelModules(p)
    p.advance(5)
    t = p.clock.now()
    measured = wheels.measurements(t)
    assert len(measured) == 4 and all(m is not None for m in measured)
    assert wheels.silence_s(t) == (0.0, 0.0, 0.0, 0.0)
    p.modules[2].faults = p.modules[2].faults.__class__(silent=True)
    p.advance(10)
    t2 = p.clock.now()
    measured = wheels.measurements(t2)
    assert measured[2] is None and measured[0] is not None
    silence = wheels.silence_s(t2)
    assert silence[2] == pytest.approx(t2 - t) and silence[0] == 0.0


def test_actuate_and_neutral_reach_the_platform_through_the_devices():
    robot = SimRobot(SimPlatform(V, FRAME, default_gnss(), START, seed=1))
    p = robot.platform
    robot.advance_period()
    sensed = robot.sense(RemoteControl(autonomous=True))
    assert sensed.t_s == pytest.approx(robot.now()) and len(sensed.wheels) == 4
    assert sensed.wheel_silence_s == (0.0, 0.0, 0.0, 0.0)

    act = _actuation([0.1, -0.2, 0.3, -0.4], [0.5] * 4, -1, 0.3)
    robot.actuate(act)
    assert p.steer == act.steer_valves and p.drive == act.drive_valves and p.hitch_valve == -1
    assert isinstance(robot.hitch_device, SimImplements) and robot.hitch_device.lamps == {
        "green": True
    }
    robot.neutral()
    assert p.steer == [0.0] * 4 and p.drive == [0.0] * 4 and p.hitch_valve == 0
    assert robot.hitch_height_m == p.hitch.height_m


class _Wheels(SimWheelModules):
    def __init__(self, platform: SimPlatform) -> None:
        super().__init__(platform)
        self.neutrals = 0
        self.closed = 0

    def command(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        raise ValueError("speed 9.9 m/s out of the message's range")

    def neutral(self) -> None:
        self.neutrals += 1
        super().neutral()

    def close(self) -> None:
        self.closed += 1


class _Implements(SimImplements):
    closed = 0

    def close(self) -> None:
        self.closed += 1


def test_a_command_a_device_cannot_take_puts_the_wheels_in_neutral_and_devices_close_once():
    p = _platform()
    wheels, implements = _Wheels(p), _Implements(p)
    robot = DeviceRobot(
        p.gnss, wheels, implements, implements, frame=FRAME, vehicle=V, clock=p.clock, imu=p.imu
    )
    robot.actuate(_actuation([0.0] * 4, [0.0] * 4, 0, 9.9))
    assert robot.command_errors == 1 and wheels.neutrals == 1
    robot.close()
    assert wheels.closed == 1 and implements.closed == 1  # hitch and lamps: one device
