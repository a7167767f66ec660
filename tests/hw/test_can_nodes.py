"""The CAN nodes on python-can's virtual bus: the wheel modules driven through the bus in both
command modes, a silent module detected after 200 ms and not before, the modules' watchdog, the
hitch and the lamps, the receive thread, and a failing bus."""

from __future__ import annotations

import itertools
import math
import random
import time

import can
import pytest

from rowpilot.behaviours.stop_on_emergency import StopOnEmergency
from rowpilot.clock import SimClock
from rowpilot.hw.can_bus import HitchValve
from rowpilot.hw.can_nodes import (
    SILENCE_TIMEOUT_S,
    CanImplements,
    CanImu,
    CanWheelModules,
    open_bus,
)
from rowpilot.robot import RemoteControl, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.imu import ImuParams, ImuSim
from rowpilot.sim.can_nodes import (
    COMMAND_TIMEOUT_S,
    SimHitchNode,
    SimImuNode,
    SimLampNode,
    SimWheelModuleNode,
)
from rowpilot.vehicle.hitch import HitchSim
from rowpilot.vehicle.hydraulics import WheelModuleFaults, WheelModuleSim
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vehicle.wheel_control import WheelAnglePSmith, WheelSpeedPI

DT = 0.02  # the simulator's dynamics step
TICK = 5  # a navigation tick every 5 steps: 10 Hz
_channels = itertools.count()


class Rig:
    """The navigation computer's adapter and four simulated wheel modules on one channel."""

    def __init__(self) -> None:
        channel = f"wheels-{next(_channels)}"
        self.clock = SimClock(DT)
        self.v = VehicleParams()
        self.wheels = CanWheelModules(open_bus("virtual", channel), clock=self.clock)
        self.modules = [WheelModuleSim(self.v, DT, random.Random(i)) for i in range(4)]
        self.nodes = [
            SimWheelModuleNode(open_bus("virtual", channel), i, m, self.v, DT)
            for i, m in enumerate(self.modules)
        ]

    def step(self) -> float:
        t = self.clock.advance()
        for n in self.nodes:
            n.step(t)
        self.wheels.poll()
        return t

    def close(self) -> None:
        self.wheels.close()
        for n in self.nodes:
            n.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def test_wheels_follow_the_pxi_valve_commands_through_the_bus(rig):
    # WheelAngleControl and WheelSpeedControl on the navigation computer, as in the paper.
    angle_ctl = [WheelAnglePSmith(rig.v, TICK * DT) for _ in range(4)]
    speed_ctl = [WheelSpeedPI(rig.v, TICK * DT) for _ in range(4)]
    angles, speeds = [0.3, -0.3, 0.2, -0.2], [0.3, 0.3, 0.3, 0.3]
    for k in range(200):
        if k % TICK == 0:
            meas = rig.wheels.measurements()
            steer = [
                c.update(a, m.angle_rad if m else 0.0)
                for c, a, m in zip(angle_ctl, angles, meas, strict=True)
            ]
            drive = [
                c.update(s, m.speed_mps if m else 0.0)
                for c, s, m in zip(speed_ctl, speeds, meas, strict=True)
            ]
            assert rig.wheels.command(angles, speeds, steer, drive) == 4
        rig.step()
    assert all(n.mode == "valves" for n in rig.nodes)
    for m, a, s in zip(rig.modules, angles, speeds, strict=True):
        assert m.angle_rad == pytest.approx(a, abs=math.radians(1.5))
        assert m.speed_mps == pytest.approx(s, abs=0.03)
    meas = rig.wheels.measurements()
    assert all(x is not None and abs(x.speed_mps - 0.3) < 0.03 for x in meas)
    assert all(x is not None and x.pulses > 0 for x in meas)


def test_modules_close_their_own_loops_on_setpoints_alone(rig):
    angles, speeds = [0.5, 0.5, -0.5, -0.5], [-0.2, -0.2, -0.2, -0.2]
    for k in range(200):
        if k % TICK == 0:
            rig.wheels.command(angles, speeds)
        rig.step()
    assert all(n.mode == "setpoints" for n in rig.nodes)
    for m, a, s in zip(rig.modules, angles, speeds, strict=True):
        assert m.angle_rad == pytest.approx(a, abs=math.radians(1.5))
        assert m.speed_mps == pytest.approx(s, abs=0.03)


