"""The supervisory layer (paper §3.2): which behaviour is released and which suppressed, from
the perceived conditions Autonomous, ActInMidField and RowsInViewOfCam.

``TABLE_1`` is the paper's Table 1, row for row (None where the paper leaves a cell blank: any
value). A behaviour with no matching row is not released. StopOutsideField and StopOnEmergency
can always suppress every behaviour acting on the wheel setpoints: ``arbitrate`` transmits their
zero setpoints when they are engaged. Every change is an Event with its reason.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from rowpilot.behaviours.base import Behaviour, Motion
from rowpilot.events import Event, EventKind


@dataclass(frozen=True, slots=True)
class Rule:
    """One row of Table 1: under these perceptions, this behaviour is released/suppressed."""

    autonomous: int | None
    act_in_mid_field: int | None
    rows_in_view: int | None
    behaviour: str
    released: int
    suppressed: int

    def matches(self, autonomous: bool, act: bool, rows: bool) -> bool:
        """Whether the perceptions match this row (None matches anything)."""
        return (
            (self.autonomous is None or self.autonomous == autonomous)
            and (self.act_in_mid_field is None or self.act_in_mid_field == act)
            and (self.rows_in_view is None or self.rows_in_view == rows)
        )


_: None = None  # a blank cell of Table 1: any value
# fmt: off
#: Table 1 of the paper: Autonomous, ActInMidField, RowsInViewOfCam → Released, Suppressed.
TABLE_1: tuple[Rule, ...] = (
    #     Auto  Act  Rows  Name                       Rel  Sup
    Rule(1,    0,   0,    "FollowPath",               1,   1),
    Rule(1,    0,   1,    "FollowPath",               1,   0),
    Rule(1,    1,   0,    "FollowPath",               1,   0),
    Rule(1,    1,   1,    "FollowPath",               1,   0),
    Rule(1,    0,   0,    "FollowHeadlandPath",       1,   0),
    Rule(1,    0,   1,    "FollowHeadlandPath",       1,   1),
    Rule(1,    1,   0,    "FollowHeadlandPath",       1,   1),
    Rule(1,    1,   1,    "FollowHeadlandPath",       1,   1),
    Rule(1,    _,   _,    "FollowRow",                1,   1),
    Rule(1,    _,   _,    "StopOutsideField",         1,   0),
    Rule(1,    _,   _,    "CheckActuatorInMidField",  1,   0),
    Rule(1,    _,   _,    "CheckRowsInViewOfCam",     1,   0),
    Rule(0,    _,   _,    "Listen2RemoteControl",     1,   0),
    Rule(_,    _,   _,    "StopOnEmergency",          1,   0),
    Rule(_,    _,   _,    "WheelSpeedControl",        1,   0),
    Rule(_,    _,   _,    "WheelAngleControl",        1,   0),
    Rule(_,    _,   _,    "OperateHitch",             1,   0),
    Rule(_,    _,   _,    "OperateLamp",              1,   0),
)
# fmt: on

BEHAVIOURS: tuple[str, ...] = tuple(dict.fromkeys(r.behaviour for r in TABLE_1))
#: Behaviours whose outputs are wheel angle and wheel speed setpoints, in order of precedence
#: when more than one is transmitted (the stop behaviours first: they can always suppress).
WHEEL_SETPOINT_BEHAVIOURS = (
    "StopOnEmergency",
    "StopOutsideField",
    "FollowPath",
    "FollowHeadlandPath",
    "FollowRow",
    "Listen2RemoteControl",
)
STOP_BEHAVIOURS = ("StopOnEmergency", "StopOutsideField")


def encode_state(state: Mapping[str, Mapping[str, bool]]) -> int:
    """A :meth:`Supervisor.state` as a bitmask: for behaviour i of :data:`BEHAVIOURS`, bit 2i is
    released and bit 2i + 1 suppressed (behaviours missing from ``state`` count as neither)."""
    mask = 0
    for i, name in enumerate(BEHAVIOURS):
        s = state.get(name)
        if s is None:
            continue
        if s.get("released"):
            mask |= 1 << (2 * i)
        if s.get("suppressed"):
            mask |= 1 << (2 * i + 1)
    return mask


def decode_state(mask: int) -> dict[str, dict[str, bool]]:
    """The inverse of :func:`encode_state`: released and suppressed per behaviour."""
    return {
        name: {
            "released": bool(mask >> (2 * i) & 1),
            "suppressed": bool(mask >> (2 * i + 1) & 1),
        }
        for i, name in enumerate(BEHAVIOURS)
    }


def decide(
    autonomous: bool, act_in_mid_field: bool, rows_in_view: bool
) -> dict[str, tuple[bool, bool]]:
    """(released, suppressed) of every behaviour under the given perceptions."""
    out: dict[str, tuple[bool, bool]] = {name: (False, False) for name in BEHAVIOURS}
    for name in BEHAVIOURS:
        for rule in TABLE_1:
            if rule.behaviour == name and rule.matches(autonomous, act_in_mid_field, rows_in_view):
                out[name] = (bool(rule.released), bool(rule.suppressed))
                break
    return out


def _perception_words(autonomous: bool, act: bool, rows: bool) -> str:
    return f"Autonomous={int(autonomous)} ActInMidField={int(act)} RowsInViewOfCam={int(rows)}"


class Supervisor:
    """Applies Table 1 to the behaviours and arbitrates their wheel setpoints."""

    def __init__(self, behaviours: Mapping[str, Behaviour]) -> None:
        missing = [n for n in BEHAVIOURS if n not in behaviours]
        if missing:
            raise ValueError(f"behaviours missing: {', '.join(missing)}")
        self.behaviours = dict(behaviours)
        self.perception = (False, False, False)
        self.transmitted: str | None = None
        self.overridden_by: dict[str, str] = {}
        self._decisions = {
            (a, b, c): decide(a, b, c)
            for a in (False, True)
            for b in (False, True)
            for c in (False, True)
        }

    def update(self, t_s: float, autonomous: bool, act: bool, rows: bool) -> list[Event]:
        """Release and suppress per Table 1; one event per change, with the perception."""
        events: list[Event] = []
        old = self.perception
        new = (autonomous, act, rows)
        if new != old:
            names = ("Autonomous", "ActInMidField", "RowsInViewOfCam")
            changed = ", ".join(
                f"{n} {int(o)}→{int(v)}" for n, o, v in zip(names, old, new, strict=True) if o != v
            )
            events.append(
                Event(
                    t_s,
                    EventKind.PERCEPTION,
                    changed,
                    None,
                    dict(zip(names, map(int, new), strict=True)),
                )
            )
            self.perception = new
        why = _perception_words(autonomous, act, rows)
        for name, (released, suppressed) in self._decisions[new].items():
            b = self.behaviours[name]
            if b.released != released:
                kind = EventKind.RELEASED if released else EventKind.UNRELEASED
                events.append(Event(t_s, kind, f"Table 1 with {why}", name))
            if b.suppressed != suppressed:
                kind = EventKind.SUPPRESSED if suppressed else EventKind.UNSUPPRESSED
                events.append(Event(t_s, kind, f"Table 1 with {why}", name))
            b.set_state(released, suppressed)
        return events

    def arbitrate(
        self, t_s: float, outputs: Mapping[str, Motion | None]
    ) -> tuple[str | None, Motion | None, list[Event]]:
        """The wheel setpoints transmitted this tick and who they came from.

        An engaged stop behaviour suppresses every other wheel-setpoint behaviour; otherwise the
        released, unsuppressed one with an output is transmitted.
        """
        events: list[Event] = []
        winner: str | None = None
        motion: Motion | None = None
        for name in WHEEL_SETPOINT_BEHAVIOURS:
            b = self.behaviours[name]
            out = outputs.get(name)
            if not b.released or b.suppressed or out is None or not out.engaged:
                continue
            winner, motion = name, out
            break
        stop = winner if winner in STOP_BEHAVIOURS else None
        for name in WHEEL_SETPOINT_BEHAVIOURS:
            if name in STOP_BEHAVIOURS:
                continue
            b = self.behaviours[name]
            by = stop if (stop is not None and b.released and not b.suppressed) else None
            before = self.overridden_by.get(name)
            if by != before:
                if by is None:
                    self.overridden_by.pop(name, None)
                    events.append(
                        Event(
                            t_s, EventKind.UNSUPPRESSED, f"{before} no longer suppresses it", name
                        )
                    )
                else:
                    self.overridden_by[name] = by
                    events.append(
                        Event(
                            t_s,
                            EventKind.SUPPRESSED,
                            f"{by} suppresses its setpoints with zero",
                            name,
                        )
                    )
        self.transmitted = winner
        return winner, motion, events

    def state(self) -> dict[str, dict[str, bool]]:
        """Released and suppressed per behaviour (suppressed includes a stop's suppression)."""
        return {
            name: {
                "released": b.released,
                "suppressed": b.suppressed or name in self.overridden_by,
            }
            for name, b in self.behaviours.items()
        }
