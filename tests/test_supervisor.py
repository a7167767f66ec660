"""The supervisor against every row of the paper's Table 1, and its arbitration."""

from __future__ import annotations

import itertools

import pytest

from rowpilot.behaviours.base import Behaviour, Motion
from rowpilot.events import EventKind
from rowpilot.supervisor import BEHAVIOURS, TABLE_1, Supervisor, decide
from rowpilot.vehicle.kinematics import STOP, DriveCommand

# Table 1 transcribed independently of the code: (Auto, Act, Rows) -> {name: (Rel, Sup)}.
PAPER = {
    "FollowPath": {(0, 0): (1, 1), (0, 1): (1, 0), (1, 0): (1, 0), (1, 1): (1, 0)},
    "FollowHeadlandPath": {(0, 0): (1, 0), (0, 1): (1, 1), (1, 0): (1, 1), (1, 1): (1, 1)},
}
AUTONOMOUS_ONLY = {
    "FollowRow": (1, 1),
    "StopOutsideField": (1, 0),
    "CheckActuatorInMidField": (1, 0),
    "CheckRowsInViewOfCam": (1, 0),
}
ALWAYS = (
    "StopOnEmergency",
    "WheelSpeedControl",
    "WheelAngleControl",
    "OperateHitch",
    "OperateLamp",
)


@pytest.mark.parametrize("act,rows", list(itertools.product((False, True), repeat=2)))
def test_autonomous_rows_of_table_1(act, rows):
    d = decide(True, act, rows)
    for name, cells in PAPER.items():
        assert d[name] == tuple(map(bool, cells[(int(act), int(rows))])), name
    for name, cell in AUTONOMOUS_ONLY.items():
        assert d[name] == tuple(map(bool, cell)), name
    for name in ALWAYS:
        assert d[name] == (True, False), name
    assert d["Listen2RemoteControl"] == (False, False)  # not released in autonomous mode


@pytest.mark.parametrize("act,rows", list(itertools.product((False, True), repeat=2)))
def test_manual_mode(act, rows):
    d = decide(False, act, rows)
    assert d["Listen2RemoteControl"] == (True, False)
    for name in (*PAPER, *AUTONOMOUS_ONLY):
        assert d[name] == (False, False), name
    for name in ALWAYS:
        assert d[name] == (True, False), name


def test_exactly_one_path_behaviour_transmits_in_every_autonomous_case():
    for act, rows in itertools.product((False, True), repeat=2):
        d = decide(True, act, rows)
        active = [
            n for n in ("FollowPath", "FollowHeadlandPath", "FollowRow") if d[n] == (True, False)
        ]
        assert len(active) == 1, (act, rows, active)


def test_table_names_the_twelve_behaviours_of_section_2_3():
    assert set(BEHAVIOURS) == {
        "CheckActuatorInMidField",
        "CheckRowsInViewOfCam",
        "FollowPath",
        "FollowHeadlandPath",
        "FollowRow",
        "Listen2RemoteControl",
        "StopOutsideField",
        "StopOnEmergency",
        "OperateHitch",
        "OperateLamp",
        "WheelSpeedControl",
        "WheelAngleControl",
    }
    assert len(TABLE_1) == 18  # the rows of the paper's table


class Dummy(Behaviour):
    def __init__(self, name: str) -> None:
        super().__init__()
        self.name = name  # type: ignore[misc]
        self.hooks: list[str] = []

    def on_suppress(self) -> None:
        self.hooks.append("suppress")

    def on_release(self) -> None:
        self.hooks.append("release")


def _supervisor() -> tuple[Supervisor, dict[str, Dummy]]:
    bs = {n: Dummy(n) for n in BEHAVIOURS}
    return Supervisor(bs), bs


