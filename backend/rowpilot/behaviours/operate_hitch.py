"""OperateHitch (paper §3.6): hitch down (minimum height) while the actuator is in the main
field, up (maximum height) otherwise, by on/off control of the hitch valve.

Lowered ahead of the field: the paper lowers the hoe where it enters the main field, so the
first metre or so of every pass (the hitch's 0.40 m travel at 0.10 m/s, 4 s of driving) went
unworked. Here the hoe also goes down while, lined up with the pass it is about to begin, it is
within that lowering time of the pass's start (``Decided.hoe_entering``): it works from the
field's edge. It is raised where the paper raises it.
"""

from __future__ import annotations

import math

from rowpilot.behaviours.base import Actor, Decided
from rowpilot.robot import Sensed
from rowpilot.vehicle.hitch import HITCH_DOWN_TOLERANCE_M
from rowpilot.vehicle.params import VehicleParams

#: On/off control holds within this distance of the target.
HITCH_DEADBAND_M = 0.01


class OperateHitch(Actor[int]):
    """Returns the hitch valve: +1 up, −1 down, 0 hold."""

    name = "OperateHitch"

    def __init__(self, vehicle: VehicleParams) -> None:
        super().__init__()
        self._min = vehicle.hitch_min_m
        self._max = vehicle.hitch_max_m
        self.target_m = vehicle.hitch_max_m

    def is_down(self, sensed: Sensed) -> bool:
        """Whether the hoe is down (working) by the measured hitch height; a hitch that reports
        no height counts as down (nothing to wait for)."""
        h = sensed.hitch_height_m
        return not math.isfinite(h) or h <= self._min + HITCH_DOWN_TOLERANCE_M

    def is_up(self, sensed: Sensed) -> bool:
        """Whether the hoe is raised, by the measured hitch height; a hitch that reports no
        height counts as up (nothing to wait for)."""
        h = sensed.hitch_height_m
        return not math.isfinite(h) or h >= self._max - HITCH_DOWN_TOLERANCE_M

    def step(self, sensed: Sensed, decided: Decided) -> int:
        """On/off valve command for the measured hitch height (hold while it is unknown)."""
        down = (decided.act_in_mid_field or decided.hoe_entering) and not decided.hoe_held_up
        self.target_m = self._min if down else self._max
        height_m = sensed.hitch_height_m
        if height_m < self.target_m - HITCH_DEADBAND_M:
            return 1
        if height_m > self.target_m + HITCH_DEADBAND_M:
            return -1
        return 0
