"""OperateHitch (paper §3.6): hitch down (minimum height) while the actuator is in the main
field, up (maximum height) otherwise, by on/off control of the hitch valve."""

from __future__ import annotations

from rowpilot.behaviours.base import Actor, Decided
from rowpilot.robot import Sensed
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

    def step(self, sensed: Sensed, decided: Decided) -> int:
        """On/off valve command for the measured hitch height (hold while it is unknown)."""
        self.target_m = self._min if decided.act_in_mid_field else self._max
        height_m = sensed.hitch_height_m
        if height_m < self.target_m - HITCH_DEADBAND_M:
            return 1
        if height_m > self.target_m + HITCH_DEADBAND_M:
            return -1
        return 0
