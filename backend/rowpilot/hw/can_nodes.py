"""CAN nodes over python-can: the navigation computer's adapters and the simulated controllers.

Navigation side (the paper's PXI):

* :class:`CanWheelModules` — sends each tick's wheel commands, keeps every module's latest
  feedback with its arrival time, and reports the modules silent for more than 200 ms (the
  paper's CAN communication error, StopOnEmergency's ``can`` source);
* :class:`CanImplements` — the hitch (command out, height in) and the lamp tower (out);
* :class:`CanImu` — the IMU's roll and pitch (in), for roll compensation.

Simulator side: :class:`SimWheelModuleNode` puts a :class:`WheelModuleSim` on the bus (commands
in, valves to the module, feedback out, with a silence knob for fault injection);
:class:`SimHitchNode`, :class:`SimLampNode` and :class:`SimImuNode` likewise for the hitch, the
lamps and the IMU.

Each node owns its bus object — on Linux a socketcan socket (``can.Bus(interface="socketcan",
channel="can0")``; several sockets on one interface each see every frame), in tests python-can's
``interface="virtual"`` on a shared channel name. A node filters by identifier and mask itself,
before decoding: python-can's own filters are applied in software for most interfaces, and then
a receive with a zero timeout returns None at the first frame they reject, so a node could not
drain its queue in one go. On socketcan, ``bus_filters=True`` also installs them in the kernel.

Time is injected. A frame's arrival is stamped with the node's clock when it is taken off the
bus: by :meth:`poll` in the caller's thread (the simulator: deterministic, stamped at the poll),
or by the receive thread that :meth:`start` runs (hardware: stamped within the thread's
50 ms wait). python-can's own timestamps are on another clock and are not used.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Mapping, Sequence
from typing import Any, Self

import can

from rowpilot.clock import Clock, WallClock
from rowpilot.hw.can_bus import (
    PGN_HITCH_STATUS,
    PGN_IMU_ATTITUDE,
    PGN_PROPRIETARY_A,
    PGN_WHEEL_FEEDBACK,
    WHEEL_ADDRESSES,
    Address,
    Frame,
    HitchCommand,
    HitchStatus,
    HitchValve,
    ImuAttitude,
    LampCommand,
    Message,
    WheelCommand,
    WheelFeedback,
    decode,
    encode,
)
from rowpilot.sensors.imu import MAX_ATTITUDE_AGE_S, AttitudeReading, ImuSim
from rowpilot.vehicle.hitch import HitchSim
from rowpilot.vehicle.hydraulics import WheelMeasurement, WheelModuleSim
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vehicle.wheel_control import WheelAnglePSmith, WheelSpeedPI

log = logging.getLogger("rowpilot.hw")

#: A wheel module silent for longer than this is a CAN communication error (paper §3.6).
SILENCE_TIMEOUT_S = 0.2
#: A controller that has had no command for this long puts its valves in neutral: two missed
#: 10 Hz ticks and a half (the mirror image of the navigation side's 200 ms).
COMMAND_TIMEOUT_S = 0.25
#: Mask over PGN and destination (bits 8–25), ignoring priority and source.
_PGN_DA_MASK = 0x03FFFF00


def open_bus(interface: str = "socketcan", channel: str = "can0", **kwargs: Any) -> can.BusABC:
    """A python-can bus: ``socketcan``/``can0`` on the robot, ``virtual`` in tests."""
    return can.Bus(interface=interface, channel=channel, **kwargs)


def to_message(frame: Frame) -> can.Message:
    """A python-can message of a frame (29-bit identifier)."""
    return can.Message(arbitration_id=frame.arbitration_id, is_extended_id=True, data=frame.data)


def from_message(msg: can.Message) -> Frame | None:
    """The frame of a python-can message; None for 11-bit, remote and error frames."""
    if not msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
        return None
    return Frame(msg.arbitration_id, bytes(msg.data))


class _Node:
    """A bus, its receive path (poll or thread), its identifier filter, and a send that never
    raises."""

    def __init__(
        self,
        bus: can.BusABC,
        clock: Clock | None,
        accept: tuple[int, int],
        bus_filters: bool = False,
    ) -> None:
        self.bus = bus
        self.clock: Clock = clock or WallClock()
        self.frames_received = 0
        self.frames_ignored = 0
        self.send_errors = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._accept_id, self._accept_mask = accept[0] & accept[1], accept[1]
        if bus_filters:
            bus.set_filters([{"can_id": accept[0], "can_mask": accept[1], "extended": True}])

    def _send(self, msg: Message, source: int = Address.PXI) -> bool:
        try:
            self.bus.send(to_message(encode(msg, source)))
        except can.CanError as exc:
            # The bus may be off or its queue full: the other side's watchdog and silence
            # detection handle a lost frame; the control loop must not die of it.
            self.send_errors += 1
            if self.send_errors == 1:
                log.warning("CAN send failed: %s", exc)
            return False
        return True

    def poll(self) -> int:
        """Take every frame waiting on the bus (stamped now); returns how many."""
        n = 0
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                return n
            self._take(msg, self.clock.now())
            n += 1

    def _take(self, msg: can.Message, t_s: float) -> None:
        if (msg.arbitration_id & self._accept_mask) != self._accept_id:
            return  # another node's traffic
        frame = from_message(msg)
        decoded = decode(frame) if frame is not None else None
        with self._lock:
            self.frames_received += 1
            if decoded is None or not self._handle(decoded, t_s):
                self.frames_ignored += 1

    def _handle(self, msg: Message, t_s: float) -> bool:
        """Use a decoded message; False if it is not for this node."""
        raise NotImplementedError

    def start(self) -> Self:
        """Receive in a thread of its own instead of by :meth:`poll` (hardware)."""
        self._thread = threading.Thread(target=self._run, name="can-rx", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(timeout=0.05)
            except can.CanError:
                log.exception("CAN receive failed")
                self._stop.wait(0.1)
                continue
            if msg is not None:
                self._take(msg, self.clock.now())

    def close(self) -> None:
        """Stop the receive thread and shut the bus down."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        with contextlib.suppress(Exception):
            self.bus.shutdown()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CanWheelModules(_Node):
    """The navigation computer's side of the four wheel modules.

    Args:
        bus: the bus (the adapter takes the modules' feedback from it).
        clock: stamps arrivals; the silence is measured on it (default: monotonic).
        silence_timeout_s: a module silent for longer than this is reported silent.
        source: the address commands are sent from.
        bus_filters: also install the identifier filter on the bus (socketcan: in the kernel).
    """

    def __init__(
        self,
        bus: can.BusABC,
        *,
        clock: Clock | None = None,
        silence_timeout_s: float = SILENCE_TIMEOUT_S,
        source: int = Address.PXI,
        bus_filters: bool = False,
    ) -> None:
        # Feedback 0xFF10 from 0x90–0x93: the two low address bits are free.
        feedback = (PGN_WHEEL_FEEDBACK << 8) | WHEEL_ADDRESSES[0]
        super().__init__(bus, clock, (feedback, 0x03FFFFFC), bus_filters)
        self.silence_timeout_s = silence_timeout_s
        self.source = source
        n = len(WHEEL_ADDRESSES)
        start = self.clock.now()
        # Never heard counts from the adapter's start: a module that never speaks is silent.
        self._heard_s = [start] * n
        self._latest: list[WheelFeedback | None] = [None] * n

    def _handle(self, msg: Message, t_s: float) -> bool:
        if not isinstance(msg, WheelFeedback):
            return False
        self._latest[msg.wheel] = msg
        self._heard_s[msg.wheel] = t_s
        return True

    # -- out --

    def command(
        self,
        angles_rad: Sequence[float | None],
        speeds_mps: Sequence[float | None],
        steer_valves: Sequence[float | None] | None = None,
        drive_valves: Sequence[float | None] | None = None,
    ) -> int:
        """Send one WheelCommand to each module (WHEELS order); returns how many went out.

        Args:
            angles_rad, speeds_mps: the four wheels' setpoints.
            steer_valves, drive_valves: the valve openings WheelAngleControl and
                WheelSpeedControl computed; None: the modules close their own loops.

        Raises:
            ValueError: a value outside its range (nothing is sent then).
        """
        n = len(WHEEL_ADDRESSES)
        sv = list(steer_valves) if steer_valves is not None else [None] * n
        dv = list(drive_valves) if drive_valves is not None else [None] * n
        msgs = [
            WheelCommand(i, a, s, v1, v2)
            for i, (a, s, v1, v2) in enumerate(zip(angles_rad, speeds_mps, sv, dv, strict=True))
        ]
        for m in msgs:
            encode(m, self.source)  # validate all before sending any
        return sum(self._send(m, self.source) for m in msgs)

    def neutral(self) -> int:
        """Every valve to neutral now (the emergency stop's hardware path)."""
        n = len(WHEEL_ADDRESSES)
        return self.command([None] * n, [0.0] * n, [0.0] * n, [0.0] * n)

    # -- in --

    def feedback(self) -> tuple[WheelFeedback | None, ...]:
        """Each module's latest feedback (None before the first)."""
        with self._lock:
            return tuple(self._latest)

    def last_heard_s(self) -> tuple[float, ...]:
        """When each module was last heard (the adapter's start if never)."""
        with self._lock:
            return tuple(self._heard_s)

    def silence_s(self, now_s: float | None = None) -> tuple[float, ...]:
        """Per module, the time since its last feedback (Sensed.wheel_silence_s)."""
        t = self.clock.now() if now_s is None else now_s
        return tuple(t - h for h in self.last_heard_s())

    def silent_modules(self, now_s: float | None = None) -> tuple[int, ...]:
        """The modules silent for more than ``silence_timeout_s`` (a CAN communication
        error), as wheel indices."""
        return tuple(i for i, s in enumerate(self.silence_s(now_s)) if s > self.silence_timeout_s)

    def measurements(self, now_s: float | None = None) -> tuple[WheelMeasurement | None, ...]:
        """Each module's latest measurement as the core takes it (Sensed.wheels): None for a
        silent module, or one whose sensors report "not available"."""
        silent = set(self.silent_modules(now_s))
        out: list[WheelMeasurement | None] = []
        for i, fb in enumerate(self.feedback()):
            if fb is None or i in silent or fb.angle_rad is None or fb.speed_mps is None:
                out.append(None)
            else:
                out.append(WheelMeasurement(fb.angle_rad, fb.speed_mps, fb.pulses))
        return tuple(out)


