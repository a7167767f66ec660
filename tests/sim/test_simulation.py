"""Headless runs on the simulated platform: acceptance figures, determinism, and safety."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import shapely

from rowpilot.field import build_field
from rowpilot.field.io import load_field
from rowpilot.field.synthetic import FieldLayout, make_field
from rowpilot.gnss_policy import GnssPolicy
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.planning.mission import Mission
from rowpilot.planning.route import grown_region
from rowpilot.route_check import check_route
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import Dropout
from rowpilot.sensors.gnss_sim import default_gnss
from rowpilot.vehicle.hydraulics import WheelModuleFaults

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"


@pytest.fixture(scope="module")
def example():
    return load_field(EXAMPLE)


@pytest.fixture(scope="module")
def roomy():
    """A field with 2 m between each edge pass's middle row and the edge (11.5 m wide): the
    room the paper's spline and the omega turn need beside the edge passes."""
    return build_field(make_field(FieldLayout(width_m=11.5, first_row_offset_m=2.0), "roomy"))


def _assert_acceptance(report: dict) -> None:
    assert not report["stopped_outside_field"]
    assert report["emergency"] == {}
    assert report["passes_completed"] == report["pass_count"]
    for p in report["passes"]:
        lat, head = p["lateral_error_cm"], p["heading_error_rad"]
        assert lat["std"] <= 2.0, p
        assert abs(lat["mean"]) <= 0.5, p
        assert max(-lat["min"], lat["max"]) <= 6.0, p
        assert head["std"] <= 0.015, p
        assert p["true_lateral_error_cm"]["std"] <= 2.5, p
    assert len(report["turns"]) == report["pass_count"] - 1
    for t in report["turns"]:
        assert abs(t["exit_lateral_error_cm"]) <= 2.0, t
        # The truth wanders with the GNSS's correlated error (σ 1.2 cm): within 3σ.
        assert abs(t["true_exit_lateral_error_cm"]) <= 3.5, t


def test_the_example_field_is_driven_whole_turning_on_the_spot_beside_its_edges(example):
    # The outer passes' middle rows 0.72-0.76 m from the edge, as the paper's beds: the spline
    # and the omega do not fit beside them, the route check picks turns on the spot.
    result = Simulation(example, SimConfig(seed=0)).run()
    report = build_report(result)
    _assert_acceptance(report)
    assert report["pass_count"] == 6
    assert [t["type"] for t in report["turns"]] == ["spin"] * 5
    for t in report["turns"]:
        assert t["max_lateral_error_cm"] <= 15.0, t
        # The crabs hold the heading (σ 0.3° heading noise); the turn on the spot tracks none.
        assert t["max_heading_error_rad"] < 0.05, t
    # What was weeded: the hoe lowered ahead of every pass's start works each from the field's
    # edge (the paper's hitch left 1.2 m of each unworked); the run begins standing 5 cm before
    # the first pass's edge until the hoe is down, so that one too. Left: slivers between
    # passes where the tracking errors of two neighbours add up: a few, just over 5 cm wide,
    # 0.05 m² together (of 404 m²).
    cov = report["coverage"]
    assert [p["index"] for p in cov["passes"]] == list(range(6))
    for figs in (cov, cov["true"]):
        assert figs["fraction"] >= 0.99, figs["passes"]
        assert all(p["fraction"] >= 0.99 for p in figs["passes"]), figs["passes"]
        slivers = [g["properties"] for g in figs["gaps"]["features"]]
        assert all(g["width_m"] < 0.07 for g in slivers), slivers
        assert sum(g["area_m2"] for g in slivers) < 0.1, slivers


def test_two_passes_and_a_turn_meet_the_acceptance_figures(roomy):
    result = Simulation(roomy, SimConfig(seed=3, passes=2, generator="paper")).run()
    report = build_report(result)
    _assert_acceptance(report)
    (turn,) = report["turns"]
    # The paper's spline is tighter than the wheels allow: the turn errors are large.
    assert turn["max_lateral_error_cm"] > 5.0 and turn["max_heading_error_rad"] > 0.3
    kinds = [e.kind.value for e in result.events]
    assert kinds.count("headland_path") == 1 and kinds.count("pass_completed") == 2
    assert "mission_complete" in kinds
    assert result.sim_time_s > 2 * 45.0 / 0.3  # two 45 m passes at 0.3 m/s, plus the turn


