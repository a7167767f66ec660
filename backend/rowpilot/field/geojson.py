"""GeoJSON field files: a FeatureCollection, a single Feature or a bare geometry.

Polygons with ``properties.role`` ``field``, ``headland`` or ``obstacle`` (a no-go zone) and
LineStrings with role ``row``, as rowpilot writes them; settings ride on the ``field`` feature's
properties (``name``, ``row_spacing_m``, ``working_width_m``, ``speed_mps``, ``first_turn``).
Features without a role, as GIS and public parcel registers write them: a Polygon is a field
boundary (named by ``properties.name``), a LineString a guidance line (a row A→B; of more than
two positions an AB curve, a curved row); Points and features without geometry are ignored.
Several boundaries make a farm register, from which one is picked (``FieldFile.pick``). The
holes of the picked boundary (a pond) and of the headlands are no-go zones, and so is every
Polygon (or MultiPolygon part) with role ``obstacle``; holes of a derived field's ``boundary``
feature are too when the file has no obstacle features (which rowpilot writes them as).
"""

from __future__ import annotations

import json
import math
from typing import Any, cast, get_args

from rowpilot.field.choice import Boundary, FieldFile, Supplies, zone_with_holes_refused
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import (
    SETTING_KEYS,
    TEXT_SETTING_KEYS,
    Derivation,
    DirectionSource,
    FieldDefinition,
    FieldSettings,
    HeadlandLayout,
    Ring,
    Row,
)
from rowpilot.field.validate import check_lat_lon, check_settings
from rowpilot.geometry import GeoPoint

ROLES = ("field", "headland", "row", "boundary", "guidance", "obstacle")
#: The properties a derived field's ``boundary`` feature carries (``field/derive.py``).
_DERIVATION_KEYS = ("headland_width_m", "row_bearing_deg", "direction_from", "layout")
GEOMETRIES = (
    "Point",
    "MultiPoint",
    "LineString",
    "MultiLineString",
    "Polygon",
    "MultiPolygon",
    "GeometryCollection",
)
#: Geometries a feature without a role may have that say nothing about the field (markers).
_IGNORED = ("Point", "MultiPoint")
SUPPLIES = Supplies(
    boundary='a Polygon with properties.role "field", or without a role',
    headland='Polygons with properties.role "headland"',
    row='a LineString (an AB line or curve), with properties.role "row" or without a role',
)


def _show(value: Any) -> str:
    """A JSON value as the file spells it (``null``, ``true``), strings quoted as before."""
    if isinstance(value, str):
        return repr(value)
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= 40 else text[:40] + "…"


