"""The route check (issue 13): the robot's contour swept along every pass and every turn, against
the field and headlands grown by the margin, less the no-go zones — real numbers against the
geometry, and against a brute-force sweep."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
import shapely

from rowpilot.behaviours.follow_headland_path import (
    HeadlandParams,
    ideal_turn_start,
    turn_after_pass,
)
from rowpilot.field import build_field
from rowpilot.field.errors import Where
from rowpilot.field.model import Field, Ring
from rowpilot.field.synthetic import EDGE_ROWS, FieldLayout, make_field
from rowpilot.planning import headland, route
from rowpilot.planning.mission import Mission
from rowpilot.route_check import STOPPING_M, RouteFit, check_route
from rowpilot.vehicle.params import VehicleParams

VEHICLE = VehicleParams()
#: FieldLayout's default: 9 m × 45 m, rows north-north-east, the first 0.75 m from the edge.
LAYOUT = FieldLayout()
#: Issue 13's field: 24 m × 50 m, rows at 37°, headland boundaries skewed 8°, south of the
#: equator, the first row 0.75 m from the edge.
ISSUE_13 = EDGE_ROWS


def _field(layout: FieldLayout = LAYOUT, margin: float | None = None, no_go=()) -> Field:
    """The layout's field; ``no_go``: zones as rings in the field's own frame (metres)."""
    defn = make_field(layout).with_settings(boundary_margin_m=margin)
    field = build_field(defn)
    if not no_go:
        return field
    rings = tuple(
        Ring(
            tuple(field.frame.point_to_wgs84(x, y) for x, y in zone), Where("test", feature="no-go")
        )
        for zone in no_go
    )
    return build_field(dataclasses.replace(defn, no_go=rings))


def _check(field: Field, first_turn=None, **kw) -> RouteFit:  # type: ignore[no-untyped-def]
    return check_route(Mission.for_run(field, first_turn), VEHICLE, **kw)


def _stretch(fit: RouteFit, label: str):  # type: ignore[no-untyped-def]
    return next(s for s in fit.stretches if s.label == label)


def test_the_stretches_are_every_pass_and_turn_in_driving_order():
    fit = _check(_field(margin=0.3))
    labels = [s.label for s in fit.stretches]
    assert labels == [
        "pass 1", "turn 1", "pass 2", "turn 2", "pass 3", "turn 3", "pass 4", "turn 4",
        "pass 5", "turn 5", "pass 6",
    ]  # fmt: skip
    turns = [s for s in fit.stretches if s.kind == "turn"]
    assert [s.headland for s in turns] == [2, 1, 2, 1, 2]
    assert all(s.turn_type is not None and s.depth_m is not None for s in turns)
    assert all(s.turn_type is None and s.depth_m is None for s in fit.stretches if s.kind == "pass")


def test_an_edge_pass_0_75_m_from_the_edge_sticks_out_12_5_cm():
    # The robot is 1.75 m wide: its side lies 0.875 m from the pass, 0.125 m beyond the edge.
    fit = _check(_field())
    first = fit.stretches[0]
    assert first.label == "pass 1" and not first.fits
    assert first.contour_clearance_m == pytest.approx(-0.125, abs=0.01)
    assert first.allowance_m == route.TRACKING_ALLOWANCE_M["pass"] == 0.06
    assert first.clearance_m == pytest.approx(-0.185, abs=0.01)
    assert not fit.fits and fit.misfits[0] is first
    # The worst point lies on the robot's outer side, 0.125 m outside the main field.
    field = _field()
    assert shapely.distance(field.main, shapely.Point(first.at)) == pytest.approx(0.125, abs=0.01)
    assert first.shortfall().startswith("pass 1 sticks out 0.13 m at (")
    assert first.shortfall().endswith("(0.19 m with its 0.06 m tracking allowance)")
    last = fit.stretches[-1]
    assert last.label == "pass 6" and last.contour_clearance_m == pytest.approx(-0.125, abs=0.01)


def test_a_margin_of_0_3_m_lets_the_edge_pass_fit_with_0_115_m():
    fit = _check(_field(margin=0.3))
    first = fit.stretches[0]
    assert first.fits
    assert first.contour_clearance_m == pytest.approx(0.175, abs=0.01)
    assert first.clearance_m == pytest.approx(0.175 - 0.06, abs=0.01)
    assert fit.margin_m == 0.3


def test_the_route_line_says_fits_with_the_smallest_clearance_and_where():
    fit = _check(_field(margin=0.3))
    assert fit.fits
    s = fit.smallest
    assert s.clearance_m == min(x.clearance_m for x in fit.stretches)
    assert fit.route_line() == f"route: fits, smallest clearance {s.clearance_m:.2f} m at {s.label}"
    assert re.fullmatch(
        r"route: fits, smallest clearance \d\.\d\d m at (pass|turn) \d+", fit.route_line()
    )
    lines = fit.lines()
    assert len(lines) == len(fit.stretches) + 1 and lines[-1] == fit.route_line()
    assert re.fullmatch(
        r"  turn 1 \(\w+, headland 2\): clearance -?\d+\.\d\d m at \d+\.\d m along, "
        r"\d+\.\d m long, \d+ s, \d+\.\d m deep",
        lines[1],
    )
    assert re.fullmatch(
        r"  pass 1: clearance 0\.1\d m at \d+\.\d m along, \d+\.\d m long, \d+ s", lines[0]
    )


def test_the_route_line_names_every_misfit_in_driving_order():
    fit = _check(_field())
    line = fit.route_line()
    assert line.startswith("route: does not fit: pass 1 sticks out 0.13 m at (")
    words = line.removeprefix("route: does not fit: ").split("; ")
    assert [w.split(" sticks out")[0].split(" clears")[0] for w in words] == [
        s.label for s in fit.misfits
    ]
    assert "pass 6" in [s.label for s in fit.misfits]
    assert "\n" not in line


def test_a_first_turn_to_the_outside_is_a_misfit_named_pass_2():
    # The passes beyond the plan continue one working width apart outside the field.
    fit = _check(_field(margin=0.3), "left" if _field().first_turn == "right" else "right")
    second = _stretch(fit, "pass 2")
    assert not second.fits
    # Pass 2 lies 0.75 m outside the edge: its outer side 1.625 m, 1.325 m beyond the margin.
    assert second.contour_clearance_m == pytest.approx(-1.325, abs=0.01)
    assert "pass 2 sticks out 1.3" in fit.route_line()
    assert fit.stretches[0].fits  # pass 1 is still inside
    # Pass 3 lies wholly outside (2.825 m beyond the margin): the passes after it, further out
    # still, are not swept one by one, but named.
    assert fit.stretches[-1].label == "pass 3"
    assert _stretch(fit, "pass 3").contour_clearance_m == pytest.approx(-2.825, abs=0.01)
    assert fit.unchecked == (3, 5)
    assert fit.route_line().endswith(
        "; passes 4–6 beyond the plan, further out still, not swept one by one"
    )
    assert fit.to_json()["unchecked_passes"] == [3, 5]


def test_lengths_and_times_follow_the_robot_middle():
    field = _field(margin=0.3)
    mission = Mission.for_run(field)
    fit = check_route(mission, VEHICLE, speed_mps=0.5)
    p = HeadlandParams()
    first = fit.stretches[0]
    start = mission.start_pose(VEHICLE)
    a, _ = ideal_turn_start(mission.line(0), mission.boundary_ahead(), p)  # type: ignore[misc]
    assert first.length_m == pytest.approx(math.dist((start.x, start.y), a), abs=1e-6)
    assert first.time_s == pytest.approx(first.length_m / 0.5)
    # The last pass: on to the pass end and past it until the hoe has left the field and the
    # robot has stopped.
    last = fit.stretches[-1]
    line = mission.line(mission.pass_count - 1)
    assert last.length_m > line.length_m - 3.0 + abs(VEHICLE.hoe_x_m) + STOPPING_M - 0.1
    turn = fit.stretches[1]
    assert turn.time_s > 0.0 and turn.length_m > 0.0 and 0.0 <= turn.along_m <= turn.length_m


def _brute_force_turn(mission: Mission, k: int, generator: str, speed: float) -> float:
    """The bare contour's clearance along turn k, at poses interpolated 100 times finer."""
    m = dataclasses.replace(mission, current=k)
    p = HeadlandParams(generator=generator)  # type: ignore[arg-type]
    a, h = ideal_turn_start(m.line(k), m.boundary_ahead(), p)  # type: ignore[misc]
    turn = turn_after_pass(m, a, h, p, headland.turn_limits(VEHICLE, speed), VEHICLE, speed)
    poses = turn.poses()
    heading = np.unwrap(poses[:, 2])
    t = np.linspace(0, len(poses) - 1, (len(poses) - 1) * 100 + 1)
    idx = np.arange(len(poses))
    fine = np.column_stack(
        [np.interp(t, idx, poses[:, 0]), np.interp(t, idx, poses[:, 1]), np.interp(t, idx, heading)]
    )
    px, py = route.contour_at_poses(fine, VEHICLE)
    return route.clearance(route.allowed_region(mission.field), px, py).clearance_m


