"""The response models' shared pieces: the point, survey-label and mode types, the base model."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

Point = tuple[float, float]
"""A field-frame point ``[x, y]`` (m)."""

SurveyLabel = Literal["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "A", "B", "C", "D"]
"""A survey point (``rowpilot.survey.LABELS``)."""

Mode = Literal["manual", "autonomous"]
"""Who drives: the joystick (manual) or the navigation system (autonomous)."""


class ResponseModel(BaseModel):
    """Base of the response models: every key is always sent, so all are required."""

    model_config = ConfigDict(json_schema_serialization_defaults_required=True)


class GeoPoint(ResponseModel):
    """A WGS 84 position (degrees)."""

    lat: float
    lon: float