def test_smooth_turns_follow_far_closer_than_the_paper_spline(roomy):
    paper = build_report(Simulation(roomy, SimConfig(seed=4, passes=2, generator="paper")).run())
    smooth = build_report(Simulation(roomy, SimConfig(seed=4, passes=2, generator="smooth")).run())
    _assert_acceptance(smooth)
    assert (
        smooth["turns"][0]["max_lateral_error_cm"] < 0.6 * paper["turns"][0]["max_lateral_error_cm"]
    )
    assert (
        smooth["turns"][0]["max_heading_error_rad"]
        < 0.3 * paper["turns"][0]["max_heading_error_rad"]
    )


@pytest.mark.parametrize(
    "layout",
    [
        FieldLayout(
            lat_deg=-34.6,
            lon_deg=-58.4,
            bearing_deg=123.0,
            width_m=11.5,
            first_row_offset_m=2.0,
            skew1_deg=15.0,
            skew2_deg=-10.0,
            length_m=30.0,
        ),
        FieldLayout(
            lat_deg=64.1,
            lon_deg=-21.9,
            bearing_deg=271.0,
            width_m=11.5,
            first_row_offset_m=2.0,
            skew2_deg=20.0,
            side=-1,
            length_m=30.0,
        ),
    ],
)
def test_other_fields_any_bearing_and_skewed_headlands(layout):
    field = build_field(make_field(layout, "other"))
    report = build_report(Simulation(field, SimConfig(seed=5, passes=2)).run())
    _assert_acceptance(report)


def test_same_seed_same_run_other_seed_other_run(example):
    def run(seed: int):
        return Simulation(example, SimConfig(seed=seed, passes=1)).run().samples

    a, b, c = run(7), run(7), run(8)
    assert a.x == b.x and a.lateral_error == b.lateral_error and a.behaviour == b.behaviour
    assert a.x != c.x


def test_wrong_first_turn_ends_in_stop_outside_field_not_off_the_field(example):
    assert example.first_turn == "right"
    sim = Simulation(example, SimConfig(seed=1, first_turn="left"))
    result = sim.run()
    assert result.stopped_outside_field
    assert result.passes_completed == 1
    assert sim.speed_mps < 1e-3
    stop = next(e for e in result.events if e.kind.value == "stop_outside_field")
    assert "outside the field and both headlands" in stop.reason
    # Stopped at the boundary, not a stopping distance beyond it: the contour is checked where
    # the robot will be within the time it takes to stop.
    assert "would be within 0.4 s outside" in stop.reason
    # Where StopOutsideField looks: the field and headlands grown by the field's 0.3 m margin.
    assert example.settings.margin_m == 0.3
    region = grown_region(example)
    contour = [shapely.Point(p) for p in sim.pose.transform_all(sim.vehicle.contour)]
    beyond = [region.exterior.distance(p) for p in contour if not region.contains(p)]
    assert max(beyond, default=0.0) < 0.03
    # ... and reaches over the ungrown edge, as far as the margin lets it.
    bare = shapely.union_all([example.main, *example.headlands])
    assert 0.1 < max(bare.exterior.distance(p) for p in contour if not bare.contains(p)) < 0.33