@pytest.mark.parametrize("generator", ["paper", "smooth", "auto"])
def test_a_turns_clearance_is_the_brute_force_sweeps_to_a_centimetre(generator):
    field = _field(ISSUE_13, margin=0.3)
    mission = Mission.for_run(field)
    fit = check_route(mission, VEHICLE, generator, 0.5)  # type: ignore[arg-type]
    for k in (0, 1):
        got = _stretch(fit, f"turn {k + 1}")
        want = _brute_force_turn(mission, k, generator, 0.5)
        assert got.contour_clearance_m == pytest.approx(want, abs=0.01), (generator, k)


def test_a_straight_pass_is_exact():
    field = _field(ISSUE_13, margin=0.1)
    mission = Mission.for_run(field)
    fit = check_route(mission, VEHICLE)
    second = _stretch(fit, "pass 2")
    # Brute force: the contour every millimetre along the pass, from where turn 1 ended to where
    # turn 2 starts.
    m = dataclasses.replace(mission, current=0)
    p = HeadlandParams()
    a, h = ideal_turn_start(m.line(0), m.boundary_ahead(), p)  # type: ignore[misc]
    turn = turn_after_pass(m, a, h, p, headland.turn_limits(VEHICLE, 0.3), VEHICLE, 0.3)
    m.current = 1
    line = m.line(1)
    end, _ = ideal_turn_start(line, m.boundary_ahead(), p)  # type: ignore[misc]
    h = line.heading_rad
    u = np.array([math.cos(h), math.sin(h)])
    origin = np.asarray(line.start)
    s0, s1 = (float(np.dot(np.asarray(q) - origin, u)) for q in (turn.path[-1], end))
    xy = origin + np.arange(s0, s1, 0.001)[:, None] * u
    px, py = route.contour_at_poses(np.column_stack([xy, np.full(len(xy), h)]), VEHICLE)
    want = route.clearance(mission.region, px, py).clearance_m
    assert second.contour_clearance_m == pytest.approx(want, abs=0.002)
    assert second.length_m == pytest.approx(s1 - s0, abs=1e-6)


