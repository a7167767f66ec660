"""Response models of the REST API: the OpenAPI schema (and the console's generated TypeScript
types) come from these.

Units follow the rest of the code: metres (``_m``), seconds (``t``, ``_s``), radians (``_rad``,
``heading``), degrees (``_deg``; ``lat``/``lon`` WGS 84), m/s (``_mps``). The field frame has x
east, y north, its origin at the field's minimum corner.

A response model drops every key it does not declare, so each model lists every key its route
returns. Except for the telemetry frame, every key is always sent (``null`` where a value is
unknown): :class:`ResponseModel` makes fields with a default required in the schema.

One module per part of the API: ``common`` (shared types), ``health``, ``telemetry``,
``fields`` (with surveys), ``runs`` (with the control answers).
"""

from __future__ import annotations

from rowpilot.api.schemas.common import (
    GeoPoint,
    Mode,
    Point,
    ResponseModel,
    SurveyLabel,
)
from rowpilot.api.schemas.coverage import (
    Coverage,
    CoverageFigures,
    FieldCoverage,
    PassCoverage,
)
from rowpilot.api.schemas.fields import (
    FieldChoiceItem,
    FieldChoices,
    FieldCreated,
    FieldDetail,
    FieldEditStart,
    FieldFrameGeometry,
    FieldGeoJson,
    FieldImportError,
    FieldListItem,
    FieldSummary,
    FieldVersionCreated,
    GeoJsonFeature,
    GeoJsonFeatureCollection,
    HeadlandLayoutInfo,
    PlannedPass,
    SurveyListItem,
    SurveyPointView,
    SurveyView,
)
from rowpilot.api.schemas.health import (
    Health,
)
from rowpilot.api.schemas.runs import (
    ErrorStats,
    EStopPressed,
    EStopResult,
    EStopState,
    Ok,
    PassStats,
    Run,
    RunControlResult,
    RunDetail,
    RunEvent,
    RunSettings,
    RunStarted,
    RunStats,
    Sample,
    TurnStats,
)
from rowpilot.api.schemas.telemetry import (
    BehaviourState,
    Hitch,
    Lamps,
    Perception,
    RowLine,
    StoreHealth,
    TelemetryFrame,
    TelemetryPose,
    TruePose,
    VisionTelemetry,
    WheelTelemetry,
)

__all__ = [
    "BehaviourState",
    "Coverage",
    "CoverageFigures",
    "EStopPressed",
    "EStopResult",
    "EStopState",
    "ErrorStats",
    "FieldChoiceItem",
    "FieldChoices",
    "FieldCoverage",
    "FieldCreated",
    "FieldDetail",
    "FieldEditStart",
    "FieldFrameGeometry",
    "FieldGeoJson",
    "FieldImportError",
    "FieldListItem",
    "FieldSummary",
    "FieldVersionCreated",
    "GeoJsonFeature",
    "GeoJsonFeatureCollection",
    "GeoPoint",
    "HeadlandLayoutInfo",
    "Health",
    "Hitch",
    "Lamps",
    "Mode",
    "Ok",
    "PassCoverage",
    "PassStats",
    "Perception",
    "PlannedPass",
    "Point",
    "ResponseModel",
    "RowLine",
    "Run",
    "RunControlResult",
    "RunDetail",
    "RunEvent",
    "RunSettings",
    "RunStarted",
    "RunStats",
    "Sample",
    "StoreHealth",
    "SurveyLabel",
    "SurveyListItem",
    "SurveyPointView",
    "SurveyView",
    "TelemetryFrame",
    "TelemetryPose",
    "TruePose",
    "TurnStats",
    "VisionTelemetry",
    "WheelTelemetry",
]
