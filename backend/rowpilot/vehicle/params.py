"""The platform's dimensions and actuator figures (paper §2.1–2.2).

Vehicle frame: origin at the robot middle (exactly between the four wheels), x forward, y left,
z up, metres. Figures the paper does not give are marked as assumptions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Wheel order used everywhere: front left, front right, rear left, rear right.
WHEELS = ("front_left", "front_right", "rear_left", "rear_right")


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Dimensions and actuator limits of the weeding robot.

    Attributes:
        wheelbase_m: 1.91 m (§2.1).
        track_m: 1.5 m (§2.1).
        max_wheel_angle_rad: ±111°, a control limit that keeps the sensor cables from
            twisting (§2.1).
        wheel_radius_m: assumption (not in the paper): 0.375 m.
        wheel_width_m: 0.16 m (§2.1).
        front_x_m, rear_x_m, half_width_m: the robot contour, a rectangle 2.80 m long (including
            the hitch) and 1.75 m wide (§2.1), wheels included.
        hoe_x_m, hoe_y_m: the hoe in the middle of the rear hitch (§2.1, §3.3).
        antenna1, antenna2: GNSS antennas (x, y, z); about 2 m above the soil (§5); their
            horizontal placement is an assumption. Antenna 1 gives the position, the pair the
            heading; antenna 1 sits above the hoe so that heading noise does not enter the
            hoe position, the quantity FollowPath controls (at 1.9 m lever arm the 0.3° heading
            noise alone would add 1 cm).
        camera_x_m, camera_y_m: the camera's position; its height and tilt live with the camera
            model (0.9 m, 37° from vertical, §2.2).
        steering_rate_max_rad_s: top steering speed of a hydraulic wheel module (assumption).
        steering_delay_s: transport delay of a steering valve (assumption).
        drive_time_constant_s: first-order lag of a drive motor's speed (assumption).
        drive_delay_s: transport delay of a drive valve (assumption).
        max_wheel_speed_mps: top wheel speed (assumption).
        encoder_ppr: wheel-speed encoder pulses per revolution: 100 (§2.2).
        wheel_angle_accuracy_rad: wheel-angle sensor accuracy: 1° (§2.2).
        hitch_min_m, hitch_max_m, hitch_speed_mps: hitch heights and lift speed (assumption).
    """

    wheelbase_m: float = 1.91
    track_m: float = 1.5
    max_wheel_angle_rad: float = math.radians(111.0)
    wheel_radius_m: float = 0.375
    wheel_width_m: float = 0.16
    front_x_m: float = 1.33
    rear_x_m: float = -1.47
    half_width_m: float = 0.875
    hoe_x_m: float = -1.40
    hoe_y_m: float = 0.0
    antenna1: tuple[float, float, float] = (-1.40, 0.0, 2.0)
    antenna2: tuple[float, float, float] = (0.60, 0.0, 2.0)
    camera_x_m: float = 1.20
    camera_y_m: float = 0.0
    steering_rate_max_rad_s: float = math.radians(60.0)
    steering_delay_s: float = 0.06
    drive_time_constant_s: float = 0.15
    drive_delay_s: float = 0.04
    max_wheel_speed_mps: float = 2.0
    encoder_ppr: int = 100
    wheel_angle_accuracy_rad: float = math.radians(1.0)
    hitch_min_m: float = 0.05
    hitch_max_m: float = 0.45
    hitch_speed_mps: float = 0.10

    @property
    def wheel_positions(self) -> tuple[tuple[float, float], ...]:
        """(x, y) of each wheel's steering axis, in WHEELS order."""
        hx, hy = self.wheelbase_m / 2.0, self.track_m / 2.0
        return ((hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy))

    @property
    def contour(self) -> tuple[tuple[float, float], ...]:
        """The robot's outline in the vehicle frame, counter-clockwise: corners and edge middles,
        the positions StopOutsideField checks (§3.6)."""
        f, r, w = self.front_x_m, self.rear_x_m, self.half_width_m
        return ((f, w), (0.0, w), (r, w), (r, 0.0), (r, -w), (0.0, -w), (f, -w), (f, 0.0))