class CanImplements(_Node):
    """The navigation computer's side of the hitch controller and the lamp controller.

    Args:
        bus: the bus (the adapter takes the hitch status from it).
        clock: stamps arrivals (default: monotonic).
        source: the address commands are sent from.
        bus_filters: also install the identifier filter on the bus (socketcan: in the kernel).
    """

    def __init__(
        self,
        bus: can.BusABC,
        *,
        clock: Clock | None = None,
        source: int = Address.PXI,
        bus_filters: bool = False,
    ) -> None:
        status = (PGN_HITCH_STATUS << 8) | Address.HITCH
        super().__init__(bus, clock, (status, 0x03FFFFFF), bus_filters)
        self.source = source
        self._status: HitchStatus | None = None
        self._heard_s = self.clock.now()

    def _handle(self, msg: Message, t_s: float) -> bool:
        if not isinstance(msg, HitchStatus):
            return False
        self._status = msg
        self._heard_s = t_s
        return True

    def command_hitch(self, valve: int, target_height_m: float | None = None) -> bool:
        """Send the hitch valve (+1 up, −1 down, 0 hold) and, optionally, the target height."""
        return self._send(HitchCommand(HitchValve.of(valve), target_height_m), self.source)

    def command_lamps(self, lamps: Mapping[str, bool]) -> bool:
        """Send the lamp states (OperateLamp's dict)."""
        return self._send(LampCommand.of(lamps), self.source)

    @property
    def hitch(self) -> HitchStatus | None:
        """The latest hitch status (None before the first)."""
        with self._lock:
            return self._status

    @property
    def hitch_height_m(self) -> float:
        """The latest measured hitch height; nan before the first or on a sensor fault."""
        s = self.hitch
        return math.nan if s is None or s.height_m is None else s.height_m

    def hitch_silence_s(self, now_s: float | None = None) -> float:
        """Time since the hitch controller was last heard."""
        t = self.clock.now() if now_s is None else now_s
        with self._lock:
            return t - self._heard_s


