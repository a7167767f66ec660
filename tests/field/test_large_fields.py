"""Large boundaries: vertices on straight lines are dropped when a field is built (every control
tick tests the robot against its rings), and a ring that keeps too many is refused by name."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from rowpilot.field import FieldError, build_field
from rowpilot.field.io import read_definition
from rowpilot.field.model import polygon_xy
from rowpilot.field.synthetic import densified
from rowpilot.field.validate import MAX_VERTICES
from rowpilot.geometry import GeoPoint

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"


def test_a_boundary_densified_along_its_edges_builds_as_the_plain_one():
    plain = read_definition(EXAMPLE)
    dense = densified(plain, 20_000)  # 80 000 vertices, as a GIS export of 4.5 MB has
    assert len(dense.boundary.points) == 80_000
    a, b = build_field(plain), build_field(dense)
    assert len(polygon_xy(b.main)) == len(polygon_xy(a.main)) == 4
    assert b.main.symmetric_difference(a.main).area < 1e-3


def test_a_ring_with_too_many_real_vertices_is_refused_by_name():
    plain = read_definition(EXAMPLE)
    pts = list(plain.boundary.points)
    a, b = pts[0], pts[1]
    n = MAX_VERTICES + 500
    # One edge traced as a saw with 10 cm teeth: every vertex is a real corner.
    dlat, dlon = b.lat - a.lat, b.lon - a.lon
    norm = (dlat**2 + dlon**2) ** 0.5
    up_lat, up_lon = -dlon / norm * 1e-6, dlat / norm * 1e-6  # across the edge, ~0.1 m
    saw = [
        GeoPoint(
            a.lat + dlat * k / n + (up_lat if k % 2 else 0.0),
            a.lon + dlon * k / n + (up_lon if k % 2 else 0.0),
        )
        for k in range(n)
    ]
    ring = (*saw, *pts[1:])
    with pytest.raises(FieldError) as err:
        build_field(replace(plain, boundary=replace(plain.boundary, points=ring)))
    text = str(err.value)
    assert ": main field has " in text and text.endswith(
        " vertices (besides those on straight lines): at most 5000 are supported; simplify it "
        "in your GIS (to 5 cm, say)"
    )
    kept = int(text.split(": main field has ")[1].split()[0])
    assert MAX_VERTICES < kept <= n + 3
