"""RegionEdges (planning/route.py): the signed distance of many points to the edge of where the
robot may be, measured only against the edge segments near them and told inside or out mostly
from their neighbours — the same numbers as every point against every segment."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from rowpilot.planning import route
from rowpilot.vehicle.params import VehicleParams

V = VehicleParams()
# A field grown by a mitred margin with a pond in it (a hole) and a separate plot: many
# segments, two rings' orientations, two polygons.
POND = Polygon([(20 + 4 * math.cos(a), 30 + 4 * math.sin(a)) for a in np.linspace(0, 6.2, 24)])
REGION = shapely.union_all(
    [box(0.0, 0.0, 40.0, 60.0).buffer(0.3, join_style="mitre").difference(POND), box(50, 0, 60, 8)]
)


def _plain(region, x, y):  # type: ignore[no-untyped-def]
    """Every point against every segment, every point tested inside (the formula as the route
    check has always computed it)."""
    x, y = np.ravel(x), np.ravel(y)
    rings = shapely.get_parts(shapely.get_parts(region.boundary))
    seg = np.concatenate(
        [np.column_stack([c[:-1], c[1:]]) for c in map(shapely.get_coordinates, rings)]
    )
    x0, y0 = seg[:, 0], seg[:, 1]
    dx, dy = seg[:, 2] - x0, seg[:, 3] - y0
    length2 = np.where(dx * dx + dy * dy > 0.0, dx * dx + dy * dy, 1.0)
    px, py = x[:, None] - x0, y[:, None] - y0
    t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0)
    d = np.sqrt(((px - t * dx) ** 2 + (py - t * dy) ** 2).min(axis=1))
    return np.where(shapely.contains_xy(region, x, y), d, -d)


def _contours(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The contour along a wandering track over the field and its edges: n poses."""
    start = rng.uniform([-2.0, -2.0, -math.pi], [62.0, 62.0, math.pi])
    steps = rng.normal(0.0, [0.15, 0.15, 0.05], size=(n, 3))
    return route.contour_at_poses(start + np.cumsum(steps, axis=0), V)


def test_the_distances_are_every_segments_least_exactly_and_shapelys_to_float_rounding():
    rng = np.random.default_rng(1)
    edges = route.RegionEdges(REGION)
    for _ in range(20):
        px, py = _contours(rng, 200)
        want = _plain(REGION, px, py)
        assert np.array_equal(edges.signed(px, py), want)
        assert np.array_equal(edges.signed(px.ravel(), py.ravel()), want)
        assert np.array_equal(edges.distance(px, py), np.abs(want))
        geos = shapely.distance(REGION.boundary, shapely.points(px.ravel(), py.ravel()))
        assert np.abs(np.abs(want) - geos).max() < 1e-9


def test_sets_measured_together_give_each_sets_own_numbers():
    rng = np.random.default_rng(2)
    edges = route.RegionEdges(REGION)
    parts = [_contours(rng, int(n)) for n in rng.integers(0, 60, 30)]
    for got, (px, py) in zip(edges.signed_parts(parts), parts, strict=True):
        assert np.array_equal(got, _plain(REGION, px, py) if px.size else np.zeros(0))
    flat = [(px.ravel()[::3], py.ravel()[::3]) for px, py in parts]
    for got, (x, y) in zip(edges.distance_parts(flat), flat, strict=True):
        assert np.array_equal(got, np.abs(_plain(REGION, x, y)) if x.size else np.zeros(0))


def test_points_on_and_hugging_the_edge_are_told_inside_or_out_as_shapely_tells_them():
    # A track along the pond's edge and the plot's, crossing them back and forth: the side of
    # each point comes from the point before it only when that one lies farther from the edge
    # than the two lie apart.
    edges = route.RegionEdges(REGION)
    t = np.linspace(0.0, 2 * math.pi, 400)
    r = 4.0 + 0.02 * np.sin(25 * t)
    x = np.column_stack([20 + r * np.cos(t), 50 + 0.01 * np.sin(40 * t) + 10 * t / math.pi])
    y = np.column_stack([30 + r * np.sin(t), 8.0 + 0.005 * np.cos(30 * t)])
    assert np.array_equal(edges.signed(x, y), _plain(REGION, x, y))
    corners = np.array([[0.0, 40.0, -0.3, 50.0], [0.0, 60.0, 60.3, 8.0]])
    assert np.array_equal(edges.signed(corners[:1], corners[1:]), _plain(REGION, *corners))


def test_one_points_signed_distance_is_the_arrays_to_float_rounding():
    edges = route.RegionEdges(REGION)
    for x, y in [(20.0, 30.0), (5.0, 5.0), (-1.0, 70.0), (55.0, 4.0), (23.0, 30.5)]:
        want = float(_plain(REGION, np.array([x]), np.array([y]))[0])
        assert edges.signed_at(x, y) == pytest.approx(want, abs=1e-12)
