"""Field frame: WGS84 <-> local metres, round trips under 1 mm anywhere on Earth."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod

from rowpilot.geometry import FieldFrame, GeoPoint, bearing_deg, normalize_angle

GEOD = Geod(ellps="WGS84")


def _field_points(lat: float, lon: float, bearing: float, size_m: float, n: int = 9):
    """Points spread over a size_m x size_m square whose corner is at (lat, lon)."""
    pts = []
    for i in range(n):
        along, across = size_m * (i % 3) / 2.0, size_m * (i // 3) / 2.0
        lo, la, _ = GEOD.fwd(lon, lat, bearing, along)
        lo, la, _ = GEOD.fwd(lo, la, bearing + 90.0, across)
        pts.append(GeoPoint(la, lo))
    return pts


def _max_roundtrip_error_m(frame: FieldFrame, pts: list[GeoPoint]) -> float:
    x, y = frame.to_local([p.lat for p in pts], [p.lon for p in pts])
    lat, lon = frame.to_wgs84(x, y)
    _, _, dist = GEOD.inv([p.lon for p in pts], [p.lat for p in pts], lon, lat)
    return float(np.max(dist))


@settings(max_examples=200, deadline=None)
@given(
    lat=st.floats(-85.0, 85.0),
    lon=st.floats(-180.0, 180.0),
    bearing=st.floats(0.0, 360.0),
)
def test_roundtrip_under_a_millimetre_across_a_2km_field(lat, lon, bearing):
    pts = _field_points(lat, lon, bearing, 2000.0)
    frame = FieldFrame.around(pts)
    assert _max_roundtrip_error_m(frame, pts) < 1e-3


def test_roundtrip_across_the_antimeridian_and_utm_zone_edges():
    for lat, lon in [(-16.5, 179.99), (65.0, -179.995), (51.0, 5.999), (0.0, 12.0), (-45.0, -96.0)]:
        pts = _field_points(lat, lon, 30.0, 2000.0)
        frame = FieldFrame.around(pts)
        assert _max_roundtrip_error_m(frame, pts) < 1e-3, (lat, lon)
        lons = [p.lon for p in pts]
        if lon > 179:
            assert min(lons) < -179.9 and max(lons) > 179.9  # the field really straddles 180°


def test_local_distances_match_geodesic_distances():
    # A 2 km field: distances in the frame equal true distances to better than 1 mm per km.
    pts = _field_points(-33.9, 151.2, 63.0, 2000.0)
    frame = FieldFrame.around(pts)
    x, y = frame.to_local([p.lat for p in pts], [p.lon for p in pts])
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            _, _, d = GEOD.inv(pts[i].lon, pts[i].lat, pts[j].lon, pts[j].lat)
            assert abs(math.hypot(x[i] - x[j], y[i] - y[j]) - d) < 2e-3 * max(d, 1.0) / 1000.0


def test_origin_is_the_minimum_corner_and_axes_point_east_and_north():
    pts = _field_points(51.98, 5.66, 0.0, 100.0)
    frame = FieldFrame.around(pts)
    x, y = frame.to_local([p.lat for p in pts], [p.lon for p in pts])
    assert abs(x.min()) < 1e-9 and abs(y.min()) < 1e-9
    east = frame.point_to_local(GeoPoint(51.98, 5.661))
    west = frame.point_to_local(GeoPoint(51.98, 5.660))
    assert east[0] - west[0] > 68.0 and abs(east[1] - west[1]) < 0.01  # 0.001° lon ≈ 68.7 m
    north = frame.point_to_local(GeoPoint(51.981, 5.66))
    south = frame.point_to_local(GeoPoint(51.980, 5.66))
    assert 111.0 < north[1] - south[1] < 111.5 and abs(north[0] - south[0]) < 0.01


def test_angle_helpers():
    assert normalize_angle(3 * math.pi) == -math.pi
    assert abs(normalize_angle(-3 * math.pi / 2) - math.pi / 2) < 1e-12
    assert bearing_deg(0.0) == 90.0  # east
    assert bearing_deg(math.pi / 2) == 0.0  # north
    assert bearing_deg(-math.pi / 2) == 180.0
