"""Pass planning on rectangular, skewed and narrow fields, in any hemisphere and bearing."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rowpilot.field import FieldError, build_field
from rowpilot.field.model import Ring
from rowpilot.field.synthetic import FieldLayout, make_field
from rowpilot.planning import plan_passes
from rowpilot.planning.checks import plan_violations

from ..conftest import shifted


def _plan(layout: FieldLayout, **kw):
    field = build_field(make_field(layout, **kw))
    return field, plan_passes(field)


def test_paper_field_has_six_passes_of_45_m():
    field, plan = _plan(FieldLayout())
    assert plan_violations(field, plan) == []
    assert len(plan.passes) == 6
    assert [round(p.offset_m, 6) for p in plan.passes] == [0.0, 1.5, 3.0, 4.5, 6.0, 7.5]
    assert all(abs(p.length_m - 45.0) < 1e-5 for p in plan.passes)
    # Driving order alternates: A→B, then back, ...
    assert [p.end_headland for p in plan.passes] == [1, 0, 1, 0, 1, 0]
    assert [p.turn for p in plan.passes] == ["right", "left", "right", "left", "right", None]
    assert plan.headland_turns == {1: "right", 0: "left"}
    assert plan.uncovered_behind_m < 1e-6 and plan.uncovered_beyond_m < 1e-6


def test_spacing_between_consecutive_passes_is_the_working_width():
    _, plan = _plan(FieldLayout(bearing_deg=77.0, width_m=12.0), working_width_m=1.5)
    for a, b in zip(plan.passes, plan.passes[1:], strict=False):
        # distance between the parallel lines
        ux, uy = math.cos(a.heading_rad), math.sin(a.heading_rad)
        d = abs(ux * (b.start[1] - a.start[1]) - uy * (b.start[0] - a.start[0]))
        assert abs(d - 1.5) < 1e-6


def test_skewed_headlands_clip_each_pass_at_its_own_length():
    field, plan = _plan(FieldLayout(skew1_deg=25.0, skew2_deg=-10.0, bearing_deg=310.0))
    assert plan_violations(field, plan) == []
    t1, t2 = math.tan(math.radians(25.0)), math.tan(math.radians(-10.0))
    for p in plan.passes:
        t = 0.75 + p.offset_m  # distance from the P1-P7 side
        assert abs(p.length_m - (45.0 + t * (t2 - t1))) < 1e-3


def test_narrow_field_of_one_pass():
    field, plan = _plan(FieldLayout(width_m=1.5, working_width_m=0.0), working_width_m=1.5)
    assert len(plan.passes) == 1 and plan.passes[0].turn is None
    assert plan_violations(field, plan) == []


def test_a_strip_narrower_than_a_swath_gets_no_pass_and_is_reported():
    # 10 m wide, passes at 0.75, 2.25, ..., 8.25; a seventh at 9.75 would hoe 0.5 m off the field.
    _, plan = _plan(FieldLayout(width_m=10.0))
    assert len(plan.passes) == 6
    assert plan.uncovered_beyond_m == pytest.approx(1.0, abs=1e-6)
    _, plan = _plan(FieldLayout(width_m=9.5, first_row_offset_m=2.75))
    assert len(plan.passes) == 5  # 2.75, 4.25, 5.75, 7.25, 8.75
    assert plan.uncovered_behind_m == pytest.approx(2.0, abs=1e-6)


def test_first_turn_sets_the_side_and_a_wrong_one_leaves_one_pass():
    field = build_field(make_field(FieldLayout()))
    assert field.natural_first_turn() == "right"
    wrong = plan_passes(field, "left")
    assert len(wrong.passes) == 1 and wrong.first_turn == "left"
    # From a row in the middle, either turn covers one side.
    field = build_field(make_field(FieldLayout(width_m=12.0, first_row_offset_m=5.25)))
    right, left = plan_passes(field, "right"), plan_passes(field, "left")
    assert len(right.passes) == 5 and len(left.passes) == 4
    assert plan_violations(field, left) == [] and plan_violations(field, right) == []
    assert left.headland_turns[left.passes[0].end_headland] == "left"


def test_rows_surveyed_from_the_other_end_reverse_the_plan():
    defn = make_field(FieldLayout())
    rows = tuple(replace(r, start=r.end, end=r.start) for r in defn.rows)
    field = build_field(replace(defn, rows=rows))
    plan = plan_passes(field)
    assert field.natural_first_turn() == "left"  # C→D now lies to the left of B→A
    assert plan.passes[0].end_headland == 0 and len(plan.passes) == 6
    assert plan_violations(field, plan) == []


def test_non_convex_main_field_is_refused():
    defn = make_field(FieldLayout(bearing_deg=0.0, width_m=9.0))
    # Notch the second long side (x = 9 m) so that the passes near it cross the field twice.
    p3, p4, p6, p5 = defn.boundary.points
    notch = (shifted(p4, 0.0, 20.0), shifted(p4, -5.0, 22.5), shifted(p4, 0.0, 25.0))
    ring = Ring((p3, p4, *notch, p6, p5), defn.boundary.where)
    field = build_field(replace(defn, boundary=ring))
    with pytest.raises(FieldError, match="crosses the main field 2 times"):
        plan_passes(field)


@settings(max_examples=60, deadline=None)
@given(
    lat=st.floats(-70.0, 70.0),
    lon=st.floats(-180.0, 180.0),
    bearing=st.floats(0.0, 360.0),
    width=st.floats(3.0, 40.0),
    working=st.floats(0.75, 6.0),
    frac=st.floats(0.1, 0.9),
    skew1=st.floats(-30.0, 30.0),
    skew2=st.floats(-30.0, 30.0),
    side=st.sampled_from([1, -1]),
)
def test_pass_count_on_untuned_fields(lat, lon, bearing, width, working, frac, skew1, skew2, side):
    offset = frac * working
    assume(offset + working < width)
    # passes whose swath (working width) lies inside the field, the first row always
    fit = (width - offset - working / 2) / working
    assume(abs(fit - round(fit)) > 1e-4)
    n_expected = max(0, math.floor(fit)) + 1
    layout = FieldLayout(
        lat_deg=lat,
        lon_deg=lon,
        bearing_deg=bearing,
        width_m=width,
        length_m=60.0,
        skew1_deg=skew1,
        skew2_deg=skew2,
        working_width_m=working,
        first_row_offset_m=offset,
        row_inset_m=20.0,
        side=side,
    )
    field, plan = _plan(layout)
    assert abs(field.working_width_m - working) < 1e-6
    assert len(plan.passes) == n_expected
    assert plan_violations(field, plan) == []
