"""GeoJSON field files: a FeatureCollection of Polygons with ``properties.role`` ``field`` or
``headland`` and LineStrings with role ``row``. Settings ride on the ``field`` feature's
properties (``name``, ``row_spacing_m``, ``working_width_m``, ``speed_mps``, ``first_turn``).
"""

from __future__ import annotations

import json
import math
from typing import Any

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import SETTING_KEYS, FieldDefinition, FieldSettings, Ring, Row
from rowpilot.field.validate import check_lat_lon, check_settings
from rowpilot.geometry import GeoPoint

ROLES = ("field", "headland", "row")


def _position(value: Any, where: Where) -> GeoPoint:
    if not isinstance(value, list) or len(value) < 2:
        raise FieldError(where, f"position {value!r} is not [lon, lat]")
    lon, lat = value[0], value[1]
    for name, v in (("longitude", lon), ("latitude", lat)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise FieldError(where, f"{name} {v!r} is not a number")
    check_lat_lon(float(lat), float(lon), where)
    return GeoPoint(float(lat), float(lon))


def _settings(props: dict[str, Any], where: Where) -> FieldSettings:
    values: dict[str, Any] = {}
    for key in SETTING_KEYS:
        if key in props and props[key] is not None:
            v = props[key]
            if key != "first_turn":
                if isinstance(v, bool) or not isinstance(v, int | float):
                    raise FieldError(where, f"{key} must be a number, not {v!r}")
                v = float(v)
            values[key] = v
    settings = FieldSettings(**values)
    check_settings(settings, where)
    return settings


def parse_geojson(text: str, display: str) -> FieldDefinition:
    """Parse a GeoJSON field file (syntax checked; geometry is checked by build_field)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FieldError(Where(display, exc.lineno), f"invalid JSON: {exc.msg}") from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise FieldError(Where(display), "not a GeoJSON FeatureCollection")
    features = doc.get("features")
    if not isinstance(features, list):
        raise FieldError(Where(display), "FeatureCollection has no 'features' list")
    boundary: Ring | None = None
    settings = FieldSettings()
    name: str | None = None
    headlands: list[Ring] = []
    rows: list[Row] = []
    for i, feat in enumerate(features, start=1):
        props = (feat.get("properties") or {}) if isinstance(feat, dict) else {}
        role = props.get("role") if isinstance(props, dict) else None
        where = Where(display, feature=f"feature {i}" + (f" (role {role})" if role else ""))
        if not isinstance(feat, dict) or feat.get("type") != "Feature":
            raise FieldError(where, "is not a GeoJSON Feature")
        if role not in ROLES:
            raise FieldError(
                where, f"properties.role must be one of {', '.join(ROLES)}, not {role!r}"
            )
        geom = feat.get("geometry")
        gtype = geom.get("type") if isinstance(geom, dict) else None
        coords = geom.get("coordinates") if isinstance(geom, dict) else None
        if role in ("field", "headland"):
            if gtype != "Polygon":
                raise FieldError(where, f"role {role} needs a Polygon geometry, not {gtype}")
            if not isinstance(coords, list) or not coords:
                raise FieldError(where, "Polygon has no rings")
            if len(coords) > 1:
                raise FieldError(where, "Polygon holes are not supported")
            if not isinstance(coords[0], list):
                raise FieldError(where, "Polygon ring is not a list of positions")
            points = [_position(c, where) for c in coords[0]]
            if len(points) > 1 and points[0] == points[-1]:
                points.pop()  # GeoJSON closes its rings; a Ring's closing vertex is implicit
            ring = Ring(tuple(points), where)
            if role == "field":
                if boundary is not None:
                    raise FieldError(where, "a second feature with role field")
                boundary = ring
                settings = _settings(props, where)
                if isinstance(props.get("name"), str):
                    name = props["name"]
            else:
                headlands.append(ring)
        else:
            if gtype != "LineString":
                raise FieldError(where, f"role row needs a LineString geometry, not {gtype}")
            if not isinstance(coords, list) or len(coords) != 2:
                n = len(coords) if isinstance(coords, list) else 0
                raise FieldError(where, f"a row is its begin and end position, found {n} positions")
            rows.append(Row(_position(coords[0], where), _position(coords[1], where), where))
    if boundary is None:
        raise FieldError(Where(display), "no feature with role field (the main field area)")
    fname = name or (doc.get("name") if isinstance(doc.get("name"), str) else None)
    return FieldDefinition(fname or "field", boundary, tuple(headlands), tuple(rows), settings)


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
                    "coordinates": [
                        [round(row.start.lon, 10), round(row.start.lat, 10)],
                        [round(row.end.lon, 10), round(row.end.lat, 10)],
                    ],
                },
            }
        )
    doc = {"type": "FeatureCollection", "name": defn.name, "features": features}
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"
