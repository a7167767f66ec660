"""OperateLamp (paper §3.6): the five lamps of the signal tower (``vehicle/lamps.py``) show whether
FollowHeadlandPath is suppressed, whether the remote's emergency button is pressed (here: whether
any emergency stop is active, the remote's button among them), whether the GPS has an accurate
(RTK fixed) position, and whether the robot is in manual or autonomous mode.
"""

from __future__ import annotations

from rowpilot.behaviours.base import Behaviour
from rowpilot.sensors.fix import FixQuality


class OperateLamp(Behaviour):
    """Switches the five lamps."""

    name = "OperateLamp"

    def step(
        self,
        headland_path_suppressed: bool,
        remote_emergency: bool,
        gnss_quality: FixQuality,
        autonomous: bool,
    ) -> dict[str, bool]:
        """The state of each lamp."""
        return {
            "headland_path_suppressed": headland_path_suppressed,
            "emergency": remote_emergency,
            "gps_accurate": gnss_quality is FixQuality.RTK_FIXED,
            "manual": not autonomous,
            "autonomous": autonomous,
        }
