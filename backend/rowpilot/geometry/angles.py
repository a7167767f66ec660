"""Angle helpers. Field-frame headings are radians counter-clockwise from east (x)."""

from __future__ import annotations

import math


def normalize_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def heading_of(dx: float, dy: float) -> float:
    """Field-frame heading (rad, CCW from east) of the vector (dx, dy)."""
    return math.atan2(dy, dx)


def bearing_deg(heading_rad: float) -> float:
    """Compass bearing in degrees [0, 360), clockwise from north, of a field-frame heading."""
    return (90.0 - math.degrees(heading_rad)) % 360.0
