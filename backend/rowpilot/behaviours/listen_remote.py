"""Listen2RemoteControl (paper §3.6): the joystick and steering mode to virtual-wheel setpoints;
the vehicle model then gives the four wheels."""

from __future__ import annotations

from rowpilot.behaviours.base import Mover
from rowpilot.robot import Motion, Sensed
from rowpilot.vehicle.kinematics import steer


class Listen2RemoteControl(Mover):
    """Manual driving from the remote control."""

    name = "Listen2RemoteControl"

    def step(self, sensed: Sensed) -> Motion:
        """Setpoints from the current joystick position."""
        r = sensed.remote
        return Motion(steer(r.mode, r.speed_mps, r.steer_rad))
