"""The robot's CAN message set (paper §2.2: nine controllers on a CAN bus under ISO 11783).
Pure: identifiers and payloads, no bus.

Identifiers are ISO 11783 / SAE J1939 29-bit: priority (3 bits), extended data page, data page,
PDU format PF, PDU specific PS, source address SA. All of Rowpilot's messages lie in the
proprietary PGN ranges:

* commands from the navigation computer (the PXI) to ONE controller are **Proprietary A**,
  PGN 0xEF00 (PDU1), with the controller's address in PS. Proprietary A has a single PGN, so
  the destination's kind fixes the layout: each controller accepts exactly one Proprietary A
  message from the PXI (no multiplexer byte is needed, and all eight bytes carry data);
* what a controller reports to everyone is **Proprietary B**, PDU2 broadcast, PGN
  0xFF00–0xFFFF; the group extension names the message and SA tells which wheel sent it.

Addresses are fixed in the self-configurable range 128–247 (no ISO 11783-5 address claim: the
robot's network is closed). Payloads follow J1939 conventions: 8 bytes, little-endian, unsigned
raw values with a resolution and an offset, raw 0xFB00–0xFFFF (1 byte: 0xFB–0xFF) not a value
(0xFE.. error, 0xFF.. not available: both decode to None), unused bytes 0xFF, 2-bit states
(00 off, 01 on, 11 not available). Encoding a value outside its range raises ValueError:
a command must never be silently clipped.

The message table (docs/hardware.md lists it with rates and examples):

==================  ========  ======  ==========  ============  ==========================
message             PGN       prio    source      destination   rate
==================  ========  ======  ==========  ============  ==========================
WheelCommand        0xEF00    3       PXI 0x80    wheel module  every control tick (10 Hz)
WheelFeedback       0xFF10    3       wheel 0x9i  global        50 Hz
HitchCommand        0xEF00    3       PXI 0x80    hitch 0xA0    every control tick
HitchStatus         0xFF20    3       hitch 0xA0  global        20 Hz
LampCommand         0xEF00    6       PXI 0x80    lamps 0xA8    every control tick
ImuAttitude         0xFF30    3       IMU 0xB0    global        50 Hz
==================  ========  ======  ==========  ============  ==========================

Wheel commands carry both the wheel angle and speed setpoints and the valve openings that the
PXI's WheelAngleControl and WheelSpeedControl computed from them (the paper runs those
behaviours on the PXI, §2.3). A module drives its valves with the openings; when they are "not
available" (0xFFFF) it closes the loops itself on the setpoints (a module with its own
controller). Wheel feedback carries the measured angle (the 1° sensor), the speed the module's
capture timer measures from the 100 ppr encoder's pulse period (finer than differencing counts:
at 0.3 m/s a 20 ms frame sees a quarter of a pulse), and the cumulative signed pulse count for
odometry (int32, wrapping). The IMU's attitude (roll and pitch, for roll compensation: the
paper's §5) is Rowpilot's addition; the paper's robot had no IMU.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum

from rowpilot.vehicle.lamps import LAMPS

#: Priorities: control messages 3 (J1939's default for control), information 6.
PRIORITY_CONTROL = 3
PRIORITY_INFO = 6

#: Proprietary A (PDU1, destination-specific).
PGN_PROPRIETARY_A = 0xEF00
#: Proprietary B group extensions used (PDU2, broadcast).
PGN_WHEEL_FEEDBACK = 0xFF10
PGN_HITCH_STATUS = 0xFF20
PGN_IMU_ATTITUDE = 0xFF30
#: The global (broadcast) destination address.
GLOBAL = 0xFF


class Address(IntEnum):
    """Source addresses of the robot's CAN nodes."""

    PXI = 0x80
    WHEEL_FRONT_LEFT = 0x90
    WHEEL_FRONT_RIGHT = 0x91
    WHEEL_REAR_LEFT = 0x92
    WHEEL_REAR_RIGHT = 0x93
    HITCH = 0xA0
    LAMPS = 0xA8
    IMU = 0xB0


