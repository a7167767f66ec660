"""OperateLamp (paper §3.6): the five lamps of the signal tower (``vehicle/lamps.py``) show whether
FollowHeadlandPath is suppressed, whether the remote's emergency button is pressed (here: whether
any emergency stop is active, the remote's button among them), whether the GPS has an accurate
(RTK fixed) position (here: held so for as long as the GNSS policy asks before going back to
work), and whether the robot is in manual or autonomous mode.
"""

from __future__ import annotations

from rowpilot.behaviours.base import Actor, Decided
from rowpilot.robot import Sensed
from rowpilot.sensors.fix import FixQuality


class OperateLamp(Actor[dict[str, bool]]):
    """Switches the five lamps."""

    name = "OperateLamp"

    def step(self, sensed: Sensed, decided: Decided) -> dict[str, bool]:
        """The state of each lamp."""
        autonomous = sensed.remote.autonomous
        return {
            "headland_path_suppressed": decided.headland_path_suppressed,
            "emergency": decided.emergency,
            # RTK fixed, and (the GNSS policy's hysteresis) for long enough: a flickering fix
            # switches the lamp off once and on once, not at every flicker.
            "gps_accurate": sensed.gnss_quality is FixQuality.RTK_FIXED and decided.gnss_working,
            "manual": not autonomous,
            "autonomous": autonomous,
        }
