"""The response models' shared pieces: the point, survey-label and mode types, the base model
(``rowpilot.wire``, which the telemetry frame shares)."""

from __future__ import annotations

from typing import Literal

from rowpilot.wire import Mode, ResponseModel

__all__ = ["GeoPoint", "Mode", "Point", "ResponseModel", "SurveyLabel"]

Point = tuple[float, float]
"""A field-frame point ``[x, y]`` (m)."""

SurveyLabel = Literal["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "A", "B", "C", "D"]
"""A survey point (``rowpilot.survey.LABELS``)."""


class GeoPoint(ResponseModel):
    """A WGS 84 position (degrees)."""

    lat: float
    lon: float
