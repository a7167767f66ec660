"""Fields, their plans and geometry, and surveys."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from rowpilot.api.schemas.common import GeoPoint, Point, ResponseModel, SurveyLabel
from rowpilot.field.model import TurnDirection
from rowpilot.sensors.fix import FixQuality

# --- fields --------------------------------------------------------------------------------


class FieldListItem(ResponseModel):
    """A stored field."""

    id: int
    name: str
    created_at: float = Field(description="when it was stored (s since the epoch)")
    version: int = Field(description="1 for a field as imported; an edit stores the next one")
    lineage: int = Field(description="the id of the field's first version")


class FieldCreated(ResponseModel):
    """A field just stored (from an upload or a survey)."""

    id: int
    name: str
    passes: int = Field(description="passes of its pass plan")


class FieldChoiceItem(ResponseModel):
    """One field of several in an uploaded file."""

    index: int = Field(description="its number, from 1: the form field feature picks it")
    name: str = Field(description="its name in the file, empty when it has none")
    area_ha: float
    inner_rings: int = Field(description="inner rings (no-go zones) it has")
    outline: list[list[float]] = Field(description="its boundary, [longitude, latitude] pairs")


class FieldChoices(ResponseModel):
    """A 422 answer to an upload of several fields with none picked."""

    detail: str
    choices: list[FieldChoiceItem]


class FieldImportError(BaseModel):
    """A 422 answer to an upload: what is wrong, and for a file of several fields with none
    picked, the fields to pick from (``choices``, absent otherwise)."""

    detail: str = Field(description="the file and the line or feature, and what is wrong")
    choices: list[FieldChoiceItem] | None = Field(
        default=None, description="a file of several fields: each, to pick with feature=N"
    )


class FieldVersionCreated(FieldCreated):
    """An edited field, stored as the next version of its lineage."""

    version: int
    lineage: int = Field(description="the id of the field's first version")


class FieldEditStart(ResponseModel):
    """What the console's field editor starts from."""

    outline: list[Point] = Field(
        description="the whole boundary (main field and headlands), field frame, no closing "
        "vertex: the one a derived field came from"
    )
    headland_width_m: float | None = Field(description="null: the headlands were surveyed")
    row_bearing_deg: float = Field(description="the rows' bearing, clockwise from north")
    guidance: bool = Field(description="the rows follow the file's guidance line")
    no_go: list[list[Point]] = Field(description="no-go zones, field frame, no closing vertex")


class GeoJsonFeature(ResponseModel):
    """A GeoJSON feature (RFC 7946; positions ``[lon, lat]``)."""

    type: Literal["Feature"]
    geometry: dict[str, Any] | None
    properties: dict[str, Any]


class GeoJsonFeatureCollection(ResponseModel):
    """A GeoJSON FeatureCollection (RFC 7946; positions ``[lon, lat]``)."""

    type: Literal["FeatureCollection"]
    features: list[GeoJsonFeature]


class FieldGeoJson(GeoJsonFeatureCollection):
    """A field definition as GeoJSON: features with ``properties.role`` field, headland or
    row; the field feature carries the settings."""

    name: str


class HeadlandLayoutInfo(ResponseModel):
    """Where the headlands come from: surveyed, or derived from the boundary alone."""

    layout: Literal["surveyed", "end headlands", "headland ring"] = Field(
        description="surveyed; end headlands (the two end edges moved in by the headland width, "
        "the sides by the outer pass clearance); headland ring (every edge moved in)"
    )
    headland_width_m: float | None = Field(
        default=None, description="the headland width asked for (derived only)"
    )
    row_bearing_deg: float | None = Field(
        default=None, description="the rows' bearing, clockwise from north (derived only)"
    )
    direction_from: Literal["guidance line", "row bearing", "longest edge"] | None = Field(
        default=None, description="what gave the rows' direction (derived only)"
    )


class FieldSummary(ResponseModel):
    """Areas, row bearing, widths and pass counts of a field and its pass plan."""

    name: str
    origin: GeoPoint = Field(description="the field frame's origin (its minimum corner)")
    main_area_m2: float
    headland_areas_m2: list[float]
    row_bearing_deg: float = Field(description="bearing of the first row A→B, clockwise from N")
    rows: int = Field(description="surveyed rows")
    row_spacing_m: float
    working_width_m: float = Field(description="distance between passes")
    speed_mps: float = Field(description="the field's speed setpoint")
    first_turn: TurnDirection = Field(description="turn at the first headland reached")
    first_headland: int = Field(description="the first headland reached (1 or 2)")
    first_turn_leads_into_field: bool = Field(
        description="false: the first turn leads out of the field (the robot will stop there)"
    )
    headland_turns: dict[str, TurnDirection] = Field(
        description="turning direction per headland ('1', '2')"
    )
    headlands: HeadlandLayoutInfo
    boundary_margin_m: float = Field(
        description="how far the robot may reach beyond the field and headlands (0: not at all)"
    )
    cells: int = Field(description="parts of the main field worked one after another")
    transits: int = Field(description="drives through the headland from one cell to the next")
    no_go_zones: int = Field(description="no-go zones (ponds, poles): outside the field")
    passes: int
    total_pass_length_m: float
    uncovered_behind_first_row_m: float
    uncovered_beyond_last_pass_m: float