def test_every_change_is_an_event_with_its_reason():
    sup, bs = _supervisor()
    events = sup.update(1.0, True, True, True)
    kinds = {(e.behaviour, e.kind) for e in events}
    assert (None, EventKind.PERCEPTION) in kinds
    assert ("FollowPath", EventKind.RELEASED) in kinds
    assert ("FollowHeadlandPath", EventKind.SUPPRESSED) in kinds
    assert all(
        "Table 1 with Autonomous=1 ActInMidField=1 RowsInViewOfCam=1" in e.reason
        for e in events
        if e.behaviour
    )
    assert sup.update(1.1, True, True, True) == []  # nothing changed, nothing said
    events = sup.update(2.0, True, False, False)  # the hoe leaves the field into the headland
    assert [(e.behaviour, e.kind) for e in events if e.behaviour] == [
        ("FollowPath", EventKind.SUPPRESSED),
        ("FollowHeadlandPath", EventKind.UNSUPPRESSED),
    ]
    assert events[0].reason == "ActInMidField 1→0, RowsInViewOfCam 1→0"
    assert bs["FollowHeadlandPath"].hooks == ["release", "suppress"]


def test_an_engaged_stop_suppresses_every_wheel_setpoint_behaviour():
    sup, _ = _supervisor()
    sup.update(0.0, True, True, True)
    go = Motion(DriveCommand(0.3, 0.1, -0.1))
    outputs = {
        "FollowPath": go,
        "StopOutsideField": Motion(STOP, engaged=False),
        "StopOnEmergency": Motion(STOP, engaged=False),
    }
    winner, motion, events = sup.arbitrate(0.0, outputs)
    assert winner == "FollowPath" and motion is go and events == []
    outputs["StopOutsideField"] = Motion(STOP, engaged=True)
    winner, motion, events = sup.arbitrate(0.1, outputs)
    assert winner == "StopOutsideField" and motion is not None and motion.command == STOP
    assert [(e.behaviour, e.kind, e.reason) for e in events] == [
        ("FollowPath", EventKind.SUPPRESSED, "StopOutsideField suppresses its setpoints with zero")
    ]
    assert sup.state()["FollowPath"] == {"released": True, "suppressed": True}
    outputs["StopOnEmergency"] = Motion(STOP, engaged=True)
    winner, _, events = sup.arbitrate(0.2, outputs)
    assert winner == "StopOnEmergency"  # the emergency stop wins over everything
    assert events[0].reason == "StopOnEmergency suppresses its setpoints with zero"


def test_stop_on_emergency_wins_in_manual_mode_too():
    sup, _ = _supervisor()
    sup.update(0.0, False, False, False)
    outputs = {"Listen2RemoteControl": Motion(DriveCommand(1.0)), "StopOnEmergency": Motion(STOP)}
    winner, motion, _ = sup.arbitrate(0.0, outputs)
    assert winner == "StopOnEmergency" and motion is not None and motion.command.speed_mps == 0.0


def test_missing_behaviours_are_refused():
    with pytest.raises(ValueError, match="behaviours missing: FollowPath"):
        Supervisor({n: Dummy(n) for n in BEHAVIOURS if n != "FollowPath"})


def test_the_state_bitmask_puts_released_at_bit_2i_and_suppressed_at_2i_plus_1():
    from rowpilot.supervisor import decode_state, encode_state

    state = {name: {"released": False, "suppressed": False} for name in BEHAVIOURS}
    assert encode_state(state) == 0
    state["FollowPath"] = {"released": True, "suppressed": False}  # behaviour 0
    state["FollowHeadlandPath"] = {"released": True, "suppressed": True}  # behaviour 1
    state["OperateLamp"] = {"released": False, "suppressed": True}  # the last
    last = len(BEHAVIOURS) - 1
    assert BEHAVIOURS[:2] == ("FollowPath", "FollowHeadlandPath")
    assert BEHAVIOURS[last] == "OperateLamp"
    mask = encode_state(state)
    assert mask == 0b1 | 0b1100 | 1 << (2 * last + 1)
    assert decode_state(mask) == state
    # Every combination of every behaviour survives the round trip.
    for a, b, c in itertools.product((False, True), repeat=3):
        decided = {n: {"released": r, "suppressed": s} for n, (r, s) in decide(a, b, c).items()}
        assert decode_state(encode_state(decided)) == decided
    assert mask < 2**63, "fits SQLite's INTEGER"
