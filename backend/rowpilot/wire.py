"""What the JSON the server sends is built on: the base of its models and the driving mode. The
response models (``api/schemas/``) and the live loop's telemetry frame (``live/frame.py``) share
them."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

Mode = Literal["manual", "autonomous"]
"""Who drives: the joystick (manual) or the navigation system (autonomous)."""


class ResponseModel(BaseModel):
    """Base of the response models: every key is always sent, so all are required."""

    model_config = ConfigDict(json_schema_serialization_defaults_required=True)
