"""The simulated controllers on the CAN bus (the far side of ``hw/can_nodes.py``'s adapters):
:class:`SimWheelModuleNode` puts a :class:`~rowpilot.vehicle.hydraulics.WheelModuleSim` on the
bus (commands in, valves to the module, feedback out, with a silence knob for fault injection);
:class:`SimHitchNode`, :class:`SimLampNode` and :class:`SimImuNode` likewise for the hitch, the
lamps and the IMU. Each steps in the caller's thread (``poll``), stamped with its clock.
"""

from __future__ import annotations

import math

import can

from rowpilot.hw.can_bus import (
    PGN_PROPRIETARY_A,
    WHEEL_ADDRESSES,
    Address,
    HitchCommand,
    HitchStatus,
    HitchValve,
    ImuAttitude,
    LampCommand,
    Message,
    WheelCommand,
    WheelFeedback,
)
from rowpilot.hw.can_nodes import PGN_DA_MASK, CanNode
from rowpilot.sensors.imu import ImuSim
from rowpilot.vehicle.hitch import HitchSim
from rowpilot.vehicle.hydraulics import WheelModuleSim
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vehicle.wheel_control import WheelAnglePSmith, WheelSpeedPI

#: A controller that has had no command for this long puts its valves in neutral: two missed
#: 10 Hz ticks and a half (the mirror image of the navigation side's 200 ms).
COMMAND_TIMEOUT_S = 0.25


# --- simulated controllers ----------------------------------------------------------------


class SimWheelModuleNode(CanNode):
    """A wheel module's micro-controller on the bus, in front of a simulated module.

    Each :meth:`step` (one dynamics step of the module's ``dt_s``) takes the commands off the
    bus, drives the module's valves — with the command's openings; with its own P + Smith
    angle and PI speed controllers on the setpoints when the openings are "not available";
    neutral when no command has come for ``command_timeout_s`` — steps the module, and sends
    a feedback frame every ``feedback_period_s`` unless silent.

    Fault knobs: ``silent`` (no feedback, as the module's ``faults.silent`` too; the wheel
    keeps obeying its valves) and ``deaf`` (commands are not received: the watchdog then
    neutralises the valves).

    Args:
        bus: the bus (the node takes this module's commands from it).
        wheel: wheel index in WHEELS order.
        module: the simulated hydraulic module.
        vehicle: vehicle figures (for the module's own controllers).
        dt_s: the module's step.
        feedback_period_s: feedback interval (50 Hz).
        command_timeout_s: the valve watchdog.
    """

    def __init__(
        self,
        bus: can.BusABC,
        wheel: int,
        module: WheelModuleSim,
        vehicle: VehicleParams,
        dt_s: float,
        *,
        feedback_period_s: float = 0.02,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
    ) -> None:
        address = WHEEL_ADDRESSES[wheel]
        command = (PGN_PROPRIETARY_A << 8) | (address << 8)
        super().__init__(bus, None, (command, PGN_DA_MASK))
        self.wheel = wheel
        self.address = address
        self.module = module
        self.dt_s = dt_s
        self.feedback_period_s = feedback_period_s
        self.command_timeout_s = command_timeout_s
        self.silent = False
        self.deaf = False
        self.command: WheelCommand | None = None
        self.mode = "neutral"
        self.valves = (0.0, 0.0)
        self.commands_received = 0
        self.feedback_sent = 0
        self._command_s = -math.inf
        self._now = 0.0
        self._next_feedback_s = 0.0
        self._angle_ctl = WheelAnglePSmith(vehicle, dt_s)
        self._speed_ctl = WheelSpeedPI(vehicle, dt_s)

    def _handle(self, msg: Message, t_s: float) -> bool:
        if not isinstance(msg, WheelCommand) or msg.wheel != self.wheel:
            return False
        self.command = msg
        self._command_s = t_s
        self.commands_received += 1
        return True

    def step(self, now_s: float) -> None:
        """One dynamics step at simulated time ``now_s``."""
        self._now = now_s
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            if not self.deaf:
                self._take(msg, now_s)
        steer, drive = self._valves(now_s)
        self.valves = (steer, drive)
        self.module.step(steer, drive)
        if now_s + 1e-9 >= self._next_feedback_s:
            self._next_feedback_s = now_s + self.feedback_period_s
            self._feedback()

    def _valves(self, now_s: float) -> tuple[float, float]:
        c = self.command
        if c is None or now_s - self._command_s > self.command_timeout_s:
            self.mode = "neutral"
            return 0.0, 0.0
        m = self.module
        if c.steer_valve is not None:
            steer = c.steer_valve
        elif c.angle_rad is not None:
            steer = self._angle_ctl.update(c.angle_rad, m.measured_angle_rad())
        else:
            steer = 0.0
        if c.drive_valve is not None:
            drive = c.drive_valve
        elif c.speed_mps is not None:
            drive = self._speed_ctl.update(c.speed_mps, m.measured_speed_mps())
        else:
            drive = 0.0
        own = c.steer_valve is None or c.drive_valve is None
        self.mode = "setpoints" if own else "valves"
        return steer, drive

    def _feedback(self) -> None:
        if self.silent:
            return
        meas = self.module.measurement()
        if meas is None:  # the module's own silence fault
            return
        a = max(-3.2, min(3.2255, meas.angle_rad))
        s = max(-32.0, min(32.255, meas.speed_mps))
        if self._send(WheelFeedback(self.wheel, a, s, meas.pulses), self.address):
            self.feedback_sent += 1