class PlannedPass(ResponseModel):
    """One pass over the main field, straight or curved, in driving order."""

    index: int = Field(description="driving order, 0 for the first row A→B")
    start: Point = Field(description="where it enters the main field")
    end: Point = Field(description="where it leaves the main field")
    path: list[Point] = Field(
        description="the waypoints from start to end: [start, end] for a straight pass, the "
        "curve for a curved one"
    )
    offset_m: float = Field(description="distance from the first row, across the rows")
    length_m: float = Field(description="length along the path")
    heading_rad: float = Field(
        description="driving direction at the start (a curve's start tangent), "
        "counter-clockwise from east"
    )
    end_headland: int = Field(
        description="the headland it ends in (1 or 2; 3 and on: around a no-go zone)"
    )
    turn: TurnDirection | None = Field(description="turn at its end; null for the last pass")
    cell: int = Field(description="the part of the main field it works (0 for a field in one)")
    transit: list[Point] = Field(
        description="the path through the headland from its end to the next pass, in another "
        "cell (empty: a headland turn leads there)"
    )


class FieldFrameGeometry(ResponseModel):
    """The field in its frame, and the frame itself.

    WGS 84 to the field frame: ``+proj=tmerc +lat_0=<lat0_deg> +lon_0=<lon0_deg> +k=1 +x_0=0
    +y_0=0 +ellps=WGS84``, then subtract ``x0_m``/``y0_m``.
    """

    origin: GeoPoint = Field(description="WGS 84 position of the frame's origin (0, 0)")
    lat0_deg: float = Field(description="latitude of the projection centre")
    lon0_deg: float = Field(description="central meridian")
    x0_m: float = Field(description="projected easting of the origin (subtract from x)")
    y0_m: float = Field(description="projected northing of the origin (subtract from y)")
    main: list[Point] = Field(description="main field polygon (no closing vertex)")
    headlands: list[list[Point]] = Field(description="headland polygons (no closing vertex)")
    rows: list[tuple[Point, Point]] = Field(description="surveyed rows, [start, end]")
    row_paths: list[list[Point]] = Field(
        description="the rows' vertices, start to end (more than two for a curved row)"
    )
    no_go: list[list[Point]] = Field(description="no-go zones (no closing vertex)")


class FieldDetail(ResponseModel):
    """A field's geometry (WGS 84 GeoJSON and field frame) and pass plan."""

    id: int
    name: str
    version: int = Field(description="1 for a field as imported; an edit stores the next one")
    lineage: int = Field(description="the id of the field's first version")
    edit: FieldEditStart
    summary: FieldSummary
    pass_plan: list[PlannedPass]
    geojson: FieldGeoJson
    frame: FieldFrameGeometry


# --- surveys -------------------------------------------------------------------------------


class SurveyPointView(ResponseModel):
    """A captured survey point."""

    lat: float = Field(description="WGS 84 (deg), the average of the samples")
    lon: float = Field(description="WGS 84 (deg), the average of the samples")
    fix: FixQuality = Field(description="the worst fix among the samples")
    samples: int = Field(description="GNSS readings averaged")
    time: str = Field(description="capture time, ISO 8601 UTC")
    std_m: float = Field(description="horizontal standard deviation of the samples")


class SurveyView(ResponseModel):
    """A survey: its points and what is still missing."""

    name: str
    created: str = Field(description="creation time, ISO 8601 UTC")
    points: dict[str, SurveyPointView] = Field(description="captured points by label")
    missing: list[SurveyLabel] = Field(description="labels not yet captured, in survey order")
    next: SurveyLabel | None = Field(description="the next point to capture; null when complete")
    next_meaning: str | None = Field(description="where the next point is, in words")
    labels: dict[str, str] = Field(description="every label and where its point is")


class SurveyListItem(ResponseModel):
    """A stored survey in the list."""

    name: str
    broken: str | None = Field(
        description="why the survey's file cannot be read (it can only be deleted); null when "
        "it can"
    )
