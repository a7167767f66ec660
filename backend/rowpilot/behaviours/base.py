"""What every behaviour shares (paper §2.3): it can be released and suppressed, it perceives and
acts in one step, and it never calls another behaviour.

A released behaviour is active: it steps every tick. A suppressed behaviour still steps (it may
keep perceiving, as FollowHeadlandPath does), but its output is not transmitted: the supervisor
replaces it with the suppressing signal. Subclasses override ``step`` and, where they keep state,
the lifecycle hooks.
"""

from __future__ import annotations

from typing import ClassVar

from rowpilot.events import Event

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
