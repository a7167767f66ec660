"""The hitch: a hydraulic cylinder with an on/off valve between a minimum and maximum height."""

from __future__ import annotations

from rowpilot.vehicle.params import VehicleParams

#: The hoe is down (working) while the hitch is within this of its lowest height (OperateHitch's
#: on/off control holds within 1 cm of its target).
HITCH_DOWN_TOLERANCE_M = 0.02


def lowering_s(vehicle: VehicleParams) -> float:
    """How long the hitch takes from its highest to its lowest height."""
    return (vehicle.hitch_max_m - vehicle.hitch_min_m) / vehicle.hitch_speed_mps


class HitchSim:
    """Hitch height moving at the lift speed while its valve is open (+1 up, −1 down)."""

    __slots__ = ("_max", "_min", "_speed", "height_m")

    def __init__(self, params: VehicleParams, height_m: float | None = None) -> None:
        self._min = params.hitch_min_m
        self._max = params.hitch_max_m
        self._speed = params.hitch_speed_mps
        self.height_m = params.hitch_max_m if height_m is None else height_m

    def step(self, valve: int, dt_s: float) -> None:
        """Advance the cylinder by one time step."""
        h = self.height_m + valve * self._speed * dt_s
        self.height_m = min(self._max, max(self._min, h))
