"""The graded GNSS policy: what the robot does while its fix is below RTK fixed, and when it goes
back to work.

The paper zeroes the lateral and heading errors while the fix is not RTK fixed (§3.3) and drives
on, straight; Rowpilot's StopOnEmergency stops the robot after 5 s of it, or after 1 s without a
position. Driving on blind at working speed moves the hoe centimetres off the row, which a hoe
between sugar-beet rows 0.5 apart does not forgive, so Rowpilot's default is to **hold**:

* **RTK fixed** → work.
* **Float, DGPS or GPS** (a position, not good enough to hoe by) → ``hold`` (the default): stand
  where it is, the hoe left as it is (standing, it cuts nothing; down, the work goes on from the
  same point without the 4 s of lowering); or ``slow``: drive on at ``slow_mps`` with the errors
  zeroed, as the paper does but slower, StopOnEmergency stopping it after 5 s; or ``drive``: the
  paper's, on at the set speed with the errors zeroed, stopped after 5 s.
* **No position, or a stale one** → StopOnEmergency's emergency stop after 1 s (latching: the
  operator resets it and resumes the run, which holds until the hoe is down).
* **Back to work** only once the fix has been RTK fixed for ``fixed_for_s`` without a break
  (hysteresis): a fix that flickers keeps the robot holding, and gives one event when it
  starts and one when it is over, however often it flickers; the "GPS accurate" lamp follows
  the same state.

Settable per field (``gnss_degraded``, ``gnss_slow_mps``, ``gnss_fixed_s`` in the field's
settings) and per run. Pure: readings' quality in, a speed limit and events out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from rowpilot.events import Event, EventKind
from rowpilot.sensors.fix import FixQuality

DegradedMode = Literal["hold", "slow", "drive"]
DEGRADED_MODES: tuple[DegradedMode, ...] = ("hold", "slow", "drive")


@dataclass(frozen=True, slots=True)
class GnssPolicy:
    """What the robot does with a fix below RTK fixed.

    Attributes:
        degraded: ``hold`` (stand), ``slow`` (on at ``slow_mps``, errors zeroed) or ``drive``
            (on at the set speed, errors zeroed: the paper's).
        slow_mps: the speed of ``slow``.
        fixed_for_s: back to work once the fix has been RTK fixed this long without a break.
    """

    degraded: DegradedMode = "hold"
    slow_mps: float = 0.1
    fixed_for_s: float = 3.0

    @property
    def limit_mps(self) -> float | None:
        """The speed while degraded (None: no limit)."""
        return {"hold": 0.0, "slow": self.slow_mps, "drive": None}[self.degraded]


class GnssGate:
    """The policy's state over the control ticks: working, or degraded until the fix has been
    RTK fixed long enough."""

    def __init__(self, policy: GnssPolicy | None = None) -> None:
        self.policy = policy or GnssPolicy()
        self.working = True
        self._fixed_since: float | None = None
        self.events: list[Event] = []

    def step(self, t_s: float, quality: FixQuality, has_position: bool) -> float | None:
        """This tick's speed limit (None: none)."""
        fixed = quality is FixQuality.RTK_FIXED and has_position
        if self.working:
            if not fixed:
                self.working = False
                self._fixed_since = None
                what = {
                    "hold": "holding",
                    "slow": f"slowing to {self.policy.slow_mps:g} m/s",
                    "drive": "driving on, the errors zeroed",
                }[self.policy.degraded]
                self.events.append(
                    Event(
                        t_s,
                        EventKind.PERCEPTION,
                        f"GNSS {quality.value if has_position else 'without a position'}: "
                        f"{what} until RTK fixed for {self.policy.fixed_for_s:g} s",
                        None,
                        {
                            "gnss": "degraded",
                            "quality": quality.value,
                            "policy": self.policy.degraded,
                        },
                    )
                )
        elif not fixed:
            self._fixed_since = None
        else:
            if self._fixed_since is None:
                self._fixed_since = t_s
            if t_s - self._fixed_since >= self.policy.fixed_for_s - 1e-9:
                self.working = True
                self.events.append(
                    Event(
                        t_s,
                        EventKind.PERCEPTION,
                        f"RTK fixed for {self.policy.fixed_for_s:g} s: back to work",
                        None,
                        {"gnss": "working"},
                    )
                )
        return None if self.working else self.policy.limit_mps

    def take_events(self) -> list[Event]:
        """The events since the last call."""
        out, self.events = self.events, []
        return out


def policy_from(
    degraded: str | None, slow_mps: float | None, fixed_for_s: float | None
) -> GnssPolicy:
    """The policy a field's settings give (``None``: the default of each)."""
    base = GnssPolicy()
    mode = degraded if degraded in DEGRADED_MODES else base.degraded
    return GnssPolicy(
        mode,
        base.slow_mps if slow_mps is None else float(slow_mps),
        base.fixed_for_s if fixed_for_s is None else float(fixed_for_s),
    )


def check_policy(degraded: object, slow_mps: object, fixed_for_s: object) -> str | None:
    """Why these policy settings are wrong, or None (``None`` values: not set)."""
    if degraded is not None and degraded not in DEGRADED_MODES:
        return f"gnss_degraded must be one of {', '.join(DEGRADED_MODES)}, not {degraded!r}"
    for key, value, low, high in (
        ("gnss_slow_mps", slow_mps, 0.0, 2.0),
        ("gnss_fixed_s", fixed_for_s, 0.0, 600.0),
    ):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"{key} must be a number, not {value!r}"
        if not math.isfinite(value) or not low < value <= high:
            return f"{key} must be above {low:g} and at most {high:g}, got {value}"
    return None


__all__ = [
    "DEGRADED_MODES",
    "DegradedMode",
    "GnssGate",
    "GnssPolicy",
    "check_policy",
    "policy_from",
]