#: Wheel module addresses in WHEELS order (vehicle/params.py: FL, FR, RL, RR).
WHEEL_ADDRESSES = (
    Address.WHEEL_FRONT_LEFT,
    Address.WHEEL_FRONT_RIGHT,
    Address.WHEEL_REAR_LEFT,
    Address.WHEEL_REAR_RIGHT,
)

#: The lamps of LampCommand, in bit order (behaviours/operate_lamp.py's order).
LAMP_ORDER = tuple(LAMPS)

# Scalings: (resolution, offset); physical = raw · resolution + offset, raw 0..0xFAFF.
ANGLE_SCALE = (1e-4, -3.2)  # rad: −3.2 … 3.2255 (±111° = ±1.937 rad)
SPEED_SCALE = (1e-3, -32.0)  # m/s: −32 … 32.255
VALVE_SCALE = (1e-4, -1.0)  # opening: −1 … 1 (raw 0 … 20000)
HEIGHT_SCALE = (1e-3, 0.0)  # m: 0 … 64.255

_MAX_U16 = 0xFAFF
_NA_U16 = 0xFFFF
_NA_U8 = 0xFF


@dataclass(frozen=True, slots=True)
class CanId:
    """A decoded 29-bit identifier.

    Attributes:
        priority: 0 (highest) … 7.
        pgn: parameter group number (PDU1: PS bits zero).
        source: source address.
        destination: destination address (PDU1), GLOBAL for PDU2.
    """

    priority: int
    pgn: int
    source: int
    destination: int = GLOBAL


def encode_id(priority: int, pgn: int, source: int, destination: int = GLOBAL) -> int:
    """The 29-bit identifier of a message.

    Raises:
        ValueError: a field out of range, or a destination given for a PDU2 PGN.
    """
    if not 0 <= priority <= 7 or not 0 <= pgn <= 0x3FFFF or not 0 <= source <= 0xFF:
        raise ValueError(f"bad identifier fields: priority {priority}, PGN {pgn:#x}, SA {source}")
    pf = (pgn >> 8) & 0xFF
    if pf < 0xF0:  # PDU1: PS is the destination address
        if not 0 <= destination <= 0xFF:
            raise ValueError(f"bad destination {destination}")
        pgn = (pgn & 0x3FF00) | destination
    elif destination != GLOBAL:
        raise ValueError(f"PGN {pgn:#x} is PDU2 (broadcast): no destination")
    return (priority << 26) | (pgn << 8) | source


def decode_id(arbitration_id: int) -> CanId:
    """The priority, PGN, source and destination of a 29-bit identifier."""
    priority = (arbitration_id >> 26) & 0x7
    pgn = (arbitration_id >> 8) & 0x3FFFF
    source = arbitration_id & 0xFF
    if (pgn >> 8) & 0xFF < 0xF0:
        return CanId(priority, pgn & 0x3FF00, source, pgn & 0xFF)
    return CanId(priority, pgn, source, GLOBAL)


@dataclass(frozen=True, slots=True)
class Frame:
    """A CAN frame: 29-bit identifier and payload (python-can-free, see can_nodes)."""

    arbitration_id: int
    data: bytes

    @property
    def id(self) -> CanId:
        """The decoded identifier."""
        return decode_id(self.arbitration_id)


# --- scaling --------------------------------------------------------------------------------


def _raw16(value: float | None, scale: tuple[float, float], what: str) -> int:
    if value is None:
        return _NA_U16
    res, offset = scale
    raw = round((value - offset) / res) if math.isfinite(value) else -1
    if not 0 <= raw <= _MAX_U16:
        lo, hi = offset, offset + _MAX_U16 * res
        raise ValueError(f"{what} {value} outside the range {lo:g} … {hi:g}")
    return raw


def _value16(raw: int, scale: tuple[float, float]) -> float | None:
    if raw > _MAX_U16:
        return None
    res, offset = scale
    return raw * res + offset


