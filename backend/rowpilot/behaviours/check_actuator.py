"""CheckActuatorInMidField (paper §3.6): is the actuator (the hoe) inside the main field?

It perceives only; its result, ActInMidField, goes to the supervisor.
"""

from __future__ import annotations

from collections.abc import Sequence

from rowpilot.behaviours.base import HYSTERESIS_M, Perceiver
from rowpilot.geometry.polygon import inside_with_hysteresis
from rowpilot.robot import Sensed
from rowpilot.vehicle.params import VehicleParams


class CheckActuatorInMidField(Perceiver):
    """Sets ``act_in_mid_field`` from the hoe position with the point-in-polygon test."""

    name = "CheckActuatorInMidField"

    def __init__(
        self,
        main_ring: Sequence[tuple[float, float]],
        vehicle: VehicleParams,
        band_m: float = HYSTERESIS_M,
    ) -> None:
        super().__init__()
        self.ring = list(main_ring)
        self._hoe = (vehicle.hoe_x_m, vehicle.hoe_y_m)
        self.act_in_mid_field = False
        self.band_m = band_m

    def on_unrelease(self) -> None:
        self.act_in_mid_field = False

    def step(self, sensed: Sensed) -> bool:
        """Update and return ActInMidField (kept as it was while there is no position)."""
        if sensed.pose is not None and self.ring:
            hoe = sensed.pose.transform(*self._hoe)
            self.act_in_mid_field = inside_with_hysteresis(
                (hoe,), self.ring, self.act_in_mid_field, self.band_m
            )
        return self.act_in_mid_field
