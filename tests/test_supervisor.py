"""The supervisor against every row of the paper's Table 1, and its arbitration."""

from __future__ import annotations

import itertools

import pytest

from rowpilot.behaviours.base import Behaviour
from rowpilot.events import EventKind
from rowpilot.robot import Motion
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


# --- missions: Table 1's variants ----------------------------------------------------------


# The follow-rows variant transcribed from docs/navigation.md: (Act, Rows, RowFitted) ->
# (Rel, Sup) of the three path behaviours; everything else as in Table 1.
def _follow_rows_cells(act: bool, rows: bool, fit: bool) -> dict[str, tuple[int, int]]:
    in_field = act or rows  # the hoe in the main field, or the camera's view already in it
    return {
        "FollowPath": (1, 1 if not in_field or fit else 0),
        "FollowHeadlandPath": (1, 1 if in_field else 0),
        "FollowRow": (1, 0 if in_field and fit else 1),
    }


def test_gps_and_map_rows_are_table_1_and_only_map_rows_has_the_camera():
    from rowpilot.supervisor import MISSIONS

    assert MISSIONS["gps"].table is TABLE_1 and MISSIONS["map-rows"].table is TABLE_1
    assert not MISSIONS["gps"].camera and not MISSIONS["gps"].map_rows
    assert MISSIONS["map-rows"].camera and MISSIONS["map-rows"].map_rows
    assert not MISSIONS["gps"].uses_row_fitted and not MISSIONS["map-rows"].uses_row_fitted
    # RowFitted changes nothing under Table 1 (FollowRow's outputs stay suppressed).
    for a, b, c in itertools.product((False, True), repeat=3):
        assert decide(a, b, c, True) == decide(a, b, c, False) == decide(a, b, c)


@pytest.mark.parametrize("act,rows,fit", list(itertools.product((False, True), repeat=3)))
def test_the_follow_rows_table(act, rows, fit):
    from rowpilot.supervisor import MISSIONS, TABLE_FOLLOW_ROWS

    spec = MISSIONS["follow-rows"]
    assert spec.table is TABLE_FOLLOW_ROWS and spec.camera and spec.uses_row_fitted
    d = decide(True, act, rows, fit, TABLE_FOLLOW_ROWS)
    cells = _follow_rows_cells(act, rows, fit)
    for name, cell in cells.items():
        assert d[name] == tuple(map(bool, cell)), name
    paper = decide(True, act, rows)
    for name in BEHAVIOURS:
        if name not in cells:
            assert d[name] == paper[name], name
    active = [n for n in cells if d[n] == (True, False)]
    assert len(active) == 1, active  # one path behaviour transmits in every case
    manual = decide(False, act, rows, fit, TABLE_FOLLOW_ROWS)
    assert manual == decide(False, act, rows)


def test_the_variant_names_the_same_behaviours_in_the_same_bit_order():
    from rowpilot.supervisor import TABLE_FOLLOW_ROWS

    assert tuple(dict.fromkeys(r.behaviour for r in TABLE_FOLLOW_ROWS)) == BEHAVIOURS


def test_row_fitted_is_a_perception_only_of_the_follow_rows_mission():
    from rowpilot.supervisor import MISSIONS

    bs = {n: Dummy(n) for n in BEHAVIOURS}
    sup = Supervisor(bs, MISSIONS["follow-rows"])
    sup.update(0.0, True, True, True, False)
    assert bs["FollowPath"].suppressed is False and bs["FollowRow"].suppressed is True
    events = sup.update(0.1, True, True, True, True)
    assert events[0].kind is EventKind.PERCEPTION and events[0].reason == "RowFitted 0→1"
    assert events[0].data == {
        "Autonomous": 1,
        "ActInMidField": 1,
        "RowsInViewOfCam": 1,
        "RowFitted": 1,
    }
    assert [(e.behaviour, e.kind) for e in events[1:]] == [
        ("FollowPath", EventKind.SUPPRESSED),
        ("FollowRow", EventKind.UNSUPPRESSED),
    ]
    assert "the follow-rows table with" in events[1].reason and "RowFitted=1" in events[1].reason
    # Under Table 1 the fourth perception is not read, and not reported.
    sup1, _ = _supervisor()
    events = sup1.update(0.0, True, True, True, True)
    assert "RowFitted" not in events[0].data and sup1.row_fitted is False
