"""The spin turn (planning/turns.py): shift sideways, turn about a point beside the middle, shift
onto the next pass — the turn that fits beside a pass surveyed 0.75 m from the field edge."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon, box

from rowpilot.planning import headland, route, turns
from rowpilot.vehicle.kinematics import wheel_setpoints
from rowpilot.vehicle.params import VehicleParams

V = VehicleParams()
# A main field 24 m wide and 50 m long, rows north; headlands 18 m deep at both ends; the edge
# pass 0.75 m from the west edge; a margin of 0.3 m all round.
MAIN = box(0.0, 0.0, 24.0, 50.0)
REGION = box(-0.3, -18.3, 24.3, 68.3)
NORTH = [(-10.0, 50.0), (40.0, 50.0)]
T8 = math.tan(math.radians(8.0))
NORTH_SKEWED = [(-10.0, 50.0 - 10.0 * T8), (40.0, 50.0 + 40.0 * T8)]
MAIN_SKEWED = Polygon([(0.0, 0.0), (24.0, 0.0), (24.0, 50.0 + 24.0 * T8), (0.0, 50.0)])


def _turn(shift: float, boundary=NORTH, speed: float = 0.3, main=MAIN) -> turns.LegTurn:
    return turns.spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), boundary, main, 1.5, "right", V, shift, speed
    )


def test_the_turn_ends_on_the_next_pass_heading_back_beside_where_it_began():
    st = _turn(0.5)
    kinds = [leg.kind for leg in st.legs]
    assert kinds == ["drive", "drive", "spin", "drive", "drive"]
    poses = st.poses()
    assert poses[0, :2] == pytest.approx((0.75, 47.0))
    assert poses[-1, :2] == pytest.approx((2.25, 47.0))  # one working width to the right
    assert poses[-1, 2] == pytest.approx(-math.pi / 2)  # heading back south
    # The drives hold the heading: north until the turn on the spot, south after it.
    spin = st.legs[2]
    assert spin.sign == -1.0 and spin.sweep_rad == pytest.approx(-math.pi)
    assert all(leg.heading_rad == pytest.approx(math.pi / 2) for leg in st.legs[:2])
    assert all(leg.heading_rad == pytest.approx(-math.pi / 2) for leg in st.legs[3:])


def test_the_crab_begins_once_the_hoe_is_out_and_ends_before_the_camera_sees_the_field():
    for speed in (0.3, 1.0):
        st = _turn(0.5, speed=speed)
        crab_start = st.legs[0].path[-1]
        hoe_y = crab_start[1] + V.hoe_x_m  # heading north: the hoe lies behind the middle
        assert hoe_y - 50.0 >= turns.HOE_CLEAR_M + speed**2 / (2 * turns.BRAKE_MPS2) - 1e-9
        (x0, y0), (x1, y1) = st.legs[1].path
        assert math.degrees(math.atan2(x1 - x0, y1 - y0)) == pytest.approx(45.0)  # 45° crab
        # Back on the next pass APPROACH_M out of the main field: the camera's view (1.26 m
        # ahead of the middle) is then still outside it, so Table 1 leaves the robot to
        # FollowHeadlandPath until the crab is done.
        back_on_pass = st.legs[-1].path[0]
        assert back_on_pass[0] == pytest.approx(2.25)
        assert back_on_pass[1] - 50.0 >= turns.APPROACH_M - 1e-9
        if speed == 0.3:  # (at 1.0 m/s the braking distance puts the whole turn deeper)
            assert back_on_pass[1] - 50.0 == pytest.approx(turns.APPROACH_M)
    # Turned on the spot beside the next pass, no crab back: the disc keeps it deep enough.
    st = _turn(1.5 - 2 * turns.spin_radius_m(V))
    assert [leg.kind for leg in st.legs] == ["drive", "drive", "spin", "drive"]
    assert st.legs[-1].path[0][1] - 50.0 > turns.APPROACH_M


@pytest.mark.parametrize("boundary", [NORTH, NORTH_SKEWED], ids=["square", "skewed 8°"])
def test_the_turn_on_the_spot_stays_clear_of_the_main_field(boundary):
    main = MAIN if boundary is NORTH else MAIN_SKEWED
    st = _turn(0.5, boundary, main=main)
    spin = st.legs[2]
    poses = spin.poses(st.legs[1].heading_rad)
    px, py = route.contour_at_poses(poses, V)
    nearest = min(main.distance(Point(x, y)) for x, y in zip(px.ravel(), py.ravel(), strict=True))
    assert nearest >= turns.SPIN_CLEAR_M - 0.01
    # The middle turns on a circle of spin_radius_m about the centre (8.4 cm for 85° virtual).
    r = np.hypot(poses[:, 0] - spin.centre[0], poses[:, 1] - spin.centre[1])
    assert r == pytest.approx(turns.spin_radius_m(V), abs=1e-9)
    assert turns.spin_radius_m(V) == pytest.approx(0.0836, abs=1e-4)


def test_on_the_edge_pass_it_turns_on_the_spot_beside_the_next_pass_and_fits_with_the_margin():
    st, room = turns.best_spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, REGION, 1.5, "right", V
    )
    # Turned on the spot past halfway to the next pass, the disc of the contour (1.76 m about
    # its centre) keeps inside the margin; the pass itself then limits the room:
    # 0.75 + 0.3 − 0.875 m beside the edge pass.
    assert st.shift_m > 0.75
    assert room == pytest.approx(0.175, abs=1e-6)
    on_the_pass = _turn(0.0)
    px, py = route.contour_at_poses(on_the_pass.poses(), V)
    assert route.clearance(REGION, px, py).clearance_m < -0.5  # turned on the edge pass: out
    assert room - route.TRACKING_ALLOWANCE_M["spin"] > 0.0
    # The paper's spline on the same pass reaches 1.47 m beyond it: 0.6 m out of the margin.
    pts = headland.headland_points((0.75, 47.0), math.pi / 2, NORTH, 1.5, "right")
    path = headland.paper_headland_path(pts)
    px, py = route.contour_along(path, V)
    assert route.clearance(REGION, px, py).clearance_m < -0.4


def test_the_wheels_stay_within_their_111_degree_limit_turning_on_the_spot():
    st = _turn(0.5)
    cmd = st.legs[2].command(1.0, V)
    angles = wheel_setpoints(cmd, V, wheel_setpoints(st.legs[1].command(1.0, V), V).angles_rad)
    assert max(abs(a) for a in angles.angles_rad) <= V.max_wheel_angle_rad
    assert max(abs(math.degrees(a)) for a in angles.angles_rad) == pytest.approx(55.1, abs=0.5)


def test_the_turn_is_shallower_and_quicker_than_the_paper_spline():
    st = _turn(0.5)
    _px, py = route.contour_at_poses(st.poses(), V)
    depth = float(py.max()) - 50.0
    pts = headland.headland_points((0.75, 47.0), math.pi / 2, NORTH, 1.5, "right")
    paper = headland.paper_headland_path(pts)
    _ppx, ppy = route.contour_along(paper, V)
    paper_depth = float(ppy.max()) - 50.0
    assert depth < paper_depth - 4.0  # ~4.9 m against ~9.5 m
    paper_time = sum(math.dist(p, q) for p, q in itertools.pairwise(paper)) / 0.3
    assert st.time_s(0.3, V) < paper_time
    # The time counts the drives, the turn on the spot and the stands while the wheels steer.
    spin_time = math.pi / turns.spin_yaw_rate(0.3, V)
    assert st.time_s(0.3, V) > st.length_m / 0.3 + spin_time


def _plain_poses(st: turns.LegTurn) -> np.ndarray:
    """The turn's poses leg by leg: every 0.25 m or a little less along a drive, every 5° about
    the centre on the spot."""
    heading = st.start_heading_rad
    out = []
    for leg in st.legs:
        if leg.kind == "drive":
            xy = np.asarray(leg.path, dtype=float)
            pieces = []
            for p, q in itertools.pairwise(xy):
                n = max(1, math.ceil(float(np.hypot(*(q - p))) / 0.25))
                pieces.append(p + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (q - p))
            pts = np.vstack([*pieces, xy[-1:]])
            poses = np.column_stack([pts, np.full(len(pts), leg.heading_rad)])
        else:
            assert leg.centre is not None
            n = max(2, math.ceil(abs(leg.sweep_rad) / math.radians(5.0)) + 1)
            angles = np.linspace(0.0, leg.sweep_rad, n)
            (cx, cy), (x, y) = leg.centre, leg.path[0]
            x0, y0 = x - cx, y - cy
            c, s = np.cos(angles), np.sin(angles)
            poses = np.column_stack([cx + c * x0 - s * y0, cy + s * x0 + c * y0, heading + angles])
        out.append(poses)
        heading = float(poses[-1, 2])
    return np.vstack(out)


@pytest.mark.parametrize("shift", [0.0, 0.3, 0.5, 1.33])
@pytest.mark.parametrize("boundary", [NORTH, NORTH_SKEWED])
def test_the_poses_worked_out_once_are_the_legs_own_exactly(shift, boundary):
    st = _turn(shift, boundary)
    poses = st.poses()
    assert np.array_equal(poses, _plain_poses(st))
    poses[:] = 0.0  # the caller's copy: the turn's own are untouched
    assert np.array_equal(st.poses(), _plain_poses(st))
    # The time asked for again is the time worked out (cached on the turn's legs).
    assert st.time_s(0.3, V) == st.time_s(0.3, V) > st.length_m / 0.3


def test_a_room_found_without_measuring_is_no_more_than_the_measured_room():
    edges = route.RegionEdges(REGION)
    for x in (0.75, 3.75, 12.75, 21.75):
        for shift in (0.0, 0.33, 0.67, 1.33):
            st = turns.spin_turn(
                (x, 47.0), math.pi / 2, (x, 0.0), NORTH, MAIN, 1.5, "right", V, shift
            )
            px, py = route.contour_at_poses(st.poses(), V)
            floor = turns._room_floor(st, edges, V)
            assert floor <= route.clearance(edges, px, py).clearance_m
    # Between inner passes the floor says roomy; the turn is the one measured, its room at least
    # the floor.
    a, start = (12.75, 47.0), (12.75, 0.0)
    args = (a, math.pi / 2, start, NORTH, MAIN, edges, 1.5, "right", V)
    measured, room = turns.best_spin_turn(*args)
    floored, floor = turns.best_spin_turn(*args, roomy_floor=True)
    assert floored == measured and turns.ROOMY_M <= floor <= room
    # Beside the edge pass it is measured: the same turn, the same room.
    edge = ((0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, edges, 1.5, "right", V)
    assert turns.best_spin_turn(*edge, roomy_floor=True) == turns.best_spin_turn(*edge)


#: The same field with headlands 4 m deep (REGION's ends at −4.3 and 54.3 m, the margin 0.3 m).
SHALLOW = box(-0.3, -4.3, 24.3, 54.3)


def test_in_a_shallow_headland_the_crabs_are_steep_and_the_turn_reaches_3_7_m_deep():
    # 18 m headlands: 45° crabs, 4.4 m past the main field.
    deep, room = turns.best_spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, REGION, 1.5, "right", V
    )
    px, py = route.contour_at_poses(deep.poses(), V)
    assert float(py.max()) - 50.0 == pytest.approx(4.40, abs=0.01)
    (x0, y0), (x1, y1) = deep.legs[1].path
    assert math.degrees(math.atan2(x1 - x0, y1 - y0)) == pytest.approx(45.0)
    # 4 m headlands: the 45° turn would reach 0.1 m beyond the margin; the steep crabs (75°)
    # and the crab back ending 1.5 m out put the contour 3.67 m deep, 0.33 m inside it.
    st = turns.spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, 1.5, "right", V, deep.shift_m
    )
    px, py = route.contour_at_poses(st.poses(), V)
    assert route.clearance(SHALLOW, px, py).clearance_m < route.TRACKING_ALLOWANCE_M["spin"]
    steep, room = turns.best_spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, SHALLOW, 1.5, "right", V
    )
    crab = steep.legs[1].path
    assert math.degrees(
        math.atan2(crab[1][0] - crab[0][0], crab[1][1] - crab[0][1])
    ) == pytest.approx(75.0)
    px, py = route.contour_at_poses(steep.poses(), V)
    assert float(py.max()) - 50.0 == pytest.approx(3.67, abs=0.01)
    assert room - route.TRACKING_ALLOWANCE_M["spin"] > 0.0
    # Still outside the main field: the hoe out before the crab, the turn on the spot's disc
    # clear of it, the crab back over before the rows' area (1.26 m ahead) reaches it.
    assert crab[0][1] + V.hoe_x_m - 50.0 >= turns.HOE_CLEAR_M - 1e-9
    back_on_pass = steep.legs[-1].path[0]
    assert back_on_pass[1] - 50.0 >= turns.STEEP_APPROACH_M - 1e-9
    spin = next(leg for leg in steep.legs if leg.kind == "spin")
    poses = spin.poses(math.pi / 2)
    px, py = route.contour_at_poses(poses, V)
    assert float(py.min()) - 50.0 >= turns.SPIN_CLEAR_M - 0.01


#: The same field with headlands 3.6 m deep (3.9 m with the margin).
SHALLOWER = box(-0.3, -3.9, 24.3, 53.9)


def test_in_a_shallower_headland_at_speed_it_backs_up_after_braking():
    # At 0.5 m/s the robot brakes 0.42 m past where the hoe is out: the steep turn beside the
    # edge pass then reaches 3.94 m deep, 0.06 m short of the 3.9 m headland with its allowance.
    steep = turns.spin_turn(
        (0.75, 47.0),
        math.pi / 2,
        (0.75, 0.0),
        NORTH,
        MAIN,
        1.5,
        "right",
        V,
        0.66,
        0.5,
        crab_angle_rad=turns.STEEP_CRAB_ANGLE_RAD,
        approach_m=turns.STEEP_APPROACH_M,
    )
    _, py = route.contour_at_poses(steep.poses(), V)
    assert float(py.max()) - 50.0 == pytest.approx(3.85, abs=0.01)
    st, room = turns.best_spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, SHALLOWER, 1.5, "right", V, 0.5
    )
    assert st.kind == "reverse" and room - route.TRACKING_ALLOWANCE_M["reverse"] > 0.0
    _, py = route.contour_at_poses(st.poses(), V)
    assert float(py.max()) - 50.0 == pytest.approx(3.62, abs=0.01)
    # It stands where it braked and backs up, the hoe still out, to where the crab puts the turn
    # on the spot just clear of the main field.
    back = st.legs[1]
    assert back.reverses and not st.legs[0].reverses
    brake = 0.5**2 / (2 * turns.BRAKE_MPS2)
    assert back.path[0][1] + V.hoe_x_m - 50.0 == pytest.approx(turns.HOE_CLEAR_M + brake)
    hoe_after = back.path[1][1] + V.hoe_x_m - 50.0
    assert turns.HOE_CLEAR_M - 1e-9 <= hoe_after < turns.HOE_CLEAR_M + brake - 0.2
    spin = next(leg for leg in st.legs if leg.kind == "spin")
    _, py = route.contour_at_poses(spin.poses(math.pi / 2), V)
    assert turns.SPIN_CLEAR_M - 1e-6 <= float(py.min()) - 50.0 < turns.SPIN_CLEAR_M + 0.15
    cmd = back.command(0.5, V)
    assert cmd.speed_mps == -0.5 and cmd.front_angle_rad == pytest.approx(0.0)
    # The back-up counts at REVERSE_MPS in the turn's time.
    forward = sum(leg.length_m for leg in st.legs if not leg.reverses)
    assert st.time_s(0.5, V) > forward / 0.5 + back.length_m / turns.REVERSE_MPS
    # At 0.3 m/s the steep turn fits as it is (braking 0.15 m): no backing up.
    slow, _ = turns.best_spin_turn(
        (0.75, 47.0), math.pi / 2, (0.75, 0.0), NORTH, MAIN, SHALLOWER, 1.5, "right", V, 0.3
    )
    assert slow.kind == "spin" and not any(leg.reverses for leg in slow.legs)
