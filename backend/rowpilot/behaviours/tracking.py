"""What FollowPath and FollowHeadlandPath share: the pose they steer on, and turning the errors
of a projection into virtual-wheel setpoints (§3.3), with the errors set to zero while the GPS
quality is poor.

The paper steered on each RTK fix as it came (``steer_on="gnss"``), so every epoch's scatter
reached the wheels: its straight-line error, 1.6 cm std, is "approximately equal to the RTK-DGPS
accuracy" (§5). By default path following steers on the odometry filter's pose instead
(``steer_on="fused"``, ``sensors/odometry.py``): the fixes fused with the wheels' angles and
speeds, which the receiver's epoch-to-epoch scatter hardly moves. In the simulator that lowers
the hoe's true error to the path, on the passes and where it leaves a turn, at 0.3–1.0 m/s
(``docs/navigation.md``, "The pose path following steers on"). The safety checks
(StopOutsideField, CheckActuatorInMidField, CheckRowsInViewOfCam) keep the receiver's own fix.
"""

from __future__ import annotations

from typing import Literal, Protocol

from rowpilot.geometry import Pose
from rowpilot.geometry.projection import Projection
from rowpilot.robot import Motion, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import crab_and_turn

#: What path following steers on: the odometry filter's fused pose, or each fix (the paper's).
SteerOn = Literal["fused", "gnss"]


def steering_pose(sensed: Sensed, steer_on: SteerOn) -> Pose | None:
    """The pose path following steers on this tick: the fused pose when asked for and there is
    one, else the receiver's; None without a fix (the filter does not carry a lost fix on)."""
    if sensed.pose is None:
        return None
    if steer_on == "fused" and sensed.fused is not None:
        return sensed.fused
    return sensed.pose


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