def _valve_raw(value: float | None, what: str) -> int:
    if value is not None and not -1.0 <= value <= 1.0:
        raise ValueError(f"{what} {value} outside the range -1 … 1")
    return _raw16(value, VALVE_SCALE, what)


# --- messages -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WheelCommand:
    """PXI → wheel module: setpoints and valve openings (Proprietary A, 8 bytes).

    Bytes 0–1 angle setpoint (0.0001 rad, offset −3.2), 2–3 speed setpoint (0.001 m/s,
    offset −32), 4–5 steering valve, 6–7 drive valve (0.0001, offset −1; 0xFFFF: the module
    closes its own loops on the setpoints).

    Attributes:
        wheel: wheel index in WHEELS order (0 front left … 3 rear right).
        angle_rad: wheel angle setpoint, None if not available.
        speed_mps: wheel speed setpoint, None if not available.
        steer_valve: steering valve opening in [−1, 1], None: the module controls.
        drive_valve: drive valve opening in [−1, 1], None: the module controls.
    """

    wheel: int
    angle_rad: float | None
    speed_mps: float | None
    steer_valve: float | None = None
    drive_valve: float | None = None


@dataclass(frozen=True, slots=True)
class WheelFeedback:
    """Wheel module → all: what its sensors measure (Proprietary B 0xFF10, 8 bytes).

    Bytes 0–1 measured angle (0.0001 rad, offset −3.2), 2–3 measured speed (0.001 m/s, offset
    −32), 4–7 cumulative pulse count (int32 little-endian, two's complement, wrapping).

    Attributes:
        wheel: wheel index (from the source address).
        angle_rad: measured wheel angle; None: sensor fault or not available.
        speed_mps: measured wheel speed (pulse period); None: not available.
        pulses: signed cumulative encoder pulses (100 per revolution).
    """

    wheel: int
    angle_rad: float | None
    speed_mps: float | None
    pulses: int


class HitchValve(IntEnum):
    """The hitch's on/off valve (byte values of HitchCommand and HitchStatus)."""

    HOLD = 0
    UP = 1
    DOWN = 2

    @classmethod
    def of(cls, valve: int) -> HitchValve:
        """From Actuation.hitch_valve's +1 (up), −1 (down), 0 (hold)."""
        return cls.UP if valve > 0 else cls.DOWN if valve < 0 else cls.HOLD

    @property
    def sign(self) -> int:
        """+1 up, −1 down, 0 hold."""
        return 1 if self is HitchValve.UP else -1 if self is HitchValve.DOWN else 0


@dataclass(frozen=True, slots=True)
class HitchCommand:
    """PXI → hitch controller (Proprietary A, 8 bytes): byte 0 valve (0 hold, 1 up, 2 down),
    bytes 1–2 target height (0.001 m; 0xFFFF: none — OperateHitch drives the valve), 3–7 0xFF.
    """

    valve: HitchValve
    target_height_m: float | None = None


@dataclass(frozen=True, slots=True)
class HitchStatus:
    """Hitch controller → all (Proprietary B 0xFF20, 8 bytes): bytes 0–1 hitch height
    (0.001 m; None: sensor fault), byte 2 the valve as driven, 3–7 0xFF."""

    height_m: float | None
    valve: HitchValve


@dataclass(frozen=True, slots=True)
class LampCommand:
    """PXI → lamp controller (Proprietary A, priority 6, 8 bytes): bytes 0–1 five 2-bit
    states in LAMP_ORDER from bit 0 (00 off, 01 on, 11 not available: leave as it is),
    the rest 0xFF.

    Attributes:
        lamps: per lamp in LAMP_ORDER, on/off or None (leave it).
    """

    lamps: tuple[bool | None, ...]

    @classmethod
    def of(cls, lamps: Mapping[str, bool]) -> LampCommand:
        """From OperateLamp's dict (lamps not named are left as they are)."""
        return cls(tuple(lamps.get(name) for name in LAMP_ORDER))

    def as_dict(self) -> dict[str, bool]:
        """The lamps switched, by name."""
        return {n: v for n, v in zip(LAMP_ORDER, self.lamps, strict=True) if v is not None}


