"""Coordinate frames, angles and plane geometry shared by every layer."""

from rowpilot.geometry.angles import bearing_deg, heading_of, normalize_angle
from rowpilot.geometry.frame import FieldFrame, GeoPoint
from rowpilot.geometry.pose import Pose

__all__ = ["FieldFrame", "GeoPoint", "Pose", "bearing_deg", "heading_of", "normalize_angle"]