def test_gnss_loss_stops_the_robot_and_a_float_fix_zeroes_the_errors(example, roomy):
    # 2 s without any position: StopOnEmergency after its 1 s timeout.
    gnss = default_gnss(dropouts=(Dropout(60.0, 62.0, FixQuality.NONE),))
    sim = Simulation(example, SimConfig(seed=2, gnss=gnss, passes=1))
    result = sim.run()
    assert "gnss" in result.emergency and not result.mission_complete
    stop_t = next(e.t_s for e in result.events if e.kind.value == "emergency")
    assert 60.9 < stop_t <= 61.1  # 1 s after the last position (epoch 59.9 s)
    # Three seconds of RTK float with the paper's policy (drive on, tests/sim/test_gnss_policy.py
    # has Rowpilot's default, hold): errors set to zero, the run goes on and completes (on a
    # pass with room beside it: see the next test for the edge pass of the example field).
    drive = GnssPolicy("drive")
    gnss = default_gnss(dropouts=(Dropout(60.0, 63.0, FixQuality.RTK_FLOAT),))
    for steer_on in ("gnss", "fused"):
        cfg = SimConfig(seed=2, gnss=gnss, passes=1, gnss_policy=drive, steer_on=steer_on)
        result = Simulation(roomy, cfg).run()
        assert result.mission_complete and result.emergency == {}
        s = result.samples
        during = [i for i, t in enumerate(s.t) if 60.2 < t < 62.9]
        assert all(s.gnss_quality[i] == "rtk_float" for i in during)
        # The float fix scatters by 15 cm, yet the robot does not follow the scatter.
        assert max(abs(s.true_lateral_error[i]) for i in during) < 0.03
        measured = max(abs(s.lateral_error[i]) for i in during)
        if steer_on == "gnss":
            assert measured > 0.05  # measured on each fix, and zeroed for control
        else:
            # The filter believes a float fix as its 15 cm σ deserves: its pose hardly moves.
            assert measured < 0.02
    # Longer than 5 s on float: stopped.
    gnss = default_gnss(dropouts=(Dropout(60.0, 70.0, FixQuality.RTK_FLOAT),))
    result = Simulation(roomy, SimConfig(seed=2, gnss=gnss, passes=1, gnss_policy=drive)).run()
    assert "gnss" in result.emergency


def test_a_float_fix_on_the_edge_pass_is_stopped_by_stop_outside_field(example):
    # On the example field's first pass the robot's side is 0.13-0.15 m over the edge, 0.15 m
    # inside the 0.3 m margin: a float fix scattering by 15 cm puts the measured contour beyond
    # it, and StopOutsideField, working on the measured pose, stops the robot driving on as the
    # paper did while it is still inside (safe, though the robot had not left). Rowpilot's
    # default holds the robot instead, and the run goes on once RTK is back.
    gnss = default_gnss(dropouts=(Dropout(60.0, 63.0, FixQuality.RTK_FLOAT),))
    held = Simulation(example, SimConfig(seed=2, gnss=gnss, passes=1)).run()
    assert held.mission_complete and not held.stopped_outside_field and held.emergency == {}
    drive = GnssPolicy("drive")
    sim = Simulation(example, SimConfig(seed=2, gnss=gnss, passes=1, gnss_policy=drive))
    result = sim.run()
    assert result.stopped_outside_field and not result.mission_complete
    stop = next(e for e in result.events if e.kind.value == "stop_outside_field")
    assert 60.0 < stop.t_s < 63.1
    region = grown_region(example)
    assert all(
        region.contains(shapely.Point(p)) for p in sim.pose.transform_all(sim.vehicle.contour)
    )


def test_a_silent_wheel_module_stops_the_robot(example):
    sim = Simulation(example, SimConfig(seed=2, passes=1))
    robot = sim.robot
    t_fault = None
    engaged_t = None
    while robot.now() < 30.0:
        if t_fault is None and robot.now() >= 20.0:
            robot.modules[2].faults = WheelModuleFaults(silent=True)
            t_fault = robot.now()
        sim.tick()
        if engaged_t is None and sim.navigator.stop_emergency.engaged:
            engaged_t = robot.now()
        robot.advance_period()
    assert t_fault is not None and engaged_t is not None
    assert engaged_t - t_fault <= 0.3
    assert "can" in sim.navigator.stop_emergency.active
    assert sim.speed_mps < 1e-3