def run_with_a_silence(rig, wheel: int, silent_from_s: float, until_s: float, fault):
    """Command at 10 Hz; return per step (t, silent modules, the adapter's measurements)."""
    out = []
    k = 0
    while rig.clock.now() < until_s - 1e-9:
        if k % TICK == 0:
            rig.wheels.command([0.0] * 4, [0.3] * 4)
        if rig.clock.now() >= silent_from_s - 1e-9:
            fault(rig, wheel)
        t = rig.step()
        out.append((t, rig.wheels.silent_modules(), rig.wheels.measurements()))
        k += 1
    return out


@pytest.mark.parametrize(
    "fault",
    [
        lambda rig, i: setattr(rig.nodes[i], "silent", True),  # the node's knob
        lambda rig, i: setattr(rig.modules[i], "faults", WheelModuleFaults(silent=True)),
    ],
    ids=["node-silent", "module-fault"],
)
def test_a_silent_module_is_reported_after_200_ms_and_not_before(rig, fault):
    trace = run_with_a_silence(rig, 2, silent_from_s=1.0, until_s=1.6, fault=fault)
    last_heard = rig.wheels.last_heard_s()[2]
    assert last_heard == pytest.approx(1.0)  # its last frame: the step to 1.0 s
    detected = [t for t, silent, _ in trace if 2 in silent]
    assert detected and all(2 in silent for t, silent, _ in trace if t >= detected[0])
    assert SILENCE_TIMEOUT_S < detected[0] - last_heard <= SILENCE_TIMEOUT_S + DT + 1e-9
    for t, silent, meas in trace:
        assert set(silent) <= {2}  # the others are never silent
        if t - last_heard <= SILENCE_TIMEOUT_S - 1e-9:
            assert silent == () and meas[2] is not None
        if 2 in silent:
            assert meas[2] is None  # what the core sees of a silent module
    assert rig.wheels.silence_s()[2] == pytest.approx(1.6 - last_heard)


def test_the_silence_engages_stop_on_emergency(rig):
    stop = StopOnEmergency()
    trace = run_with_a_silence(rig, 1, 0.5, 1.0, lambda r, i: setattr(r.nodes[i], "silent", True))
    engaged_at = None
    for t, _, meas in trace:
        sensed = Sensed(
            t_s=t,
            pose=None,
            gnss_quality=FixQuality.RTK_FIXED,
            gnss_age_s=0.0,
            wheels=meas,
            wheel_silence_s=rig.wheels.silence_s(t),
            remote=RemoteControl(),
        )
        if stop.step(sensed).engaged and engaged_at is None:
            engaged_at = t
    assert engaged_at is not None and 0.2 < engaged_at - 0.5 <= 0.25
    assert "CAN communication error: wheel module 1 silent" in stop.active["can"]


def test_a_module_without_commands_puts_its_valves_in_neutral(rig):
    for k in range(80):
        if k % TICK == 0:
            rig.wheels.command([0.0] * 4, [0.5] * 4, [0.0] * 4, [0.25] * 4)
        if k == 50:
            rig.nodes[3].deaf = True  # from the step to 1.02 s it hears nothing
        t = rig.step()
        # Its last command came with the tick before the step to 0.92 s (k = 45).
        if t - 0.92 <= COMMAND_TIMEOUT_S - 1e-9:
            assert rig.nodes[3].valves == (0.0, 0.25) and rig.nodes[3].mode == "valves"
        else:
            assert rig.nodes[3].valves == (0.0, 0.0) and rig.nodes[3].mode == "neutral"
    assert all(n.valves == (0.0, 0.25) for n in rig.nodes[:3])
    rig.wheels.neutral()
    rig.step()
    assert all(n.valves == (0.0, 0.0) for n in rig.nodes[:3])


