"""CAN nodes over python-can: the navigation computer's adapters.

Navigation side (the paper's PXI):

* :class:`CanWheelModules` — sends each tick's wheel commands, keeps every module's latest
  feedback with its arrival time, and reports the modules silent for more than 200 ms (the
  paper's CAN communication error, StopOnEmergency's ``can`` source);
* :class:`CanImplements` — the hitch (command out, height in) and the lamp tower (out);
* :class:`CanImu` — the IMU's roll and pitch (in), for roll compensation.

The simulated controllers on the other end of the bus are ``sim/can_nodes.py``'s, on the same
:class:`CanNode` base.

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
from rowpilot.sensors.imu import MAX_ATTITUDE_AGE_S, AttitudeReading
from rowpilot.vehicle.hydraulics import WheelMeasurement

log = logging.getLogger("rowpilot.hw")

#: A wheel module silent for longer than this is a CAN communication error (paper §3.6).
SILENCE_TIMEOUT_S = 0.2
#: Mask over PGN and destination (bits 8–25), ignoring priority and source.
PGN_DA_MASK = 0x03FFFF00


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


class CanNode:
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


class CanWheelModules(CanNode):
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


class CanImplements(CanNode):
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


class CanImu(CanNode):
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
