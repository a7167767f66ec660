"""WheelSpeedControl and WheelAngleControl (paper §3.6): always released; they turn the
transmitted four-wheel setpoints into valve commands, one PI speed controller and one P +
Smith predictor angle controller per wheel."""

from __future__ import annotations

from rowpilot.behaviours.base import Actor, Decided
from rowpilot.robot import Sensed
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vehicle.wheel_control import WheelAnglePSmith, WheelSpeedPI


class WheelSpeedControl(Actor[list[float]]):
    """Four PI controllers; a silent wheel gets a neutral valve."""

    name = "WheelSpeedControl"

    def __init__(self, vehicle: VehicleParams, dt_s: float) -> None:
        super().__init__()
        self._pi = [WheelSpeedPI(vehicle, dt_s) for _ in range(4)]

    def step(self, sensed: Sensed, decided: Decided) -> list[float]:
        """Drive valve per wheel."""
        out = []
        speeds = decided.setpoints.speeds_mps
        for pi, sp, m in zip(self._pi, speeds, sensed.wheels, strict=True):
            if m is None:
                pi.reset()
                out.append(0.0)
            else:
                out.append(pi.update(sp, m.speed_mps))
        return out


class WheelAngleControl(Actor[list[float]]):
    """Four P + Smith predictor controllers; a silent wheel gets a neutral valve."""

    name = "WheelAngleControl"

    def __init__(self, vehicle: VehicleParams, dt_s: float) -> None:
        super().__init__()
        self._p = [WheelAnglePSmith(vehicle, dt_s) for _ in range(4)]

    def step(self, sensed: Sensed, decided: Decided) -> list[float]:
        """Steering valve per wheel."""
        out = []
        angles = decided.setpoints.angles_rad
        for ctl, sp, m in zip(self._p, angles, sensed.wheels, strict=True):
            if m is None:
                ctl.reset(ctl.model_rad)
                out.append(0.0)
            else:
                out.append(ctl.update(sp, m.angle_rad))
        return out
