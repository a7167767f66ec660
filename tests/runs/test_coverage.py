"""The worked area: the hoe's swath against the planned passes' strips (runs/coverage.py), on
tracks made by hand, where the answer is known to the square centimetre."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from shapely.geometry import box

from rowpilot.field.io import load_field
from rowpilot.runs.coverage import (
    Hoe,
    Track,
    coverage,
    coverage_json,
    field_coverage,
    reach,
    swept,
    width_of,
    worked_from_start_m,
)

HOE = Hoe(width_m=1.5, x_m=-1.4, y_m=0.0, down_below_m=0.07)
MAIN = box(0.0, 0.0, 50.0, 3.0)
#: Two passes 1.5 m apart along x, the hoe's strips tiling the 3 m wide main field.
PASSES = [[(0.0, 0.75), (50.0, 0.75)], [(50.0, 2.25), (0.0, 2.25)]]
DOWN, UP = 0.05, 0.45


def _drive(
    y_hoe: float,
    x0: float,
    x1: float,
    hitch: float = DOWN,
    dt: float = 0.1,
    speed: float = 0.5,
    t0: float = 0.0,
    pass_index: int | None = None,
) -> Track:
    """A straight drive with the hoe on y = y_hoe from x0 to x1 (either way), on the mission's
    pass ``pass_index`` (None: not known)."""
    heading = 0.0 if x1 >= x0 else math.pi
    n = int(abs(x1 - x0) / (speed * dt)) + 1
    t, x, y, h, hm = [], [], [], [], []
    for i in range(n):
        hoe_x = x0 + math.copysign(i * speed * dt, x1 - x0)
        # the robot middle is 1.4 m ahead of the hoe
        t.append(t0 + i * dt)
        x.append(hoe_x + 1.4 * math.cos(heading))
        y.append(y_hoe)
        h.append(heading)
        hm.append(hitch)
    return Track(t, x, y, h, hm, None if pass_index is None else [pass_index] * n)


def _join(*tracks: Track) -> Track:
    def joined(f: str) -> list[float] | None:
        parts = [getattr(tr, f) for tr in tracks]
        return None if all(p is None for p in parts) else [v for p in parts for v in p]

    return Track(*(joined(f) for f in Track.__slots__))


def test_two_passes_on_their_lines_work_the_whole_target():
    c = coverage(PASSES, MAIN, _join(_drive(0.75, -1, 51), _drive(2.25, 51, -1, t0=200)), HOE)
    assert c.target_area_m2 == pytest.approx(150.0)
    assert c.worked_area_m2 == pytest.approx(150.0, abs=1e-6)
    assert c.fraction == pytest.approx(1.0) and c.pass_fractions() == pytest.approx([1.0, 1.0])
    assert c.gaps == () and c.overlap_m2 == pytest.approx(0.0, abs=1e-6)


def test_a_pass_10_cm_off_leaves_a_10_cm_gap_and_works_10_cm_beyond():
    c = coverage(PASSES, MAIN, _join(_drive(0.75, -1, 51), _drive(2.35, 51, -1, t0=200)), HOE)
    (gap,) = c.gaps
    assert width_of(gap) == pytest.approx(0.10, abs=1e-6)
    assert gap.area == pytest.approx(0.10 * 50.0, rel=1e-6)
    # The strip beyond the main field is swept but not worked target.
    assert c.worked_area_m2 == pytest.approx(150.0 - 5.0, abs=1e-6)
    assert c.pass_fractions()[1] == pytest.approx((75.0 - 0.1 * 50.0) / 75.0, abs=1e-6)


def test_slivers_under_5_cm_are_no_gaps_but_are_not_worked_either():
    c = coverage(PASSES, MAIN, _join(_drive(0.75, -1, 51), _drive(2.29, 51, -1, t0=200)), HOE)
    assert c.gaps == ()
    assert c.worked_area_m2 == pytest.approx(150.0 - 0.04 * 50.0, abs=1e-6)


def test_passes_10_cm_too_close_overlap_by_10_cm():
    c = coverage(PASSES, MAIN, _join(_drive(0.75, -1, 51), _drive(2.15, 51, -1, t0=200)), HOE)
    assert c.overlap_m2 == pytest.approx(0.10 * 52.0, rel=1e-6)  # swept from x = -1 to 51
    (gap,) = c.gaps  # the far edge of the second pass's strip is missed
    assert width_of(gap) == pytest.approx(0.10, abs=1e-6)


def test_the_hoe_works_only_while_the_hitch_is_down():
    raised = _drive(0.75, 20, 30, hitch=UP, t0=40.0)
    track = _join(_drive(0.75, -1, 20), raised, _drive(0.75, 30, 51, t0=60.0))
    c = coverage(PASSES[:1], MAIN, track, HOE)
    (gap,) = c.gaps
    assert gap.bounds == pytest.approx((20.0, 0.0, 30.0, 1.5), abs=0.06)
    assert c.fraction == pytest.approx(40.0 / 50.0, abs=0.003)


def test_a_break_in_the_samples_is_not_assumed_worked():
    # 10 m without a sample for 20 s (a lost fix): nothing is swept across it.
    before = _drive(0.75, -1, 20)
    after = _drive(0.75, 30, 51, t0=before.t[-1] + 20.0)
    assert len(swept(_join(before, after), HOE)) == 2
    c = coverage(PASSES[:1], MAIN, _join(before, after), HOE)
    assert c.fraction == pytest.approx(40.0 / 50.0, abs=0.003)


def test_a_track_without_positions_works_nothing():
    nan = [math.nan] * 5
    c = coverage(PASSES, MAIN, Track([0.0, 0.1, 0.2, 0.3, 0.4], nan, nan, nan, [DOWN] * 5), HOE)
    assert c.worked_area_m2 == 0.0 and c.fraction == 0.0
    (gap,) = c.gaps
    assert gap.area == pytest.approx(150.0)


def test_the_json_is_geojson_in_wgs84_with_the_figures():
    frame = load_field(Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008").frame
    track = _join(_drive(0.75, -1, 51), _drive(2.35, 51, -1, t0=200))
    out = coverage_json(PASSES, MAIN, frame, HOE, track, track)
    assert set(out) >= {"target_area_m2", "worked_area_m2", "fraction", "passes", "gaps", "worked"}
    assert [p["index"] for p in out["passes"]] == [0, 1]
    (gap,) = out["gaps"]["features"]
    assert gap["properties"]["width_m"] == pytest.approx(0.10, abs=1e-4)
    lon, lat = gap["geometry"]["coordinates"][0][0]
    assert -180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0
    assert out["true"]["fraction"] == out["fraction"]
    assert out["worked"]["features"][0]["geometry"]["type"] in ("Polygon", "MultiPolygon")


def test_a_run_stopped_half_way_has_missed_nothing_ahead_of_it():
    # Pass 0 worked from its start to x = 25 (the hoe there), then the run stopped.
    track = _drive(0.75, -1, 25, pass_index=0)
    assert reach(PASSES, track, HOE) == [pytest.approx(25.0, abs=0.06), 0.0]
    c = coverage(PASSES, MAIN, track, HOE)
    assert c.gaps == ()
    assert c.fraction == pytest.approx(25.0 * 1.5 / 150.0, abs=0.002)
    assert c.pass_fractions() == [pytest.approx(0.5, abs=0.002), 0.0]


def test_what_was_left_behind_is_missed_and_what_lies_ahead_is_not():
    # On pass 1 (its hoe from x = 51 towards 0) with the hoe raised from 40 to 30, now at 20.
    track = _join(
        _drive(0.75, -1, 51, pass_index=0),
        _drive(2.25, 51, 40, t0=200.0, pass_index=1),
        _drive(2.25, 40, 30, hitch=UP, t0=222.0, pass_index=1),
        _drive(2.25, 30, 20, t0=242.0, pass_index=1),
    )
    (gap,) = coverage(PASSES, MAIN, track, HOE).gaps
    assert gap.bounds == pytest.approx((30.0, 1.5, 40.0, 3.0), abs=0.06)


def test_two_runs_of_a_field_together_work_it_whole():
    first = _drive(0.75, -1, 25, pass_index=0)  # stopped at x = 25
    second = _join(  # "finish this field": from where the first stopped
        _drive(0.75, 25, 51, t0=1000.0, pass_index=0),
        _drive(2.25, 51, -1, t0=1100.0, pass_index=1),
    )
    c = field_coverage(PASSES, MAIN, [(first, PASSES), (second, PASSES)], HOE)
    assert c.fraction == pytest.approx(1.0, abs=1e-6) and c.gaps == ()
    # The second run started 5 m further on: it went past the 5 m the first did not reach.
    later = _join(_drive(0.75, 30, 51, t0=1000.0, pass_index=0))
    (gap,) = field_coverage(PASSES, MAIN, [(first, PASSES), (later, PASSES)], HOE).gaps
    assert gap.bounds == pytest.approx((25.0, 0.0, 30.0, 1.5), abs=0.06)


def test_a_run_driving_the_passes_the_other_way_counts_by_its_own_order():
    # A run that began with the field's pass 1 (its own pass 0) and stopped on it at x = 20.
    reversed_order = [PASSES[1], PASSES[0]]
    run = _drive(2.25, 51, 20, pass_index=0)
    c = field_coverage(PASSES, MAIN, [(run, reversed_order)], HOE)
    assert c.gaps == ()
    assert c.pass_fractions() == [0.0, pytest.approx(30.0 / 50.0, abs=0.002)]


def _blind(track: Track, x0: float, x1: float) -> Track:
    """The track with no position while the hoe was between x0 and x1 (a fix lost for a
    moment), the hitch still reported down."""
    nan = math.nan
    rows = list(zip(track.t, track.x, track.y, track.heading, track.hitch_m, strict=True))
    kept = [
        (t, nan, nan, nan, hm) if x0 < x - 1.4 < x1 else (t, x, y, h, hm) for t, x, y, h, hm in rows
    ]
    return Track(*(list(c) for c in zip(*kept, strict=True)))


def test_a_fix_lost_for_half_a_metre_with_the_hoe_down_is_bridged():
    c = coverage(PASSES[:1], MAIN, _blind(_drive(0.75, -1, 51), 20.0, 20.5), HOE)
    assert c.gaps == () and c.fraction == pytest.approx(1.0, abs=1e-6)


def test_a_fix_lost_for_three_metres_is_not_assumed_worked():
    (gap,) = coverage(PASSES[:1], MAIN, _blind(_drive(0.75, -1, 51), 20.0, 23.0), HOE).gaps
    assert gap.bounds == pytest.approx((20.0, 0.0, 23.0, 1.5), abs=0.06)


def test_a_robot_backing_up_with_the_hoe_down_loses_none_of_the_strip_it_worked():
    # Forward to x = 30, back to x = 27 (the hoe down), forward again to the end: one polygon
    # turning back over its own strip would cancel the 3 m it covers twice.
    track = _join(
        _drive(0.75, -1, 30), _drive(0.75, 30, 27, t0=70.0), _drive(0.75, 27, 51, t0=80.0)
    )
    # Backwards the robot keeps its heading along the pass (it is not turned round).
    back = slice(len(_drive(0.75, -1, 30).t), len(track.t) - len(_drive(0.75, 27, 51).t))
    track.heading[back] = [0.0] * (back.stop - back.start)
    for i in range(back.start, back.stop):
        track.x[i] = track.x[i] + 2 * 1.4  # the middle ahead of the hoe, heading along x
    c = coverage(PASSES[:1], MAIN, track, HOE)
    assert len(swept(track, HOE)) >= 2, "the backward sweep begins a new polygon"
    assert c.gaps == () and c.fraction == pytest.approx(1.0, abs=1e-6)
    # 27–30 worked twice forwards; the bar dragged backwards is not counted as work.
    assert c.overlap_m2 == pytest.approx(3.0 * 1.5, abs=0.1)


def test_a_robot_put_elsewhere_with_the_hoe_down_is_not_assumed_to_work_between():
    # Driven to x = 20, put down at x = 30 (a simulator placed, a robot carried): the 10 m
    # between were not worked.
    track = _join(_drive(0.75, -1, 20), _drive(0.75, 30, 51, t0=42.1))
    (gap,) = coverage(PASSES[:1], MAIN, track, HOE).gaps
    assert gap.bounds == pytest.approx((20.0, 0.0, 30.0, 1.5), abs=0.06)


def test_how_far_a_pass_is_worked_from_its_start():
    # Worked from x = -1 to 20, then not: 20 m of the first pass (to a cross-section, 0.1 m).
    c = coverage(PASSES[:1], MAIN, _drive(0.75, -1, 20), HOE)
    (target,) = c.pass_targets
    far = worked_from_start_m(PASSES[0], target, c.worked, HOE.width_m)
    assert far == pytest.approx(20.0, abs=0.11)
    whole = coverage(PASSES[:1], MAIN, _drive(0.75, -1, 51), HOE)
    assert worked_from_start_m(PASSES[0], target, whole.worked, HOE.width_m) == 50.0
    # Driven 40 cm beside its line, under 90 % of each cross-section is worked: nothing counts.
    off = coverage(PASSES[:1], MAIN, _drive(1.15, -1, 51), HOE)
    assert worked_from_start_m(PASSES[0], target, off.worked, HOE.width_m) == 0.0