def test_hitch_and_lamps_through_the_bus():
    channel = f"implements-{next(_channels)}"
    clock = SimClock(DT)
    v = VehicleParams()
    pxi = CanImplements(open_bus("virtual", channel), clock=clock)
    hitch = SimHitchNode(open_bus("virtual", channel), HitchSim(v))
    lamps = SimLampNode(open_bus("virtual", channel))
    try:
        assert math.isnan(pxi.hitch_height_m)
        for k in range(100):
            if k % TICK == 0:
                pxi.command_hitch(-1 if k < 50 else 0, v.hitch_min_m)
                pxi.command_lamps({"autonomous": True, "manual": False, "emergency": k >= 50})
            t = clock.advance()
            hitch.step(t, DT)
            lamps.step(t)
            pxi.poll()
        assert hitch.valve is HitchValve.HOLD
        assert hitch.hitch.height_m == pytest.approx(
            v.hitch_max_m - 1.0 * v.hitch_speed_mps, abs=0.005
        )
        assert pxi.hitch_height_m == pytest.approx(hitch.hitch.height_m, abs=1e-3)
        assert pxi.hitch_silence_s() <= 0.05 + 1e-9
        assert lamps.lamps == {"autonomous": True, "manual": False, "emergency": True}
        assert hitch.command is not None and hitch.command.target_height_m == pytest.approx(0.05)
    finally:
        for node in (pxi, hitch, lamps):
            node.close()


def test_the_receive_thread_stamps_arrivals_on_the_wall_clock():
    channel = f"thread-{next(_channels)}"
    v = VehicleParams()
    wheels = CanWheelModules(open_bus("virtual", channel)).start()
    node = SimWheelModuleNode(
        open_bus("virtual", channel), 0, WheelModuleSim(v, DT, random.Random(0)), v, DT
    )
    try:
        for k in range(10):
            node.step(k * DT)
            time.sleep(DT)
        end = time.monotonic() + 2.0
        while wheels.feedback()[0] is None and time.monotonic() < end:
            time.sleep(0.005)
        assert wheels.feedback()[0] is not None
        assert wheels.silence_s()[0] < 0.2
    finally:
        wheels.close()
        node.close()


class _BrokenBus:
    """A bus whose transmit queue is full (ENOBUFS on a socketcan bus that is off)."""

    def send(self, msg, timeout=None):
        raise can.CanOperationError("Transmit buffer full")

    def recv(self, timeout=None):
        return None

    def shutdown(self):
        pass


def test_a_failing_bus_is_counted_not_raised():
    wheels = CanWheelModules(_BrokenBus(), clock=SimClock(DT))  # type: ignore[arg-type]
    assert wheels.command([0.0] * 4, [0.0] * 4) == 0
    assert wheels.send_errors == 4
    with pytest.raises(ValueError, match=r"wheel angle setpoint 9\.0 outside"):
        wheels.command([9.0, 0.0, 0.0, 0.0], [0.0] * 4)  # a bad value is a bug: it raises
    assert wheels.send_errors == 4


def test_the_imu_through_the_bus():
    channel = f"imu-{next(_channels)}"
    clock = SimClock(DT)
    nav = CanImu(open_bus("virtual", channel), clock=clock)
    imu = ImuSim(ImuParams(roll_sigma_deg=0.0, pitch_sigma_deg=0.0), random.Random(0))
    node = SimImuNode(open_bus("virtual", channel), imu)
    try:
        assert nav.latest(clock.now()) is None
        for _ in range(10):
            t = clock.advance()
            imu.sample(t, math.radians(5.0), math.radians(-2.0))
            node.step(t)
            nav.poll()
        got = nav.latest(clock.now())
        assert got is not None and got.t_s == pytest.approx(clock.now())
        assert math.degrees(got.roll_rad) == pytest.approx(5.03, abs=0.01)  # with its bias
        assert math.degrees(got.pitch_rad) == pytest.approx(-2.03, abs=0.01)
        assert node.sent == 10 and nav.frames_received == 10
        node.silent = True
        for _ in range(11):
            t = clock.advance()
            imu.sample(t, 0.0, 0.0)
            node.step(t)
            nav.poll()
        assert nav.latest(clock.now()) is None  # older than 0.2 s
        assert nav.silence_s() == pytest.approx(0.22)
    finally:
        nav.close()
        node.close()
