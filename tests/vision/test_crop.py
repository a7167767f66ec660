"""The simulated crop: rows where the survey says, sown as the issue describes, queries that
agree with brute force."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from rowpilot.vision.crop import CROP, WEED, CropField, CropParams

from .conftest import example_crop, example_field


def _along_across(crop: CropField, x, y):
    c, s = math.cos(crop.heading_rad), math.sin(crop.heading_rad)
    dx, dy = np.asarray(x) - crop.origin[0], np.asarray(y) - crop.origin[1]
    return dx * c + dy * s, -dx * s + dy * c


def test_rows_are_parallel_to_the_survey_and_one_lies_on_a_b(crop):
    fld = example_field()
    a, b = fld.rows[0].start, fld.rows[0].end
    heading = math.atan2(b[1] - a[1], b[0] - a[0])
    offsets = [r.offset_m for r in crop.rows]
    assert all(r.heading_rad == pytest.approx(heading, abs=1e-12) for r in crop.rows)
    assert np.allclose(np.diff(offsets), 0.5)
    surveyed = crop.rows[crop.surveyed_row]
    assert surveyed.offset_m == 0.0
    # A lies on the surveyed row's nominal line; the true row is within the wander of it
    assert abs(crop.true_row_lateral(crop.surveyed_row, *a)) <= 0.03 + 1e-9
    # the second surveyed row C–D, 1.5 m away, is three rows over
    c = fld.rows[1].start
    k, lat, _ = crop.nearest_row(*c)
    assert crop.rows[k].offset_m == pytest.approx(-1.5) and abs(lat) < 0.05


def test_rows_cover_the_main_field_and_stop_at_its_boundary(crop):
    fld = example_field()
    verts = np.asarray(fld.main.exterior.coords)
    _, t = _along_across(crop, verts[:, 0], verts[:, 1])
    offsets = [r.offset_m for r in crop.rows]
    assert min(offsets) - t.min() < 0.5 and t.max() - max(offsets) < 0.5
    boundary = fld.main.exterior
    for row in crop.rows:
        for end in (row.start, row.end):
            assert boundary.distance(shapely.Point(end)) < 1e-6
    assert len(crop.rows) == 18  # 9 m of main field across the rows at 0.5 m


def test_wander_is_a_few_centimetres_smooth_and_shared_within_a_drill_pass(crop):
    row = crop.rows[crop.surveyed_row]
    s = np.arange(0.0, row.length_m, 0.05)
    lat = row.lateral(s)
    assert np.abs(lat).max() <= 0.03 + 1e-12
    assert lat.std() > 0.005, "rows should wander, not be straight"
    # smooth: wavelengths of 10–30 m give slopes under 2π·3 cm / 9 m
    assert np.abs(np.diff(lat) / 0.05).max() < 2 * math.pi * 0.03 / 9.0
    # the six rows of one drill pass wander together; the next pass differently
    first = crop.rows[0]
    assert np.allclose(crop.rows[5].wander(s), first.wander(s))
    assert not np.allclose(crop.rows[6].wander(s), first.wander(s))


def test_plants_are_sown_as_specified(crop):
    p = crop.plants
    crops = p.kind == CROP
    assert shapely.contains_xy(example_field().main, p.x, p.y).all()
    # in-row spacing and gaps, on the surveyed row
    k, lat, _ = crop.nearest_rows(p.x[crops], p.y[crops])
    on = k == crop.surveyed_row
    u, _ = _along_across(crop, p.x[crops][on], p.y[crops][on])
    u = np.sort(u)
    row = crop.rows[crop.surveyed_row]
    expected = row.length_m / 0.18
    assert 0.86 * expected < u.size < 0.98 * expected  # 8 % missing
    assert np.median(np.diff(u)) == pytest.approx(0.18, abs=0.03)
    # cross-row jitter about the true (wandering) row: σ 8 mm
    assert np.std(lat) == pytest.approx(0.008, abs=0.002)
    assert np.abs(lat).max() <= 2.5 * 0.008 + 1e-9
    size = p.size_m[crops]
    assert size.min() >= 0.06 and size.max() <= 0.12


def test_weeds_grow_between_the_rows(crop):
    p = crop.plants
    weeds = p.kind == WEED
    area = example_field().main.area
    # 3 per m² before the strips along the rows are kept clear (12 of every 50 cm)
    assert 1.8 < weeds.sum() / area < 2.8
    _, lat, _ = crop.nearest_rows(p.x[weeds], p.y[weeds])
    assert np.abs(lat).min() >= 0.06
    assert p.size_m[weeds].max() <= 0.06


def test_nearest_row_signs_follow_the_row_direction(crop):
    row = crop.rows[crop.surveyed_row]
    s = 12.0
    q = row.points(np.array([s]))[0]
    c, sn = math.cos(row.heading_rad), math.sin(row.heading_rad)
    right = (q[0] + 0.1 * sn, q[1] - 0.1 * c)  # 10 cm to the right, looking along the row
    k, lat, heading = crop.nearest_row(*right)
    assert k == crop.surveyed_row
    assert lat == pytest.approx(0.1, abs=1e-6), "the row lies to the left: positive"
    slope = float(row.wander.slope(row.u_start_m + s))
    assert heading == pytest.approx(row.heading_rad + math.atan(slope), abs=1e-4)
    left = (q[0] - 0.2 * sn, q[1] + 0.2 * c)
    assert crop.nearest_row(*left)[1] == pytest.approx(-0.2, abs=1e-3)
    assert crop.true_row_lateral(k, *left) == pytest.approx(-0.2, abs=1e-3)
    # 0.3 m to the left the next row (0.5 m away) is nearer
    k2, lat2, _ = crop.nearest_row(q[0] - 0.3 * sn, q[1] + 0.3 * c)
    assert k2 == k + 1 and lat2 == pytest.approx(0.2, abs=0.07)


def test_row_polyline_follows_the_true_row(crop):
    line = crop.row_polyline(4, step_m=0.1)
    row = crop.rows[4]
    assert np.allclose(line[0], row.points(0.0)[0]) and np.allclose(
        line[-1], row.points(row.length_m)[0]
    )
    steps = np.hypot(*np.diff(line, axis=0).T)
    assert steps.max() < 0.101
    k, lat, _ = crop.nearest_rows(line[:, 0], line[:, 1])
    assert (k == 4).all() and np.abs(lat).max() < 1e-9


@settings(max_examples=60, deadline=None)
@given(
    x0=st.floats(0.0, 35.0),
    y0=st.floats(10.0, 70.0),
    w=st.floats(0.0, 6.0),
    h=st.floats(0.0, 6.0),
)
def test_plants_in_box_agrees_with_brute_force(x0, y0, w, h):
    crop = example_crop()
    p = crop.plants
    want = np.flatnonzero((p.x >= x0) & (p.x <= x0 + w) & (p.y >= y0) & (p.y <= y0 + h))
    got = crop.indices_in_box(x0, y0, x0 + w, y0 + h)
    assert np.array_equal(np.sort(got), want)
    box = crop.plants_in_box(x0, y0, x0 + w, y0 + h)
    assert len(box) == want.size and np.array_equal(np.sort(box.x), np.sort(p.x[want]))


def test_the_seed_fixes_everything():
    fld = example_field()
    one, two = CropField.for_field(fld, seed=5), CropField.for_field(fld, seed=5)
    assert np.array_equal(one.plants.x, two.plants.x)
    assert np.array_equal(one.plants.orientation_rad, two.plants.orientation_rad)
    assert one.rows == two.rows
    other = CropField.for_field(fld, seed=6)
    assert len(other.plants) != len(one.plants) or not np.array_equal(other.plants.x, one.plants.x)
    # the params' seed is the default
    assert np.array_equal(CropField.for_field(fld, CropParams(seed=5)).plants.x, one.plants.x)


def test_bare_soil_has_the_rows_and_no_plants():
    fld = example_field()
    bare = CropField.bare_soil(fld)
    assert len(bare.plants) == 0 and len(bare.plants_in_box(0, 0, 100, 100)) == 0
    assert [r.offset_m for r in bare.rows] == [r.offset_m for r in example_crop().rows]
    empty = CropField.for_field(fld, replace(CropParams(), missing_fraction=1.0, weeds_per_m2=0))
    assert len(empty.plants) == 0


def test_other_row_spacings():
    crop = CropField.for_field(example_field(), CropParams(row_spacing_m=0.75), seed=1)
    assert np.allclose(np.diff([r.offset_m for r in crop.rows]), 0.75)
    assert crop.rows[crop.surveyed_row].offset_m == 0.0
    with pytest.raises(ValueError):
        CropField.for_field(example_field(), CropParams(row_spacing_m=0.0))
