"""What every behaviour shares (paper §2.3): it can be released and suppressed, it perceives and
acts in one step, and it never calls another behaviour.

A released behaviour is active: it steps every tick. A suppressed behaviour still steps (it may
keep perceiving, as FollowHeadlandPath does), but its output is not transmitted: the supervisor
replaces it with the suppressing signal. Subclasses override ``step`` and, where they keep state,
the lifecycle hooks.

The step's contract, by what a behaviour gives:

* a :class:`Perceiver` (CheckActuatorInMidField, CheckRowsInViewOfCam) steps on the tick's
  :class:`~rowpilot.robot.Sensed` and gives its perception (a flag of Table 1);
* a :class:`Mover` (StopOnEmergency, StopOutsideField, FollowPath, FollowHeadlandPath, FollowRow,
  Listen2RemoteControl) steps on the tick's Sensed, with what the deliberate layer gave it before
  (its mission, its settings), and gives a :class:`~rowpilot.robot.Motion` or None; the navigator
  steps the released ones in ``supervisor.WHEEL_SETPOINT_BEHAVIOURS`` order and the supervisor
  arbitrates their outputs by that precedence;
* an :class:`Actor` (WheelAngleControl, WheelSpeedControl, OperateHitch, OperateLamp) steps on
  the tick's Sensed and what the tick decided (:class:`Decided`: the four wheels' setpoints,
  the hoe's place, what the lamps show) and gives one actuator's command (``robot.Actuation``).

Adding a behaviour is one module with such a class, and its rows in the tables
(``supervisor.TABLE_1``; a mover also in ``WHEEL_SETPOINT_BEHAVIOURS``): see
``docs/architecture.md``.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

from rowpilot.events import Event
from rowpilot.robot import Motion, Sensed
from rowpilot.vehicle.kinematics import WheelSetpoints

#: An actor's command: valve openings per wheel, the hitch valve, the lamps' states.
Command = TypeVar("Command")

#: Hysteresis band of the Check behaviours along the main field's boundary: 5 cm, over three
#: times the RTK noise, so their flags do not flicker while a point crosses it (the
#: point-in-polygon test itself is §3.6's).
HYSTERESIS_M = 0.05


class Behaviour:
    """Base of every behaviour: release and suppression state and the lifecycle hooks."""

    name: ClassVar[str] = "Behaviour"

    def __init__(self) -> None:
        self.released = False
        self.suppressed = False
        self.events: list[Event] = []

    def set_state(self, released: bool, suppressed: bool) -> None:
        """Apply the supervisor's decision, calling the hooks on changes."""
        if released != self.released:
            self.released = released
            if released:
                self.on_release()
            else:
                self.on_unrelease()
        if suppressed != self.suppressed:
            self.suppressed = suppressed
            if suppressed:
                self.on_suppress()
            else:
                self.on_unsuppress()

    def on_release(self) -> None:
        """Called when the behaviour is released."""

    def on_unrelease(self) -> None:
        """Called when the behaviour stops being released."""

    def on_suppress(self) -> None:
        """Called when the behaviour becomes suppressed."""

    def on_unsuppress(self) -> None:
        """Called when the behaviour's suppression is lifted."""

    def take_events(self) -> list[Event]:
        """Events the behaviour raised since the last call."""
        out, self.events = self.events, []
        return out


class Perceiver(Behaviour):
    """A behaviour that perceives: its step gives one of the supervisor's perceptions."""

    @abstractmethod
    def step(self, sensed: Sensed) -> bool:
        """This tick's perception."""


class Mover(Behaviour):
    """A behaviour that moves the robot: its step gives wheel setpoints (as a Motion) or none."""

    @abstractmethod
    def step(self, sensed: Sensed) -> Motion | None:
        """This tick's setpoints, or None to transmit nothing."""


@dataclass(frozen=True, slots=True)
class Decided:
    """What the tick decided before the actors act on it.

    Attributes:
        setpoints: the four wheels' setpoints transmitted (from the winning mover's command).
        act_in_mid_field: the hoe is in the main field (CheckActuatorInMidField): hitch down.
        headland_path_suppressed: FollowHeadlandPath is suppressed (its lamp).
        emergency: an emergency stop is active (the red lamp).
        hoe_entering: the hoe, lined up with the next pass, reaches the main field within the
            hitch's lowering time (``planning.mission.Mission.entry_ahead``): lower it now.
        gnss_working: the GNSS policy's state (``gnss_policy.GnssGate``): RTK fixed, and held
            long enough since the last degraded reading.
        hoe_held_up: keep the hoe raised whatever the hoe's place (FollowPath backing up to
            where a resumed run's work stopped).
    """

    setpoints: WheelSetpoints
    act_in_mid_field: bool
    headland_path_suppressed: bool
    emergency: bool
    hoe_entering: bool = False
    gnss_working: bool = True
    hoe_held_up: bool = False


class Actor(Behaviour, Generic[Command]):
    """A behaviour that acts: its step gives one actuator's command."""

    @abstractmethod
    def step(self, sensed: Sensed, decided: Decided) -> Command:
        """This tick's command."""