def test_a_no_go_zone_where_the_last_pass_runs_out_is_a_misfit():
    # A power pole (1 m square) on the last pass's line, 1.5 m into the headland it ends in:
    # the robot rolls |hoe_x| + 0.5 m past the pass end, its front 1.33 m ahead of its middle.
    field = _field(margin=0.3)
    mission = Mission.for_run(field)
    line = mission.line(mission.pass_count - 1)
    h = line.heading_rad
    cx, cy = line.end[0] + 1.5 * math.cos(h), line.end[1] + 1.5 * math.sin(h)
    pole = [(cx - 0.5, cy - 0.5), (cx + 0.5, cy - 0.5), (cx + 0.5, cy + 0.5), (cx - 0.5, cy + 0.5)]
    fit = _check(_field(margin=0.3, no_go=[pole]))
    last = _stretch(fit, "pass 6")
    assert not last.fits and fit.misfits[-1] is last
    # The robot's front reaches 1.4 + 0.5 + 1.33 = 3.23 m past the pass end, over the whole
    # pole (its body 1.75 m wide): the deepest point is the pole's middle, 0.5 m from its edge.
    assert last.contour_clearance_m == pytest.approx(-0.5, abs=0.01)
    assert math.dist(last.at, (cx, cy)) < 0.02
    assert last.shortfall().startswith("pass 6 sticks out 0.50 m at (")
    # The turn before it into that headland (from pass 4 to 5) has the pole in its way too: no
    # turn type keeps the allowance clear of it.
    assert [s.label for s in fit.misfits] == ["turn 4", "pass 6"]
    assert _check(field).fits  # the same field without the pole


