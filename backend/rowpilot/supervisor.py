"""The supervisory layer (paper §3.2): which behaviour is released and which suppressed, from
the perceived conditions Autonomous, ActInMidField and RowsInViewOfCam.

``TABLE_1`` is the paper's Table 1, row for row (None where the paper leaves a cell blank: any
value). A behaviour with no matching row is not released. StopOutsideField and StopOnEmergency
can always suppress every behaviour acting on the wheel setpoints: ``arbitrate`` transmits their
zero setpoints when they are engaged. Every change is an Event with its reason.

Missions (§3.2: "from the deliberate layer the supervisory layer knows the robot's mission") are
variants of the table, declared next to it in ``MISSIONS``: ``gps`` and ``map-rows`` are the
paper's Table 1 (FollowRow released, its outputs always suppressed; ``map-rows`` runs the camera
and keeps the rows FollowRow maps), ``follow-rows`` is ``TABLE_FOLLOW_ROWS``, which needs a fourth
perception, RowFitted: FollowRow has a line m through enough row positions near the hoe.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from rowpilot.behaviours.base import Behaviour
from rowpilot.events import Event, EventKind
from rowpilot.robot import Motion


@dataclass(frozen=True, slots=True)
class Rule:
    """One row of Table 1: under these perceptions, this behaviour is released/suppressed.

    ``row_fitted`` is the fourth perception of the ``follow-rows`` variant (FollowRow has a line
    m); the paper's table leaves it out, which is the same as a blank cell.
    """

    autonomous: int | None
    act_in_mid_field: int | None
    rows_in_view: int | None
    behaviour: str
    released: int
    suppressed: int
    row_fitted: int | None = None

    def matches(self, autonomous: bool, act: bool, rows: bool, fitted: bool = False) -> bool:
        """Whether the perceptions match this row (None matches anything)."""
        return (
            (self.autonomous is None or self.autonomous == autonomous)
            and (self.act_in_mid_field is None or self.act_in_mid_field == act)
            and (self.rows_in_view is None or self.rows_in_view == rows)
            and (self.row_fitted is None or self.row_fitted == fitted)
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

#: The behaviours whose outputs are wheel angle and wheel speed setpoints (the navigator steps
#: them in this order), in order of precedence when more than one is transmitted: the stop
#: behaviours first (they can always suppress), then the movers of the table's rows above.
WHEEL_SETPOINT_BEHAVIOURS = (
    "StopOnEmergency",
    "StopOutsideField",
    "FollowPath",
    "FollowHeadlandPath",
    "FollowRow",
    "Listen2RemoteControl",
)
STOP_BEHAVIOURS = ("StopOnEmergency", "StopOutsideField")

# fmt: off
#: Beyond the paper (§4.3's unfinished goal, §5): vision-guided row following. As Table 1, but in
#: the main field (the hoe in it, or the camera's view already in it at a pass's start) FollowRow
#: is not suppressed and suppresses FollowPath as soon as it has a line m (RowFitted); while it
#: has none, FollowPath drives on GPS. The headland turns are FollowHeadlandPath's, as in Table 1.
#: The fourth column is RowFitted (blank: any value).
TABLE_FOLLOW_ROWS: tuple[Rule, ...] = (
    #     Auto  Act  Rows  Name                       Rel  Sup  Fit
    Rule(1,    0,   0,    "FollowPath",               1,   1),
    Rule(1,    0,   1,    "FollowPath",               1,   0,   0),
    Rule(1,    0,   1,    "FollowPath",               1,   1,   1),
    Rule(1,    1,   _,    "FollowPath",               1,   0,   0),
    Rule(1,    1,   _,    "FollowPath",               1,   1,   1),
    Rule(1,    0,   0,    "FollowHeadlandPath",       1,   0),
    Rule(1,    0,   1,    "FollowHeadlandPath",       1,   1),
    Rule(1,    1,   0,    "FollowHeadlandPath",       1,   1),
    Rule(1,    1,   1,    "FollowHeadlandPath",       1,   1),
    Rule(1,    0,   0,    "FollowRow",                1,   1),
    Rule(1,    0,   1,    "FollowRow",                1,   1,   0),
    Rule(1,    0,   1,    "FollowRow",                1,   0,   1),
    Rule(1,    1,   _,    "FollowRow",                1,   1,   0),
    Rule(1,    1,   _,    "FollowRow",                1,   0,   1),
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

MissionKind = Literal["gps", "map-rows", "follow-rows"]
"""The missions the deliberate layer can give (``rowpilot simulate --mission``, ``POST
/api/runs``)."""


@dataclass(frozen=True, slots=True)
class MissionSpec:
    """A mission as the supervisory layer knows it.

    Attributes:
        name: the mission.
        table: its release/suppression table.
        camera: the row camera runs and FollowRow perceives rows (builds C, fits m).
        map_rows: the row positions FollowRow adds to C are kept with the run (mapped rows).
        row_frame: where FollowRow places C and the hoe: ``field`` by the GNSS (the paper's
            mapping), ``robot`` by the wheels' odometry (following the row the camera sees,
            the GNSS's scatter kept from the hoe).
    """

    name: MissionKind
    table: tuple[Rule, ...]
    camera: bool
    map_rows: bool
    row_frame: Literal["field", "robot"] = "field"

    @property
    def uses_row_fitted(self) -> bool:
        """Whether the table reads the RowFitted perception."""
        return any(r.row_fitted is not None for r in self.table)


#: The missions, next to Table 1. ``gps`` is the navigation core's mission: Table 1 without a
#: camera (FollowRow is released and suppressed but sees no images). ``map-rows`` is the paper's
#: mission of §3.2/§4.3, GPS path following while mapping crop rows: Table 1 with the camera,
#: FollowRow mapping by the GNSS. ``follow-rows`` hands the passes to FollowRow, which places the
#: rows and the hoe by the wheels' odometry.
MISSIONS: dict[str, MissionSpec] = {
    "gps": MissionSpec("gps", TABLE_1, camera=False, map_rows=False),
    "map-rows": MissionSpec("map-rows", TABLE_1, camera=True, map_rows=True),
    "follow-rows": MissionSpec(
        "follow-rows", TABLE_FOLLOW_ROWS, camera=True, map_rows=True, row_frame="robot"
    ),
}

BEHAVIOURS: tuple[str, ...] = tuple(dict.fromkeys(r.behaviour for r in TABLE_1))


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
    autonomous: bool,
    act_in_mid_field: bool,
    rows_in_view: bool,
    row_fitted: bool = False,
    table: tuple[Rule, ...] = TABLE_1,
) -> dict[str, tuple[bool, bool]]:
    """(released, suppressed) of every behaviour under the given perceptions: the first
    matching row of ``table`` for each behaviour (Table 1 by default)."""
    out: dict[str, tuple[bool, bool]] = {name: (False, False) for name in BEHAVIOURS}
    for name in BEHAVIOURS:
        for rule in table:
            if rule.behaviour == name and rule.matches(
                autonomous, act_in_mid_field, rows_in_view, row_fitted
            ):
                out[name] = (bool(rule.released), bool(rule.suppressed))
                break
    return out


_PERCEPTIONS = ("Autonomous", "ActInMidField", "RowsInViewOfCam", "RowFitted")


def _perception_words(perception: tuple[bool, ...]) -> str:
    return " ".join(f"{n}={int(v)}" for n, v in zip(_PERCEPTIONS, perception, strict=False))


class Supervisor:
    """Applies a mission's table (Table 1 by default) to the behaviours and arbitrates their
    wheel setpoints."""

    def __init__(
        self, behaviours: Mapping[str, Behaviour], mission: MissionSpec | None = None
    ) -> None:
        missing = [n for n in BEHAVIOURS if n not in behaviours]
        if missing:
            raise ValueError(f"behaviours missing: {', '.join(missing)}")
        self.mission = spec = mission or MISSIONS["gps"]
        unknown = {r.behaviour for r in spec.table} - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours in the {spec.name} table: {sorted(unknown)}")
        self.behaviours = dict(behaviours)
        self.perception = (False, False, False)
        #: RowFitted, the fourth perception (read only when the mission's table uses it).
        self.row_fitted = False
        self.transmitted: str | None = None
        self.overridden_by: dict[str, str] = {}
        self._uses_fit = spec.uses_row_fitted
        fits = (False, True) if self._uses_fit else (False,)
        self._decisions = {
            (a, b, c, f): decide(a, b, c, f, spec.table)
            for a in (False, True)
            for b in (False, True)
            for c in (False, True)
            for f in fits
        }

    def update(
        self, t_s: float, autonomous: bool, act: bool, rows: bool, row_fitted: bool = False
    ) -> list[Event]:
        """Release and suppress per the mission's table; one event per change, with the
        perception (RowFitted only for a table that reads it)."""
        events: list[Event] = []
        fitted = row_fitted and self._uses_fit
        old: tuple[bool, ...] = self.perception
        new: tuple[bool, ...] = (autonomous, act, rows)
        if self._uses_fit:
            old, new = (*old, self.row_fitted), (*new, fitted)
        if new != old:
            names = _PERCEPTIONS[: len(new)]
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
            self.perception = (autonomous, act, rows)
            self.row_fitted = fitted
        spec = self.mission
        table = "Table 1" if spec.table is TABLE_1 else f"the {spec.name} table"
        why = f"{table} with {_perception_words(new)}"
        for name, (released, suppressed) in self._decisions[
            (autonomous, act, rows, fitted)
        ].items():
            b = self.behaviours[name]
            if b.released != released:
                kind = EventKind.RELEASED if released else EventKind.UNRELEASED
                events.append(Event(t_s, kind, why, name))
            if b.suppressed != suppressed:
                kind = EventKind.SUPPRESSED if suppressed else EventKind.UNSUPPRESSED
                events.append(Event(t_s, kind, why, name))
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
