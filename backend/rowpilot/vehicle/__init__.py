"""The platform: dimensions, the vehicle model, hydraulic wheel modules and their control."""

from rowpilot.vehicle.kinematics import (
    STOP,
    BodyFromWheels,
    BodyVelocity,
    DriveCommand,
    SteeringMode,
    WheelSetpoints,
    body_velocity,
    steer,
    wheel_setpoints,
)
from rowpilot.vehicle.params import WHEELS, VehicleParams

__all__ = [
    "STOP",
    "WHEELS",
    "BodyFromWheels",
    "BodyVelocity",
    "DriveCommand",
    "SteeringMode",
    "VehicleParams",
    "WheelSetpoints",
    "body_velocity",
    "steer",
    "wheel_setpoints",
]