class CanImu(_Node):
    """The navigation computer's side of the IMU: its latest roll and pitch, stamped on
    arrival; an :class:`~rowpilot.sensors.imu.AttitudeSource`.

    Args:
        bus: the bus (the adapter takes the IMU's frames from it).
        clock: stamps arrivals (default: monotonic).
        max_age_s: an attitude older than this is not handed out.
        bus_filters: also install the identifier filter on the bus (socketcan: in the kernel).
    """

    def __init__(
        self,
        bus: can.BusABC,
        *,
        clock: Clock | None = None,
        max_age_s: float = MAX_ATTITUDE_AGE_S,
        bus_filters: bool = False,
    ) -> None:
        attitude = (PGN_IMU_ATTITUDE << 8) | Address.IMU
        super().__init__(bus, clock, (attitude, 0x03FFFFFF), bus_filters)
        self.max_age_s = max_age_s
        self._latest: AttitudeReading | None = None
        self._heard_s = self.clock.now()

    def _handle(self, msg: Message, t_s: float) -> bool:
        if not isinstance(msg, ImuAttitude):
            return False
        self._heard_s = t_s
        if msg.roll_rad is not None and msg.pitch_rad is not None:
            self._latest = AttitudeReading(t_s, msg.roll_rad, msg.pitch_rad)
        return True

    def latest(self, now_s: float) -> AttitudeReading | None:
        """The latest attitude, if younger than ``max_age_s`` (AttitudeSource)."""
        with self._lock:
            r = self._latest
        return r if r is not None and now_s - r.t_s <= self.max_age_s else None

    def silence_s(self, now_s: float | None = None) -> float:
        """Time since the IMU was last heard."""
        t = self.clock.now() if now_s is None else now_s
        with self._lock:
            return t - self._heard_s


# --- simulated controllers ----------------------------------------------------------------


class SimWheelModuleNode(_Node):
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
        super().__init__(bus, None, (command, _PGN_DA_MASK))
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


class SimHitchNode(_Node):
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
        super().__init__(bus, None, (command, _PGN_DA_MASK))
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


class SimLampNode(_Node):
    """The lamp controller on the bus: keeps the lamps the last command switched."""

    def __init__(self, bus: can.BusABC) -> None:
        command = (PGN_PROPRIETARY_A << 8) | (Address.LAMPS << 8)
        super().__init__(bus, None, (command, _PGN_DA_MASK))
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


class SimImuNode(_Node):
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