def test_terrain_roll_displaces_the_antennas_for_real(example):
    # 5° roll, left side up: the uncorrected 2 m-high antenna reads 17 cm to the right, so
    # the robot drives 17 cm to the left of the path while the GPS says it is on it.
    config = SimConfig(seed=1, passes=1, roll_deg=5.0, roll_compensation=False)
    result = Simulation(example, config).run()
    p = build_report(result)["passes"][0]
    assert abs(p["lateral_error_cm"]["mean"]) < 0.5
    assert p["true_lateral_error_cm"]["mean"] == pytest.approx(
        200.0 * math.sin(math.radians(5.0)), abs=1.0
    )


@pytest.mark.parametrize("speed", [0.3, 0.5])
def test_a_field_with_4_m_headlands_is_driven_whole_with_steep_crabs(speed):
    # The 45° crabs of the turn on the spot reach 4.4 m past the main field: out of a 4 m
    # headland even with a 0.3 m margin. The steep (75°) ones reach 3.6-3.9 m.
    d = make_field(FieldLayout(headland_depth_m=4.0), "shallow").with_settings(
        boundary_margin_m=0.3
    )
    field = build_field(d)
    fit = check_route(Mission.for_run(field), speed_mps=speed)
    turns = [s for s in fit.stretches if s.kind == "turn"]
    assert fit.fits and [s.turn_type for s in turns] == ["spin"] * 5
    assert max(s.depth_m for s in turns) < 4.0
    report = build_report(Simulation(field, SimConfig(seed=1, speed_mps=speed)).run())
    _assert_acceptance(report)
    assert max(t["max_lateral_error_cm"] for t in report["turns"]) <= 15.0
    # At 1.0 m/s the braking distance before the first crab takes it 4.9 m deep: refused.
    fast = check_route(Mission.for_run(field), speed_mps=1.0)
    assert not fast.fits and fast.route_line().startswith("route: does not fit: turn 1 sticks out")


def test_a_field_with_3_6_m_headlands_at_0_5_m_s_backs_up_at_the_edge_pass():
    # At 0.5 m/s the robot brakes 0.42 m past where its hoe is out; beside the edge pass the
    # steep turn on the spot then reaches 3.94 m deep, out of 3.6 m headlands with a 0.3 m
    # margin. Backing up after braking puts it 3.62 m deep.
    d = make_field(FieldLayout(headland_depth_m=3.6), "shallower").with_settings(
        boundary_margin_m=0.3
    )
    field = build_field(d)
    fit = check_route(Mission.for_run(field), speed_mps=0.5)
    turns = [s for s in fit.stretches if s.kind == "turn"]
    assert fit.fits and [s.turn_type for s in turns] == ["reverse"] + ["spin"] * 4
    assert turns[0].depth_m == pytest.approx(3.62, abs=0.01)
    report = build_report(Simulation(field, SimConfig(seed=1, speed_mps=0.5)).run())
    _assert_acceptance(report)
    assert [t["type"] for t in report["turns"]] == ["reverse"] + ["spin"] * 4
    assert max(t["max_lateral_error_cm"] for t in report["turns"]) <= 15.0
    assert max(t["true_max_lateral_error_cm"] for t in report["turns"]) <= 15.0


def test_with_room_beside_the_edge_pass_at_1_m_s_it_shifts_inward_before_the_loop():
    # A 0.5 m margin: the smooth turn's omega still swings 0.6 m out of it beside the edge pass;
    # crabbed 1.05 m inward first, its loop fits, and it is quicker than turning on the spot.
    d = make_field(FieldLayout(), "margin").with_settings(boundary_margin_m=0.5)
    field = build_field(d)
    fit = check_route(Mission.for_run(field), speed_mps=1.0)
    turns = [s for s in fit.stretches if s.kind == "turn"]
    assert fit.fits and [s.turn_type for s in turns] == ["shift"] + ["smooth"] * 3 + ["spin"]
    report = build_report(Simulation(field, SimConfig(seed=2, speed_mps=1.0)).run())
    _assert_acceptance(report)
    assert report["turns"][0]["type"] == "shift"
    assert report["turns"][0]["max_lateral_error_cm"] <= 15.0
    assert report["turns"][0]["true_max_lateral_error_cm"] <= 15.0
