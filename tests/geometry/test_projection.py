"""The paper's orthogonal projection: initialisation, successive segments, extensions, corners."""

from __future__ import annotations

import math

import pytest

from rowpilot.geometry.projection import PathProjector

# An L-shaped path: east 10 m, then north 10 m.
L_PATH = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]


def test_initialisation_takes_the_smallest_lateral_error_over_all_segments():
    pp = PathProjector(L_PATH)
    p = pp.project(9.0, 2.0, 0.0)  # 2 m left of segment 0, 1 m left... of segment 1 (x=10)
    assert p.segment == 1 and p.lateral_error_m == pytest.approx(1.0) and not p.extended
    pp.reset()
    p = pp.project(3.0, -0.5, 0.1)
    assert p.segment == 0 and p.lateral_error_m == pytest.approx(-0.5)
    assert p.heading_error_rad == pytest.approx(0.1) and p.along_m == pytest.approx(3.0)


def test_no_projection_at_initialisation_extends_the_segment_with_the_nearest_start():
    pp = PathProjector(L_PATH)
    p = pp.project(-4.0, -1.0, 0.0)  # before both segments: segment 0 starts nearest
    assert p.segment == 0 and p.extended
    assert p.lateral_error_m == pytest.approx(-1.0) and p.along_m == pytest.approx(-4.0)
    pp.reset()
    # (-4, 1) does project orthogonally on segment 1 (14 m away): a projection wins over none.
    assert pp.project(-4.0, 1.0, 0.0).segment == 1
    pp.reset()
    p = pp.project(12.0, 14.0, math.pi / 2)  # past the end: segment 1 starts nearest
    assert p.segment == 1 and p.extended and p.lateral_error_m == pytest.approx(-2.0)


def test_after_initialisation_the_last_segment_is_tried_first():
    pp = PathProjector(L_PATH)
    pp.project(5.0, 0.2, 0.0)
    # (9.5, 3.0) is nearer to segment 1 (0.5 m) than to segment 0 (3 m), but segment 0 still
    # admits a projection: it is kept, as the paper describes.
    p = pp.project(9.5, 3.0, 0.0)
    assert p.segment == 0 and p.lateral_error_m == pytest.approx(3.0)


def test_moving_past_a_segment_goes_on_to_the_next_one():
    pp = PathProjector(L_PATH)
    pp.project(5.0, 0.0, 0.0)
    p = pp.project(10.5, 3.0, math.pi / 2)
    assert p.segment == 1 and p.lateral_error_m == pytest.approx(-0.5) and not p.extended


def test_outside_corner_gap_switches_to_the_next_segment_extended():
    pp = PathProjector(L_PATH)
    pp.project(5.0, 0.0, 0.0)
    p = pp.project(11.0, -1.0, 0.0)  # past segment 0's end and before segment 1's start
    assert p.segment == 1 and p.extended and p.along_m == pytest.approx(-1.0)
    assert p.lateral_error_m == pytest.approx(-1.0)
    assert p.heading_error_rad == pytest.approx(-math.pi / 2)


def test_past_the_last_segment_extends_it_and_backwards_returns():
    pp = PathProjector(L_PATH)
    pp.project(10.0, 5.0, math.pi / 2)
    p = pp.project(10.2, 13.0, math.pi / 2)
    assert p.segment == 1 and p.extended and p.along_m == pytest.approx(13.0)
    p = pp.project(4.0, -0.3, math.pi)  # back before segment 1's start: segment 0 again
    assert p.segment == 0 and not p.extended
    assert p.heading_error_rad == pytest.approx(-math.pi)


def test_heading_error_wraps_and_degenerate_paths_are_refused():
    pp = PathProjector([(0.0, 0.0), (0.0, 0.0), (-5.0, 0.0)])  # duplicate waypoint skipped
    p = pp.project(-1.0, 0.0, -math.pi + 0.01)
    assert p.heading_error_rad == pytest.approx(0.01)
    with pytest.raises(ValueError, match="two distinct waypoints"):
        PathProjector([(1.0, 1.0), (1.0, 1.0)])