@dataclass(frozen=True, slots=True)
class ImuAttitude:
    """IMU → all (Proprietary B 0xFF30, 8 bytes): bytes 0–1 roll, 2–3 pitch (0.0001 rad,
    offset −3.2, as the wheel angles; None: not available), 4–7 0xFF. Rowpilot's conventions:
    roll positive left side up, pitch positive nose down (``sensors/gnss.py``)."""

    roll_rad: float | None
    pitch_rad: float | None


Message = WheelCommand | WheelFeedback | HitchCommand | HitchStatus | LampCommand | ImuAttitude

_FILL = b"\xff"


def _pad(data: bytes) -> bytes:
    return data + _FILL * (8 - len(data))


def _wheel_address(wheel: int) -> int:
    if not 0 <= wheel < len(WHEEL_ADDRESSES):
        raise ValueError(f"wheel index {wheel} outside 0 … 3")
    return WHEEL_ADDRESSES[wheel]


def encode(msg: Message, source: int = Address.PXI) -> Frame:
    """The frame of a message.

    Args:
        msg: the message.
        source: the sender of a command (the PXI unless another controller commands);
            feedback and status always come from their own controller's address.

    Raises:
        ValueError: a value outside its range or a bad wheel index.
    """
    if isinstance(msg, WheelCommand):
        data = struct.pack(
            "<HHHH",
            _raw16(msg.angle_rad, ANGLE_SCALE, "wheel angle setpoint"),
            _raw16(msg.speed_mps, SPEED_SCALE, "wheel speed setpoint"),
            _valve_raw(msg.steer_valve, "steering valve"),
            _valve_raw(msg.drive_valve, "drive valve"),
        )
        dest = _wheel_address(msg.wheel)
        return Frame(encode_id(PRIORITY_CONTROL, PGN_PROPRIETARY_A, source, dest), data)
    if isinstance(msg, WheelFeedback):
        data = struct.pack(
            "<HHi",
            _raw16(msg.angle_rad, ANGLE_SCALE, "wheel angle"),
            _raw16(msg.speed_mps, SPEED_SCALE, "wheel speed"),
            ((msg.pulses + 2**31) % 2**32) - 2**31,
        )
        sa = _wheel_address(msg.wheel)
        return Frame(encode_id(PRIORITY_CONTROL, PGN_WHEEL_FEEDBACK, sa), data)
    if isinstance(msg, HitchCommand):
        data = struct.pack(
            "<BH",
            int(msg.valve),
            _raw16(msg.target_height_m, HEIGHT_SCALE, "hitch target height"),
        )
        ident = encode_id(PRIORITY_CONTROL, PGN_PROPRIETARY_A, source, Address.HITCH)
        return Frame(ident, _pad(data))
    if isinstance(msg, HitchStatus):
        data = struct.pack(
            "<HB", _raw16(msg.height_m, HEIGHT_SCALE, "hitch height"), int(msg.valve)
        )
        return Frame(encode_id(PRIORITY_CONTROL, PGN_HITCH_STATUS, Address.HITCH), _pad(data))
    if isinstance(msg, ImuAttitude):
        data = struct.pack(
            "<HH",
            _raw16(msg.roll_rad, ANGLE_SCALE, "roll"),
            _raw16(msg.pitch_rad, ANGLE_SCALE, "pitch"),
        )
        return Frame(encode_id(PRIORITY_CONTROL, PGN_IMU_ATTITUDE, Address.IMU), _pad(data))
    if len(msg.lamps) != len(LAMP_ORDER):
        raise ValueError(f"{len(msg.lamps)} lamp states for {len(LAMP_ORDER)} lamps")
    bits = 0xFFFF
    for i, state in enumerate(msg.lamps):
        if state is not None:
            bits &= ~(0b11 << (2 * i))
            bits |= (1 if state else 0) << (2 * i)
    ident = encode_id(PRIORITY_INFO, PGN_PROPRIETARY_A, source, Address.LAMPS)
    return Frame(ident, _pad(struct.pack("<H", bits)))


