"""The CAN message set: identifiers decoded back, every message through python-can's virtual
bus, ranges, and the message table in docs/hardware.md."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import can
import pytest

from rowpilot.hw.can_bus import (
    GLOBAL,
    LAMP_ORDER,
    MESSAGE_TABLE,
    PGN_PROPRIETARY_A,
    PGN_WHEEL_FEEDBACK,
    WHEEL_ADDRESSES,
    Address,
    CanId,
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
    decode_id,
    encode,
    encode_id,
)
from rowpilot.hw.can_nodes import from_message, open_bus, to_message
from rowpilot.vehicle.params import WHEELS

DOC = Path(__file__).resolve().parents[2] / "docs" / "hardware.md"
_channels = itertools.count()

EVERY_MESSAGE: list[Message] = [
    *(WheelCommand(i, 0.5 - 0.3 * i, 0.3, 0.25, -0.125) for i in range(4)),
    WheelCommand(0, math.radians(111.0), -2.0, None, None),  # the module closes its loops
    WheelCommand(3, -math.radians(111.0), None, -1.0, 1.0),
    *(WheelFeedback(i, -0.2 + 0.1 * i, 0.297, 1234 - 1000 * i) for i in range(4)),
    WheelFeedback(1, None, None, -(2**31)),
    HitchCommand(HitchValve.UP, 0.45),
    HitchCommand(HitchValve.DOWN, None),
    HitchCommand(HitchValve.HOLD, 0.05),
    HitchStatus(0.123, HitchValve.DOWN),
    HitchStatus(None, HitchValve.HOLD),
    LampCommand((True, False, True, False, True)),
    LampCommand((None, True, None, None, False)),
    ImuAttitude(math.radians(5.0), math.radians(-1.5)),
    ImuAttitude(None, None),
]


def same(a: Message, b: Message) -> bool:
    """Equal to within the resolution of each field."""
    if type(a) is not type(b):
        return False
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and isinstance(y, float):
            if abs(x - y) > 0.5e-3:
                return False
        elif x != y:
            return False
    return True


def test_identifier_fields_come_back():
    for prio, pgn, sa, da in [
        (3, PGN_PROPRIETARY_A, Address.PXI, Address.WHEEL_REAR_LEFT),
        (6, PGN_PROPRIETARY_A, Address.PXI, Address.LAMPS),
        (3, PGN_WHEEL_FEEDBACK, Address.WHEEL_FRONT_RIGHT, GLOBAL),
        (7, 0x1EF00, 0x01, 0x02),  # data page 1 (Proprietary A2)
        (0, 0xFFFF, 0xFE, GLOBAL),
    ]:
        ident = encode_id(prio, pgn, sa, da)
        assert ident < 2**29
        assert decode_id(ident) == CanId(prio, pgn, sa, da)


def test_the_identifiers_of_the_message_table():
    ids = {
        type(m).__name__ + str(getattr(m, "wheel", "")): encode(m).arbitration_id
        for m in EVERY_MESSAGE
    }
    assert ids["WheelCommand0"] == 0x0CEF9080 and ids["WheelCommand3"] == 0x0CEF9380
    assert ids["WheelFeedback0"] == 0x0CFF1090 and ids["WheelFeedback3"] == 0x0CFF1093
    assert ids["HitchCommand"] == 0x0CEFA080 and ids["HitchStatus"] == 0x0CFF20A0
    assert ids["LampCommand"] == 0x18EFA880
    assert ids["ImuAttitude"] == 0x0CFF30B0
    for i, name in enumerate(WHEELS):  # the wheel order of vehicle/params.py
        fb = decode_id(encode(WheelFeedback(i, 0.0, 0.0, 0)).arbitration_id)
        assert fb.source == WHEEL_ADDRESSES[i] == Address[f"WHEEL_{name.upper()}"]
        cmd = decode_id(encode(WheelCommand(i, 0.0, 0.0)).arbitration_id)
        assert (cmd.pgn, cmd.source, cmd.destination) == (
            PGN_PROPRIETARY_A,
            Address.PXI,
            WHEEL_ADDRESSES[i],
        )


def test_every_message_round_trips_through_the_virtual_bus():
    channel = f"can-test-{next(_channels)}"
    tx, rx = open_bus("virtual", channel), open_bus("virtual", channel)
    try:
        for m in EVERY_MESSAGE:
            tx.send(to_message(encode(m)))
        got = []
        while (msg := rx.recv(timeout=0.5)) is not None:
            assert msg.is_extended_id and msg.dlc == 8
            frame = from_message(msg)
            assert frame is not None
            got.append(decode(frame))
            if len(got) == len(EVERY_MESSAGE):
                break
    finally:
        tx.shutdown()
        rx.shutdown()
    assert len(got) == len(EVERY_MESSAGE)
    for sent, back in zip(EVERY_MESSAGE, got, strict=True):
        assert back is not None and same(sent, back), (sent, back)


def test_payload_layouts_are_the_documented_bytes():
    f = encode(WheelCommand(0, 0.0, 0.3, 0.0, None))
    # angle 0 rad → raw 32000 (0x7D00); 0.3 m/s → 32300 (0x7E2C); valve 0 → 10000; n/a 0xFFFF
    assert f.data == bytes.fromhex("007D 2C7E 1027 FFFF".replace(" ", ""))
    f = encode(WheelFeedback(2, 0.0, -0.1, -1))
    assert f.data == bytes.fromhex("007D 9C7C FFFFFFFF".replace(" ", ""))
    assert encode(HitchCommand(HitchValve.UP, 0.25)).data == bytes.fromhex("01FA00FFFFFFFFFF")
    assert encode(HitchStatus(0.25, HitchValve.HOLD)).data == bytes.fromhex("FA0000FFFFFFFFFF")
    # lamps 2 bits each from bit 0: on, off, on, off, on; bits 10–15 not available
    assert encode(LampCommand((True, False, True, False, True))).data == bytes.fromhex(
        "11FDFFFFFFFFFFFF"
    )
    assert LampCommand.of({"emergency": True}).lamps == (None, True, None, None, None)
    assert LAMP_ORDER == (
        "headland_path_suppressed",
        "emergency",
        "gps_accurate",
        "manual",
        "autonomous",
    )


def test_the_imu_payload_is_the_documented_bytes():
    # roll 0.1 rad → raw 33000 (0x80E8), pitch −0.1 rad → 31000 (0x7918), the rest 0xFF
    f = encode(ImuAttitude(0.1, -0.1))
    assert f.data == bytes.fromhex("E880 1879 FFFF FFFF".replace(" ", ""))
    assert decode(f) == ImuAttitude(pytest.approx(0.1), pytest.approx(-0.1))
    with pytest.raises(ValueError):
        encode(ImuAttitude(4.0, 0.0))


def test_pulse_count_wraps_like_int32():
    back = decode(encode(WheelFeedback(0, 0.0, 0.0, 2**31 + 5)))
    assert isinstance(back, WheelFeedback) and back.pulses == -(2**31) + 5


@pytest.mark.parametrize(
    "msg, message",
    [
        (WheelCommand(0, 3.3, 0.0), "wheel angle setpoint 3.3 outside"),
        (WheelCommand(0, 0.0, math.nan), "wheel speed setpoint nan outside"),
        (WheelCommand(0, 0.0, 0.0, 1.5, 0.0), "steering valve 1.5 outside the range -1"),
        (WheelCommand(4, 0.0, 0.0), "wheel index 4 outside"),
        (HitchCommand(HitchValve.UP, -0.1), "hitch target height -0.1 outside"),
        (LampCommand((True,)), "1 lamp states for 5 lamps"),
    ],
)
def test_out_of_range_values_are_refused_not_clipped(msg, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        encode(msg)


def test_foreign_and_malformed_frames_decode_to_none():
    assert decode(Frame(encode_id(6, 0xFEF1, 0x00), bytes(8))) is None  # J1939 CCVS, not ours
    assert decode(Frame(encode_id(3, PGN_PROPRIETARY_A, 0x80, 0x33), bytes(8))) is None
    assert decode(Frame(encode_id(3, PGN_WHEEL_FEEDBACK, 0x99), bytes(8))) is None
    assert decode(Frame(encode(WheelFeedback(0, 0.0, 0.0, 0)).arbitration_id, bytes(6))) is None
    assert (
        from_message(can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))) is None
    )
    # Reserved raw values read as "not available".
    fb = decode(Frame(encode_id(3, PGN_WHEEL_FEEDBACK, 0x90), bytes.fromhex("00FE00FB00000000")))
    assert fb == WheelFeedback(0, None, None, 0)


def test_the_message_table_is_documented():
    doc = DOC.read_text(encoding="utf-8")
    table = [ln for ln in doc.splitlines() if ln.startswith("| ") and "0x" in ln]
    for spec in MESSAGE_TABLE:
        rows = [ln for ln in table if f"`{spec.name}`" in ln]
        assert rows, f"docs/hardware.md lacks {spec.name}"
        assert f"0x{spec.pgn:04X}" in rows[0], spec.name
        assert re.search(rf"\|\s*{spec.priority}\s*\|", rows[0]), spec.name
    examples = [
        WheelCommand(0, 0.0, 0.0),
        WheelFeedback(3, 0.0, 0.0, 0),
        HitchCommand(HitchValve.HOLD),
        HitchStatus(0.1, HitchValve.HOLD),
        LampCommand.of({}),
        ImuAttitude(0.0, 0.0),
    ]
    for m in examples:
        assert f"0x{encode(m).arbitration_id:08X}" in doc, m