def test_issue_13s_field_is_refused_without_a_margin_naming_pass_1():
    fit = _check(_field(ISSUE_13))
    assert not fit.fits
    first = fit.misfits[0]
    assert first.label == "pass 1"
    assert first.contour_clearance_m == pytest.approx(-0.125, abs=0.01)
    assert fit.shortfall().startswith("pass 1 sticks out 0.13 m at (")


def test_a_turn_that_cannot_be_built_is_a_misfit_that_says_why(monkeypatch):
    import rowpilot.route_check as rc

    real = rc.turn_after_pass

    def third_fails(mission, *args, **kw):  # type: ignore[no-untyped-def]
        if mission.current == 2:
            raise ValueError("no smooth turn fits: the headland is too shallow")
        return real(mission, *args, **kw)

    monkeypatch.setattr(rc, "turn_after_pass", third_fails)
    fit = _check(_field(margin=0.3))
    s = _stretch(fit, "turn 3")
    assert s.kind == "turn" and s.problem is not None and not s.fits
    assert s.clearance_m == -math.inf and s.to_json()["clearance_m"] is None
    assert [m.label for m in fit.misfits] == ["turn 3"]
    assert fit.route_line() == (
        "route: does not fit: turn 3 cannot be built: no smooth turn fits: the headland is too "
        "shallow"
    )
    assert (
        s.line() == "  turn 3 (no turn, headland 2): cannot be built: no smooth turn fits: "
        "the headland is too shallow"
    )
    # The route goes on from the next pass's start.
    assert _stretch(fit, "pass 4").fits


def test_the_json_form_carries_every_stretch():
    fit = _check(_field(), outlines=True)
    out = fit.to_json()
    assert out["fits"] is False and out["line"] == fit.route_line()
    assert out["misfits"] == [i for i, s in enumerate(fit.stretches) if not s.fits]
    assert len(out["stretches"]) == len(fit.stretches)
    first = out["stretches"][0]
    assert first["label"] == "pass 1" and first["words"] == fit.stretches[0].shortfall()
    # The swept outline of a straight pass: the rectangle from the start to the turn start.
    ring = shapely.Polygon(first["outline"])
    assert ring.area == pytest.approx(2 * VEHICLE.half_width_m * (
        fit.stretches[0].length_m + VEHICLE.front_x_m - VEHICLE.rear_x_m), rel=0.01)  # fmt: skip
    turn = shapely.Polygon(out["stretches"][1]["outline"])
    assert turn.is_valid and turn.area > 20.0


def test_turns_1_checks_only_the_first_pass_and_turn():
    fit = _check(_field(), turns=1)
    assert [s.label for s in fit.stretches] == ["pass 1", "turn 1"]


def test_a_curved_pass_is_swept_along_its_waypoints():
    from .planning.test_curved_passes import S_CURVE, curved_field

    field = build_field(curved_field(S_CURVE))
    mission = Mission.for_run(field)
    fit = check_route(mission, VEHICLE)
    first = fit.stretches[0]
    assert first.fits and mission.line(0).curved
    # Pass 1 runs on row 1, the S of 40 m radii, 2 m from the side: where it bends away from
    # the side, the robot's rear corner on the outside of the bend reaches √((R + 0.875)² +
    # 1.47²) − R = 0.901 m from the pass's curve.
    r = 40.0
    reach = math.hypot(r + VEHICLE.half_width_m, VEHICLE.rear_x_m) - r
    assert first.contour_clearance_m == pytest.approx(2.0 - reach, abs=0.01)
    line = mission.line(0)
    start = mission.start_pose(VEHICLE)
    a, _ = ideal_turn_start(line, mission.boundary_ahead(), HeadlandParams())  # type: ignore[misc]
    from rowpilot.geometry import polyline

    s0 = polyline.station_of(line.waypoints, start.x, start.y)
    s1 = polyline.station_of(line.waypoints, *a)
    assert first.length_m == pytest.approx(s1 - s0, abs=0.01)
