"""What FollowPath and FollowHeadlandPath share: turning the errors of a projection into
virtual-wheel setpoints (§3.3), with the errors set to zero while the GPS quality is poor."""

from __future__ import annotations

from typing import Protocol

from rowpilot.geometry.projection import Projection
from rowpilot.robot import Motion
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import crab_and_turn


class Controller(Protocol):
    """A P or PI controller."""

    def update(self, error: float, dt_s: float) -> float:
        """One control step."""
        ...


def track(
    proj: Projection,
    quality: FixQuality,
    lateral: Controller,
    heading: Controller,
    dt_s: float,
    speed_mps: float,
    turn_feedforward_rad: float = 0.0,
) -> Motion:
    """Setpoints from a projection: the lateral controller gives the parallel (crab) part of the
    steering, the heading controller the opposite (turning) part. The Motion reports the measured
    errors even while they are zeroed for control (RTK not fixed)."""
    good = quality is FixQuality.RTK_FIXED
    crab = lateral.update(proj.lateral_error_m if good else 0.0, dt_s)
    turn = heading.update(proj.heading_error_rad if good else 0.0, dt_s) + turn_feedforward_rad
    return Motion(
        crab_and_turn(speed_mps, crab, turn), proj.lateral_error_m, proj.heading_error_rad
    )
