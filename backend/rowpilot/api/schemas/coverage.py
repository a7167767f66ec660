"""What a run worked (``GET /api/runs/{id}/coverage``) and what a field's runs worked together
(``GET /api/fields/{id}/coverage``): ``runs.coverage``'s figures and polygons."""

from __future__ import annotations

from pydantic import Field

from rowpilot.api.schemas.common import ResponseModel
from rowpilot.api.schemas.fields import GeoJsonFeatureCollection


class PassCoverage(ResponseModel):
    """One planned pass's strip: how much of it was worked."""

    index: int = Field(description="the pass, in driving order (0-based)")
    fraction: float = Field(description="worked part of the pass's strip, 0–1")
    target_area_m2: float
    worked_area_m2: float


class CoverageFigures(ResponseModel):
    """The figures of a coverage from one pose source."""

    target_area_m2: float = Field(description="the planned passes' strips in the main field")
    worked_area_m2: float = Field(description="what the hoe worked of them")
    fraction: float = Field(description="worked / target, 0–1")
    overlap_m2: float = Field(description="area the hoe worked more than once")
    passes: list[PassCoverage]
    gaps: GeoJsonFeatureCollection = Field(
        description="unworked strips wider than 5 cm of the target the run went past (not "
        "those of passes it has not reached yet; properties: area_m2, width_m)"
    )


class Coverage(CoverageFigures):
    """A run's worked area, from the measured poses it stored (the fixes fused with the wheels'
    odometry, what a real robot knows),
    and from the simulator's true poses under ``true`` (null for a real robot)."""

    run_id: int
    swept_area_m2: float = Field(description="all that the hoe swept, in the target or not")
    worked: GeoJsonFeatureCollection = Field(description="the worked area (a MultiPolygon)")
    true: CoverageFigures | None = Field(
        default=None, description="the same from the simulator's true poses; null on hardware"
    )


class FieldCoverage(CoverageFigures):
    """What the runs of a field worked together, from their measured poses: the union of
    their swaths against all the field's planned passes; a strip is missed where a run went past
    it and none worked it."""

    field_id: int
    run_ids: list[int] = Field(description="the runs counted, oldest first")
    swept_area_m2: float = Field(description="all that the hoes swept, in the target or not")
    worked: GeoJsonFeatureCollection = Field(description="the worked area (a MultiPolygon)")
