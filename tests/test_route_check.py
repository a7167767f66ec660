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

from rowpilot.field import build_field
from rowpilot.field.errors import Where
from rowpilot.field.model import Field, Ring
from rowpilot.field.synthetic import EDGE_ROWS, FieldLayout, make_field
from rowpilot.planning import headland, route
from rowpilot.planning.mission import Mission
from rowpilot.planning.turn_choice import (
    HeadlandParams,
    ideal_turn_start,
    turn_after_pass,
)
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


# --- the fast check is the straightforward one, number for number -------------------------------
#
# The check measures the turns together, only the edge segments near each turn, the sides of the
# points mostly from their neighbours, the refined points only where they could hold the least,
# and it chooses the ``auto`` turn without building or measuring what cannot change the choice.
# Against each: the straightforward computation (every point against every edge segment and
# tested inside or out, every refined point measured, every turn type built and measured), which
# must give the same numbers exactly.


def _field_of_passes(passes: int) -> Field:
    """A field like the benchmark's (bench/bench_route.py), with fewer passes."""
    layout = FieldLayout(width_m=1.5 * passes, length_m=40.0, working_width_m=1.5)
    return build_field(make_field(layout).with_settings(boundary_margin_m=0.3))


#: Fields with square and skewed headlands, edge passes where the spin turn has little room, no
#: margin, and cells (transits through a headland).
def _exact_fields() -> dict[str, Field]:
    from .planning.test_cells import POND
    from .planning.test_cells import _field as cells_field

    return {
        "20 passes": _field_of_passes(20),
        "issue 13": _field(ISSUE_13, margin=0.3),
        "issue 13, no margin": _field(ISSUE_13),
        "pond": cells_field(*POND),
    }


def _plain_segment_distance(x: np.ndarray, y: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """The distance of each point to the nearest of all the segments (rows x0, y0, x1, y1)."""
    x0, y0 = seg[:, 0], seg[:, 1]
    dx, dy = seg[:, 2] - x0, seg[:, 3] - y0
    length2 = np.where(dx * dx + dy * dy > 0.0, dx * dx + dy * dy, 1.0)
    px, py = x[:, None] - x0, y[:, None] - y0
    t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0)
    return np.sqrt(((px - t * dx) ** 2 + (py - t * dy) ** 2).min(axis=1))


