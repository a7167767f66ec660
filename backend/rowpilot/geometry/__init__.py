"""Coordinate frames, angles and plane geometry shared by every layer."""

from rowpilot.geometry.angles import bearing_deg, heading_of, normalize_angle
from rowpilot.geometry.frame import FieldFrame, GeoPoint

__all__ = ["FieldFrame", "GeoPoint", "bearing_deg", "heading_of", "normalize_angle"]
