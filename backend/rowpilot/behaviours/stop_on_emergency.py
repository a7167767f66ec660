"""StopOnEmergency (paper §3.6): zero wheel setpoints on any emergency.

Sources: the remote control's emergency button, the safety officer's remote switch, the
remote control (operator link) out of range, a CAN communication error (a wheel module silent),
the console's emergency stop, and — Rowpilot's addition for the loss of GNSS — no position for
``gnss_timeout_s`` or a fix below RTK fixed for ``gnss_degraded_stop_s`` in autonomous mode.
Every source latches until ``reset`` is called with its cause gone: a robot does not drive off by
itself when a radio link comes back.
"""

from __future__ import annotations

from dataclasses import dataclass

from rowpilot.behaviours.base import Mover
from rowpilot.events import Event, EventKind
from rowpilot.robot import Motion, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import STOP

SOURCES = ("console", "remote", "safety_switch", "link", "can", "gnss")
_STOP = Motion(STOP, engaged=True)
_IDLE = Motion(STOP, engaged=False)


@dataclass(frozen=True, slots=True)
class EmergencyParams:
    """Timeouts of StopOnEmergency.

    Attributes:
        link_timeout_s: operator link silent this long is "remote control out of range";
            None when no link is supervised (a headless simulation).
        can_timeout_s: a wheel module silent this long is a CAN communication error.
        gnss_timeout_s: no GNSS position for this long (autonomous mode).
        gnss_degraded_stop_s: fix below RTK fixed for this long (autonomous mode); None: never.
    """

    link_timeout_s: float | None = 1.0
    can_timeout_s: float = 0.2
    gnss_timeout_s: float = 1.0
    gnss_degraded_stop_s: float | None = 5.0


class StopOnEmergency(Mover):
    """Always released; engaged while any emergency source is active."""

    name = "StopOnEmergency"

    def __init__(self, params: EmergencyParams | None = None) -> None:
        super().__init__()
        self.params = params or EmergencyParams()
        self.active: dict[str, str] = {}
        self.autonomous = False
        self._degraded_since: float | None = None

    @property
    def engaged(self) -> bool:
        """Whether any emergency source is active."""
        return bool(self.active)

    def _causes(self, s: Sensed) -> dict[str, str]:
        p = self.params
        causes: dict[str, str] = {}
        if s.console_estop:
            causes["console"] = "emergency stop pressed on the console"
        if s.remote.emergency:
            causes["remote"] = "emergency button pressed on the remote control"
        if s.safety_switch:
            causes["safety_switch"] = "safety officer's remote switch"
        if p.link_timeout_s is not None and s.link_age_s > p.link_timeout_s:
            causes["link"] = f"remote control out of range: no heartbeat for {s.link_age_s:.1f} s"
        silent = [str(i) for i, age in enumerate(s.wheel_silence_s) if age > p.can_timeout_s]
        if silent:
            causes["can"] = f"CAN communication error: wheel module {', '.join(silent)} silent"
        if self.autonomous:
            if s.gnss_age_s > p.gnss_timeout_s:
                causes["gnss"] = f"no GNSS position for {s.gnss_age_s:.1f} s"
            if s.gnss_quality is FixQuality.RTK_FIXED:
                self._degraded_since = None
            elif self._degraded_since is None:
                self._degraded_since = s.t_s
            if (
                p.gnss_degraded_stop_s is not None
                and self._degraded_since is not None
                and s.t_s - self._degraded_since >= p.gnss_degraded_stop_s
            ):
                causes["gnss"] = (
                    f"GNSS fix {s.gnss_quality.value} for "
                    f"{s.t_s - self._degraded_since:.1f} s (RTK fixed needed)"
                )
        else:
            self._degraded_since = None
        return causes

    def step(self, sensed: Sensed) -> Motion:
        """Latch new emergency sources; engaged means the robot must stop."""
        for source, reason in self._causes(sensed).items():
            if source not in self.active:
                self.active[source] = reason
                self.events.append(
                    Event(sensed.t_s, EventKind.EMERGENCY, reason, self.name, {"source": source})
                )
        return _STOP if self.active else _IDLE

    def engage(self, t_s: float, source: str, reason: str) -> None:
        """Engage at once from outside the control tick (the console's e-stop request)."""
        if source not in self.active:
            self.active[source] = reason
            self.events.append(
                Event(t_s, EventKind.EMERGENCY, reason, self.name, {"source": source})
            )

    def reset(self, sensed: Sensed) -> list[str]:
        """Release every latched source whose cause is gone; returns those still active."""
        causes = self._causes(sensed)
        for source in list(self.active):
            if source not in causes:
                del self.active[source]
                self.events.append(
                    Event(
                        sensed.t_s,
                        EventKind.EMERGENCY_CLEARED,
                        f"{source} emergency reset",
                        self.name,
                        {"source": source},
                    )
                )
        return sorted(self.active)
