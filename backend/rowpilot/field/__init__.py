"""The field model (paper §3.1, Fig. 2): boundaries, headlands, surveyed rows, and their files."""

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import (
    Field,
    FieldDefinition,
    FieldSettings,
    LocalRow,
    Ring,
    Row,
    TurnDirection,
)
from rowpilot.field.validate import build_field

__all__ = [
    "Field",
    "FieldDefinition",
    "FieldError",
    "FieldSettings",
    "LocalRow",
    "Ring",
    "Row",
    "TurnDirection",
    "Where",
    "build_field",
]