def decode(frame: Frame) -> Message | None:
    """The message of a frame; None for a frame that is not one of Rowpilot's (another
    PGN, an unknown address, not 8 bytes). Never raises."""
    if len(frame.data) != 8:
        return None
    cid = decode_id(frame.arbitration_id)
    d = frame.data
    if cid.pgn == PGN_PROPRIETARY_A:
        dest = cid.destination
        if dest in WHEEL_ADDRESSES:
            a, s, sv, dv = struct.unpack("<HHHH", d)
            return WheelCommand(
                WHEEL_ADDRESSES.index(dest),
                _value16(a, ANGLE_SCALE),
                _value16(s, SPEED_SCALE),
                _valve_value(sv),
                _valve_value(dv),
            )
        if dest == Address.HITCH:
            v, h = struct.unpack_from("<BH", d)
            return HitchCommand(_hitch_valve(v), _value16(h, HEIGHT_SCALE))
        if dest == Address.LAMPS:
            (bits,) = struct.unpack_from("<H", d)
            states = []
            for i in range(len(LAMP_ORDER)):
                st = (bits >> (2 * i)) & 0b11
                states.append(None if st > 1 else st == 1)
            return LampCommand(tuple(states))
        return None
    if cid.pgn == PGN_WHEEL_FEEDBACK and cid.source in WHEEL_ADDRESSES:
        a, s, pulses = struct.unpack("<HHi", d)
        return WheelFeedback(
            WHEEL_ADDRESSES.index(cid.source),
            _value16(a, ANGLE_SCALE),
            _value16(s, SPEED_SCALE),
            pulses,
        )
    if cid.pgn == PGN_HITCH_STATUS and cid.source == Address.HITCH:
        h, v = struct.unpack_from("<HB", d)
        return HitchStatus(_value16(h, HEIGHT_SCALE), _hitch_valve(v))
    if cid.pgn == PGN_IMU_ATTITUDE and cid.source == Address.IMU:
        r, p = struct.unpack_from("<HH", d)
        return ImuAttitude(_value16(r, ANGLE_SCALE), _value16(p, ANGLE_SCALE))
    return None


def _valve_value(raw: int) -> float | None:
    v = _value16(raw, VALVE_SCALE)
    return None if v is None or not -1.0 - 1e-9 <= v <= 1.0 + 1e-9 else max(-1.0, min(1.0, v))


def _hitch_valve(raw: int) -> HitchValve:
    # Anything else (0xFF not available, garbage) holds: the safe state of an on/off valve.
    return HitchValve(raw) if raw in (0, 1, 2) else HitchValve.HOLD


@dataclass(frozen=True, slots=True)
class MessageSpec:
    """One row of the message table (docs/hardware.md is checked against it)."""

    name: str
    pgn: int
    priority: int
    source: str
    destination: str
    rate: str


MESSAGE_TABLE = (
    MessageSpec("WheelCommand", PGN_PROPRIETARY_A, PRIORITY_CONTROL, "PXI", "wheel", "tick"),
    MessageSpec("WheelFeedback", PGN_WHEEL_FEEDBACK, PRIORITY_CONTROL, "wheel", "global", "50 Hz"),
    MessageSpec("HitchCommand", PGN_PROPRIETARY_A, PRIORITY_CONTROL, "PXI", "hitch", "tick"),
    MessageSpec("HitchStatus", PGN_HITCH_STATUS, PRIORITY_CONTROL, "hitch", "global", "20 Hz"),
    MessageSpec("LampCommand", PGN_PROPRIETARY_A, PRIORITY_INFO, "PXI", "lamps", "tick"),
    MessageSpec("ImuAttitude", PGN_IMU_ATTITUDE, PRIORITY_CONTROL, "IMU", "global", "50 Hz"),
)