class SimHitchNode(CanNode):
    """The hitch valve controller on the bus, in front of a simulated hitch: commands in,
    the on/off valve to the cylinder (neutral after ``command_timeout_s`` without a command),
    status out every ``status_period_s`` unless ``silent``."""

    def __init__(
        self,
        bus: can.BusABC,
        hitch: HitchSim,
        *,
        status_period_s: float = 0.05,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
    ) -> None:
        command = (PGN_PROPRIETARY_A << 8) | (Address.HITCH << 8)
        super().__init__(bus, None, (command, PGN_DA_MASK))
        self.hitch = hitch
        self.status_period_s = status_period_s
        self.command_timeout_s = command_timeout_s
        self.silent = False
        self.command: HitchCommand | None = None
        self.valve = HitchValve.HOLD
        self._command_s = -math.inf
        self._next_status_s = 0.0

    def _handle(self, msg: Message, t_s: float) -> bool:
        if not isinstance(msg, HitchCommand):
            return False
        self.command = msg
        self._command_s = t_s
        return True

    def step(self, now_s: float, dt_s: float) -> None:
        """One dynamics step."""
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            self._take(msg, now_s)
        c = self.command
        fresh = c is not None and now_s - self._command_s <= self.command_timeout_s
        self.valve = c.valve if c is not None and fresh else HitchValve.HOLD
        self.hitch.step(self.valve.sign, dt_s)
        if now_s + 1e-9 >= self._next_status_s:
            self._next_status_s = now_s + self.status_period_s
            if not self.silent:
                self._send(HitchStatus(self.hitch.height_m, self.valve), Address.HITCH)


class SimLampNode(CanNode):
    """The lamp controller on the bus: keeps the lamps the last command switched."""

    def __init__(self, bus: can.BusABC) -> None:
        command = (PGN_PROPRIETARY_A << 8) | (Address.LAMPS << 8)
        super().__init__(bus, None, (command, PGN_DA_MASK))
        self.lamps: dict[str, bool] = {}

    def _handle(self, msg: Message, t_s: float) -> bool:
        if not isinstance(msg, LampCommand):
            return False
        self.lamps.update(msg.as_dict())
        return True

    def step(self, now_s: float) -> None:
        """Take the commands waiting."""
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            self._take(msg, now_s)


class SimImuNode(CanNode):
    """The IMU on the bus, in front of a simulated IMU: each :meth:`step` sends the samples it
    took since the last one (unless ``silent``)."""

    def __init__(self, bus: can.BusABC, imu: ImuSim) -> None:
        super().__init__(bus, None, (0, 0xFFFFFFFF))  # listens to nothing
        self.imu = imu
        self.silent = False
        self.sent = 0
        self._last_t_s = -math.inf

    def _handle(self, msg: Message, t_s: float) -> bool:
        return False

    def step(self, now_s: float) -> None:
        """Send the samples taken since the last step."""
        for r in self.imu.since(self._last_t_s):
            self._last_t_s = r.t_s
            if self.silent:
                continue
            roll = max(-3.2, min(3.2255, r.roll_rad))
            pitch = max(-3.2, min(3.2255, r.pitch_rad))
            if self._send(ImuAttitude(roll, pitch), Address.IMU):
                self.sent += 1
        while self.bus.recv(timeout=0.0) is not None:
            pass  # nothing is for the IMU: keep its queue empty