def _plain_signed(region, x: np.ndarray, y: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Every point against every segment of the region's edge, every point tested inside."""
    x, y = np.ravel(x), np.ravel(y)
    rings = shapely.get_parts(shapely.get_parts(region.boundary))
    seg = np.concatenate(
        [np.column_stack([c[:-1], c[1:]]) for c in map(shapely.get_coordinates, rings)]
    )
    d = _plain_segment_distance(x, y, seg)
    return np.where(shapely.contains_xy(region, x, y), d, -d)


def _plain_sweep(region, poses: np.ndarray):  # type: ignore[no-untyped-def]
    """The turn's clearance, where and its fractional pose index, as the route check sweeps it
    (stations 0.3 m apart, the 4 lowest-bound intervals refined every 2 cm), every point
    measured."""
    reach = float(np.hypot(*np.asarray(VEHICLE.contour, dtype=float).T).max())
    p = np.asarray(poses, dtype=float)
    track = np.column_stack([p[:, :2], np.unwrap(p[:, 2])])
    moved = np.hypot(*np.diff(p[:, :2], axis=0).T) + np.abs(np.diff(track[:, 2])) * reach
    cum = np.r_[0.0, np.cumsum(moved)]
    idx = np.arange(len(p), dtype=float)

    def at(st: np.ndarray) -> np.ndarray:
        t = np.interp(st, cum, idx)
        return np.column_stack([np.interp(t, idx, track[:, k]) for k in range(3)])

    end = float(cum[-1])
    stations = np.r_[np.arange(0.0, end, 0.3), end] if end > 0.0 else np.zeros(1)
    px, py = route.contour_at_poses(at(stations), VEHICLE)
    signed = _plain_signed(region, px, py).reshape(px.shape)
    per_pose = signed.min(axis=1)
    if len(stations) < 2:
        j = int(np.argmin(signed[0]))
        return float(per_pose[0]), (float(px[0, j]), float(py[0, j])), 0.0, (px, py)
    bound = (per_pose[:-1] + per_pose[1:] - np.diff(stations)) / 2.0
    order = np.argsort(bound)[:4]
    order = order[bound[order] < per_pose.min()]
    spans = [stations]
    for i in order:
        lo, hi = stations[i], stations[i + 1]
        n = min(200, max(2, math.ceil((hi - lo) / 0.02)))
        spans.append(np.linspace(lo, hi, n + 1))
    fine = np.concatenate(spans)
    fx, fy = route.contour_at_poses(at(fine), VEHICLE)
    s = _plain_signed(region, fx, fy)
    j = int(s.argmin())
    where = float(np.interp(fine[j // fx.shape[1]], cum, idx))
    return float(s[j]), (float(fx.ravel()[j]), float(fy.ravel()[j])), where, (px, py)


def _every_turn(mission: Mission, generator: str, speed: float):  # type: ignore[no-untyped-def]
    """(k, a, heading, turn) of every turn as the route check generates it."""
    import rowpilot.route_check as rc

    m = dataclasses.replace(mission, current=0, completed=0)
    p = HeadlandParams(generator=generator)  # type: ignore[arg-type]
    limits = headland.turn_limits(VEHICLE, speed)
    for k in range(m.pass_count - 1):
        m.current = k
        a, heading = rc._pass_end(m, m.line(k), p)
        try:
            yield m, k, a, heading, turn_after_pass(m, a, heading, p, limits, VEHICLE, speed)
        except ValueError:
            continue


@pytest.mark.parametrize("generator", ["auto", "paper", "smooth"])
def test_the_turns_swept_together_give_each_turns_own_numbers_exactly(generator):
    import rowpilot.route_check as rc

    for name, field in _exact_fields().items():
        mission = Mission.for_run(field)
        sweep = rc._Sweep(dataclasses.replace(mission, current=0, completed=0), VEHICLE)
        poses = [np.asarray(t.poses()) for *_, t in _every_turn(mission, generator, 0.5)]
        got = sweep.many(poses)
        depths = sweep.depths([points for *_, points in got])
        for k, (p, (value, at, where, (px, py)), depth) in enumerate(
            zip(poses, got, depths, strict=True)
        ):
            want, want_at, want_where, (wx, wy) = _plain_sweep(mission.region, p)
            assert (value, at, where) == (want, want_at, want_where), (name, k)
            assert np.array_equal(px, wx) and np.array_equal(py, wy), (name, k)
            plain_depth = float(max(0.0, -_plain_signed(field.main, wx, wy).min()))
            assert depth == plain_depth, (name, k)


def test_the_passes_swept_together_give_each_passs_own_numbers_exactly():
    import rowpilot.route_check as rc

    for name, field in _exact_fields().items():
        mission = Mission.for_run(field)
        m = dataclasses.replace(mission, current=0, completed=0)
        sweep = rc._Sweep(m, VEHICLE)
        runs = []
        for k in range(m.pass_count):
            m.current = k
            line = m.line(k)
            if not line.curved:
                end = rc._pass_end(m, line, HeadlandParams())[0]
                runs.append(rc._PassRun(line, line.start, end, 0.5 * k))
        got = rc._pass_stretches(runs, sweep, 0.3, True)
        for run, stretch in zip(runs, got, strict=True):
            alone, _ = rc._pass_stretch(run.line, run.begin, run.end, run.extra_m, sweep, 0.3, True)
            assert stretch == alone, name


def _eager_choice(m, k, a, heading, speed):  # type: ignore[no-untyped-def]
    """The ``auto`` turn as choose_turn makes it when it builds and measures every type: the
    smooth turn and the spin turn (every place measured), the paper's only when neither fits."""
    from rowpilot.planning import turns
    from rowpilot.planning.turn_choice import generate_turn, turn_clearance

    line, next_line = m.line(k), m.line(k + 1)
    boundary, width = m.boundary_ahead(), m.plan.working_width_m
    limits = headland.turn_limits(VEHICLE, speed)
    built = []
    for kind in ("smooth", "spin", "paper"):
        if kind == "paper" and any(room >= 0.0 for room, *_ in built):
            break
        try:
            if kind == "spin":
                spin, room = turns.best_spin_turn(
                    a, line.heading_rad, line.start, boundary, m.field.main, m.region_edges,
                    width, line.turn, VEHICLE, speed,
                )  # fmt: skip
                built.append((room - 0.1, spin.time_s(speed, VEHICLE), kind, spin))
            else:
                p = HeadlandParams(generator=kind)  # type: ignore[arg-type]
                turn = generate_turn(line, boundary, width, a, heading, p, limits, next_line)
                built.append((turn_clearance(turn, m, VEHICLE), turn.time_s(speed), kind, turn))
        except ValueError:
            continue
    fitting = [b for b in built if b[0] >= 0.0]
    if not fitting:
        return max(built, key=lambda b: b[0])
    return min(fitting, key=lambda b: (b[2] == "paper", b[1]))


@pytest.mark.parametrize("speed", [0.3, 1.0])
def test_the_auto_turn_is_the_one_every_type_built_and_measured_gives(speed):
    seen = set()
    for name, field in _exact_fields().items():
        mission = Mission.for_run(field)
        for m, k, a, heading, turn in _every_turn(mission, "auto", speed):
            if turn.kind == "transit":
                continue
            _room, time, kind, want = _eager_choice(m, k, a, heading, speed)
            seen.add(kind)
            assert turn.kind == kind, (name, k)
            assert turn.time_s(speed) == time, (name, k)
            if kind == "spin":
                assert turn.legged == want, (name, k)
                assert np.array_equal(turn.poses(), want.poses()), (name, k)
            else:
                assert turn.path == want.path and turn.curvature == want.curvature, (name, k)
                assert np.array_equal(turn.poses(), want.poses()), (name, k)
    assert "spin" in seen