def _position(value: Any, where: Where) -> GeoPoint:
    if not isinstance(value, list) or len(value) < 2:
        raise FieldError(where, f"position {_show(value)} is not [lon, lat]")
    lon, lat = value[0], value[1]
    for name, v in (("longitude", lon), ("latitude", lat)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise FieldError(where, f"{name} {_show(v)} is not a number")
    check_lat_lon(float(lat), float(lon), where)
    return GeoPoint(float(lat), float(lon))


def _settings(props: dict[str, Any], where: Where) -> FieldSettings:
    values: dict[str, Any] = {}
    for key in SETTING_KEYS:
        if key in props and props[key] is not None:
            v = props[key]
            if key == "first_turn" and not isinstance(v, str):
                raise FieldError(where, f"first_turn must be 'left' or 'right', not {_show(v)}")
            if key in TEXT_SETTING_KEYS:
                if not isinstance(v, str):
                    raise FieldError(where, f"{key} must be a word, not {_show(v)}")
            else:
                if isinstance(v, bool) or not isinstance(v, int | float):
                    raise FieldError(where, f"{key} must be a number, not {_show(v)}")
                v = float(v)
            values[key] = v
    settings = FieldSettings(**values)
    check_settings(settings, where)
    return settings


def _features(doc: Any, display: str) -> list[Any]:
    """The features of a FeatureCollection, a Feature or a bare geometry."""
    kind = doc.get("type") if isinstance(doc, dict) else None
    if kind == "FeatureCollection":
        features = doc.get("features")
        if not isinstance(features, list):
            raise FieldError(Where(display), "FeatureCollection has no 'features' list")
        return features
    if kind == "Feature":
        return [doc]
    if kind in GEOMETRIES:
        return [{"type": "Feature", "properties": {}, "geometry": doc}]
    shown = f"type {_show(kind)}" if isinstance(doc, dict) and "type" in doc else "no type"
    raise FieldError(
        Where(display), f"not GeoJSON: {shown} (a FeatureCollection, a Feature or a geometry)"
    )


def _name(props: dict[str, Any]) -> str:
    """``properties.name`` (any capitalisation, as GIS attribute tables have it), or ``""``."""
    for key, value in props.items():
        if key.lower() == "name" and isinstance(value, str | int) and not isinstance(value, bool):
            return str(value)  # as written: build_field checks the name
    return ""


def _polygon(coords: Any, where: Where) -> tuple[Ring, tuple[Ring, ...]]:
    """A Polygon's outer ring and its inner rings (holes), each named ``inner ring k``."""
    if not isinstance(coords, list) or not coords:
        raise FieldError(where, "Polygon has no rings")
    rings = []
    for j, ring_coords in enumerate(coords):
        at = where if j == 0 else Where(where.file, feature=f"{where.feature}, inner ring {j}")
        if not isinstance(ring_coords, list):
            raise FieldError(at, "Polygon ring is not a list of positions")
        points = [_position(c, at) for c in ring_coords]
        if len(points) > 1 and points[0] == points[-1]:
            points.pop()  # GeoJSON closes its rings; a Ring's closing vertex is implicit
        rings.append(Ring(tuple(points), at))
    return rings[0], tuple(rings[1:])


def _obstacles(gtype: Any, coords: Any, where: Where) -> list[Ring]:
    """The no-go zones of a feature with role obstacle: a Polygon, or each part of a
    MultiPolygon (as QGIS exports every polygon layer)."""
    if gtype == "Polygon":
        parts = [(coords, where)]
    elif gtype == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise FieldError(where, "MultiPolygon has no polygons")
        parts = [
            (
                part,
                where
                if len(coords) == 1
                else Where(where.file, feature=f"{where.feature}, part {k}"),
            )
            for k, part in enumerate(coords, start=1)
        ]
    else:
        raise FieldError(
            where, f"role obstacle needs a Polygon or MultiPolygon geometry, not {_kind(gtype)}"
        )
    zones = []
    for part, at in parts:
        ring, holes = _polygon(part, at)
        if holes:
            raise FieldError(at, zone_with_holes_refused(len(holes)))
        zones.append(ring)
    return zones


def _kind(gtype: Any) -> str:
    return gtype if isinstance(gtype, str) else _show(gtype)


def _line(coords: Any, where: Where, *, guidance: bool) -> Row:
    """A row A→B; of more than two positions a curve through them (an AB curve)."""
    n = len(coords) if isinstance(coords, list) else 0
    if n < 2:
        what = "a guidance line" if guidance else "a row"
        raise FieldError(
            where,
            f"{what} is its begin and end position (and, for a curve, the positions between), "
            f"found {n} position{'' if n == 1 else 's'}",
        )
    points = [_position(c, where) for c in coords]
    return Row(points[0], points[-1], where, tuple(points[1:-1]))


def read_geojson(text: str, display: str) -> FieldFile:
    """Read a GeoJSON file's boundaries, headlands and rows (syntax checked only).

    Raises:
        FieldError: invalid JSON (naming the line) or a feature that is not a field's piece
            (naming the feature).
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FieldError(Where(display, exc.lineno), f"invalid JSON: {exc.msg}") from None
    boundaries: list[Boundary] = []
    headlands: list[Ring] = []
    rows: list[Row] = []
    obstacles: list[Ring] = []
    headland_holes: list[Ring] = []
    outline_holes: tuple[Ring, ...] = ()
    tagged_field = False
    outline: tuple[Ring, dict[str, Any], Where] | None = None
    guidance: Row | None = None
    for i, feat in enumerate(_features(doc, display), start=1):
        props = (feat.get("properties") or {}) if isinstance(feat, dict) else {}
        if not isinstance(props, dict):
            props = {}
        role = props.get("role")
        if role == "":
            role = None
        name = _name(props)
        label = f"role {role}" if isinstance(role, str) else " ".join(name.split())
        where = Where(display, feature=f"feature {i}" + (f" ({label})" if label else ""))
        if not isinstance(feat, dict) or feat.get("type") != "Feature":
            raise FieldError(where, "is not a GeoJSON Feature")
        if role is not None and role not in ROLES:
            raise FieldError(
                where, f"properties.role must be one of {', '.join(ROLES)}, not {_show(role)}"
            )
        geom = feat.get("geometry")
        gtype = geom.get("type") if isinstance(geom, dict) else None
        coords = geom.get("coordinates") if isinstance(geom, dict) else None
        if gtype is None:
            if role is None:
                continue  # a feature without geometry (GIS attribute rows) holds no field piece
            raise FieldError(where, f"role {role} needs a geometry, the feature has none")
        if role is None:
            if gtype == "MultiPolygon" and isinstance(coords, list) and len(coords) == 1:
                gtype, coords = "Polygon", coords[0]
            if gtype == "Polygon":
                ring, holes = _polygon(coords, where)
                boundaries.append(Boundary(name, ring, _settings(props, where), holes))
            elif gtype == "LineString":
                rows.append(_line(coords, where, guidance=True))
            elif gtype not in _IGNORED:
                raise FieldError(
                    where,
                    f"a {_kind(gtype)} geometry is not supported "
                    "(a field is Polygons and LineStrings)",
                )
        elif role == "boundary":  # the outline a derived field came from, as rowpilot writes it
            if gtype != "Polygon":
                raise FieldError(
                    where, f"role boundary needs a Polygon geometry, not {_kind(gtype)}"
                )
            ring, outline_holes_here = _polygon(coords, where)
            if outline is not None:
                raise FieldError(where, "a second feature with role boundary")
            outline, outline_holes = (ring, props, where), outline_holes_here
        elif role == "obstacle":
            obstacles.extend(_obstacles(gtype, coords, where))
        elif role == "guidance":
            if gtype != "LineString":
                raise FieldError(
                    where, f"role guidance needs a LineString geometry, not {_kind(gtype)}"
                )
            guidance = _line(coords, where, guidance=True)
        elif role in ("field", "headland"):
            if gtype != "Polygon":
                raise FieldError(where, f"role {role} needs a Polygon geometry, not {_kind(gtype)}")
            ring, holes = _polygon(coords, where)
            if role == "field":
                if tagged_field:
                    raise FieldError(where, "a second feature with role field")
                tagged_field = True
                boundaries.append(Boundary(name, ring, _settings(props, where), holes))
            else:
                headlands.append(ring)
                headland_holes.extend(holes)
        else:
            if gtype != "LineString":
                raise FieldError(where, f"role row needs a LineString geometry, not {_kind(gtype)}")
            rows.append(_line(coords, where, guidance=False))
    doc_name = doc.get("name") if isinstance(doc, dict) else None
    return FieldFile(
        display,
        doc_name.strip() if isinstance(doc_name, str) else "",
        tuple(boundaries),
        tuple(headlands),
        tuple(rows),
        SUPPLIES,
        derived=None if outline is None else _derivation(*outline, guidance),
        # The boundary feature's holes say again what the obstacle features say, when written.
        obstacles=(*headland_holes, *(obstacles or outline_holes)),
    )


def _derivation(
    ring: Ring, props: dict[str, Any], where: Where, guidance: Row | None
) -> Derivation:
    """The record of a derivation, from a ``boundary`` feature's properties."""
    numbers: list[float] = []
    for key in ("headland_width_m", "row_bearing_deg"):
        value = props.get(key)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise FieldError(where, f"properties.{key} must be a number, not {_show(value)}")
        numbers.append(float(value))
    source, layout = props.get("direction_from"), props.get("layout")
    if source not in get_args(DirectionSource):
        raise FieldError(
            where,
            "properties.direction_from must be one of "
            f"{', '.join(get_args(DirectionSource))}, not {_show(source)}",
        )
    if layout not in get_args(HeadlandLayout):
        raise FieldError(
            where,
            f"properties.layout must be one of {', '.join(get_args(HeadlandLayout))}, "
            f"not {_show(layout)}",
        )
    return Derivation(
        ring,
        numbers[0],
        numbers[1],
        cast(DirectionSource, source),
        cast(HeadlandLayout, layout),
        guidance,
    )


def parse_geojson(text: str, display: str, feature: int | str | None = None) -> FieldDefinition:
    """Parse a GeoJSON field file (syntax checked; geometry is checked by build_field).

    Args:
        text: the document.
        display: the file name used in error messages.
        feature: which boundary, when the file holds several (``FieldFile.pick``).

    Raises:
        FieldError: naming the file and the line or feature at fault, or everything missing.
    """
    return read_geojson(text, display).definition(feature)


def _ring_coords(ring: Ring) -> list[list[float]]:
    pts = [[round(p.lon, 10), round(p.lat, 10)] for p in ring.points]
    return [*pts, pts[0]]


def to_geojson(defn: FieldDefinition) -> str:
    """Serialise a field definition as a GeoJSON FeatureCollection."""
    s = defn.settings
    field_props: dict[str, Any] = {"role": "field", "name": defn.name}
    for key in SETTING_KEYS:
        if getattr(s, key) is not None:
            field_props[key] = getattr(s, key)
    features = [
        {
            "type": "Feature",
            "properties": field_props,
            "geometry": {"type": "Polygon", "coordinates": [_ring_coords(defn.boundary)]},
        }
    ]
    for k, ring in enumerate(defn.headlands, start=1):
        features.append(
            {
                "type": "Feature",
                "properties": {"role": "headland", "name": f"headland {k}"},
                "geometry": {"type": "Polygon", "coordinates": [_ring_coords(ring)]},
            }
        )
    for k, row in enumerate(defn.rows, start=1):
        features.append(
            {
                "type": "Feature",
                "properties": {"role": "row", "name": f"row {k}"},
                "geometry": {
                    "type": "LineString",
                    "coordinates": [[round(p.lon, 10), round(p.lat, 10)] for p in row.points],
                },
            }
        )
    for k, ring in enumerate(defn.no_go, start=1):
        features.append(
            {
                "type": "Feature",
                "properties": {"role": "obstacle", "name": f"no-go zone {k}"},
                "geometry": {"type": "Polygon", "coordinates": [_ring_coords(ring)]},
            }
        )
    d = defn.derived
    if d is not None:
        features.append(
            {
                "type": "Feature",
                "properties": {
                    "role": "boundary",
                    "name": "field boundary",
                    "headland_width_m": d.headland_width_m,
                    "row_bearing_deg": d.row_bearing_deg,
                    "direction_from": d.direction_from,
                    "layout": d.layout,
                },
                "geometry": {"type": "Polygon", "coordinates": [_ring_coords(d.outline)]},
            }
        )
        if d.guidance is not None:
            features.append(
                {
                    "type": "Feature",
                    "properties": {"role": "guidance", "name": "guidance line"},
                    "geometry": {
                        "type": "LineString",
                        "coordinates": [
                            [round(p.lon, 10), round(p.lat, 10)] for p in d.guidance.points
                        ],
                    },
                }
            )
    doc = {"type": "FeatureCollection", "name": defn.name, "features": features}
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"
