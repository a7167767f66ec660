"""Planar poses in the field frame (x east, y north, heading CCW from east)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Pose:
    """A position and heading in the field frame."""

    x: float
    y: float
    heading: float

    def transform(self, x_v: float, y_v: float) -> tuple[float, float]:
        """A vehicle-frame point (x forward, y left) in the field frame."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (self.x + c * x_v - s * y_v, self.y + s * x_v + c * y_v)

    def transform_all(self, pts: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
        """Several vehicle-frame points in the field frame."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        x0, y0 = self.x, self.y
        return [(x0 + c * px - s * py, y0 + s * px + c * py) for px, py in pts]

    def offset(self, x_v: float, y_v: float) -> Pose:
        """The pose of a point fixed to the vehicle, with the vehicle's heading."""
        x, y = self.transform(x_v, y_v)
        return Pose(x, y, self.heading)
