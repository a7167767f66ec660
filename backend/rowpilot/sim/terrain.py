"""The simulated field's tilt: a plane sloping down towards one direction, and the roll and
pitch it gives a robot standing on it at a heading (paper §5: "fields that have partly inclined
surfaces or are completely inclined").

The field frame stays the horizontal map frame GNSS positions are in: the simulator's poses are
horizontal projections, the dynamics stay planar (on a 5° slope distances along the ground
differ from horizontal ones by 0.4 %, and the downhill pull on the wheels is not modelled). The
tilt acts on what is mounted high: the antennas (2 m), and the IMU that measures it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Terrain:
    """A plane field.

    Attributes:
        slope_rad: the steepest slope of the plane (0: flat).
        downhill_rad: the direction the plane falls towards, field frame (counter-clockwise
            from x, east).
        roll_rad: a constant extra roll of the robot itself, positive = left side up (the
            simulator's old ``roll_deg`` knob: the same tilt at every heading).
    """

    slope_rad: float = 0.0
    downhill_rad: float = 0.0
    roll_rad: float = 0.0

    @classmethod
    def side_slope(
        cls, slope_deg: float, pass_heading_rad: float, roll_deg: float = 0.0
    ) -> Terrain:
        """A side slope across passes driven at ``pass_heading_rad``, falling to the right of
        that direction: on those passes the robot's left side is up (roll +slope), on the passes
        back its right side (roll −slope)."""
        return cls(
            math.radians(slope_deg), pass_heading_rad - math.pi / 2.0, math.radians(roll_deg)
        )

    @property
    def flat(self) -> bool:
        """Whether nothing is tilted."""
        return self.slope_rad == 0.0 and self.roll_rad == 0.0

    def attitude(self, heading_rad: float) -> tuple[float, float]:
        """(roll, pitch) of a robot on the plane heading ``heading_rad`` (roll positive left side
        up, pitch positive nose down, as in ``sensors.gnss``).

        The plane's normal, in the frame turned by the heading, is (sin s · cos d, sin s · sin d,
        cos s) with d the downhill direction relative to the heading; the vehicle's z axis
        Rz(h) · Ry(pitch) · Rx(roll) · ẑ = (sin p cos r, −sin r, cos p cos r) must equal it.
        """
        s = self.slope_rad
        if s == 0.0:
            return self.roll_rad, 0.0
        d = self.downhill_rad - heading_rad
        ss = math.sin(s)
        roll = math.asin(-ss * math.sin(d))
        pitch = math.atan2(ss * math.cos(d), math.cos(s))
        return roll + self.roll_rad, pitch
