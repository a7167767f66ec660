"""CheckActuatorInMidField and CheckRowsInViewOfCam (paper §3.6): perception only, from a pose."""

from __future__ import annotations

import pytest

from rowpilot.behaviours.check_actuator import CheckActuatorInMidField
from rowpilot.behaviours.check_rows import CheckRowsInViewOfCam
from rowpilot.geometry.polygon import distance_to_ring, point_in_ring
from rowpilot.sensors.camera import CameraParams

from .conftest import VEHICLE, hoe_pose, main_ring, middle_pose, mission, sensed

FOOTPRINT = CameraParams().footprint()


def _check_actuator() -> CheckActuatorInMidField:
    b = CheckActuatorInMidField(main_ring(), VEHICLE)
    b.set_state(True, False)
    return b


def _hoe(along: float, left: float = 0.0):
    """Sensed with the hoe ``along`` m into the main field on pass 0 (negative: before it)."""
    return sensed(hoe_pose(mission().line(0), along, left))


def test_hoe_pose_helper_puts_the_hoe_where_asked():
    line = mission().line(0)
    pose = hoe_pose(line, 0.5)
    hoe = pose.transform(VEHICLE.hoe_x_m, VEHICLE.hoe_y_m)
    assert point_in_ring(*hoe, main_ring())
    assert distance_to_ring(*hoe, main_ring()) == pytest.approx(0.5, abs=1e-5)
    # ... while the robot middle is 1.40 m further on.
    assert distance_to_ring(pose.x, pose.y, main_ring()) == pytest.approx(1.9, abs=1e-5)


def test_hoe_half_a_metre_inside_is_in_mid_field():
    b = _check_actuator()
    assert b.step(_hoe(0.5)) is True
    assert b.act_in_mid_field is True


def test_hoe_half_a_metre_outside_is_not_in_mid_field_although_the_middle_is_inside():
    b = _check_actuator()
    s = _hoe(-0.5)
    # The robot middle is 0.9 m inside the main field: only the hoe counts.
    assert point_in_ring(s.pose.x, s.pose.y, main_ring())
    assert b.step(s) is False


def test_hoe_at_the_end_of_the_pass_leaves_the_mid_field():
    b = _check_actuator()
    line = mission().line(0)
    length = ((line.end[0] - line.start[0]) ** 2 + (line.end[1] - line.start[1]) ** 2) ** 0.5
    assert b.step(sensed(hoe_pose(line, length - 0.5))) is True
    assert b.step(sensed(hoe_pose(line, length + 0.5))) is False


def test_hysteresis_band_of_5_cm():
    b = _check_actuator()
    assert b.step(_hoe(0.5)) is True
    assert b.step(_hoe(-0.02)) is True  # 2 cm outside after inside: still in
    assert b.step(_hoe(-0.10)) is False  # 10 cm outside: out
    assert b.step(_hoe(0.02)) is False  # 2 cm inside after outside: still out
    assert b.step(_hoe(0.10)) is True  # 10 cm inside: in


def test_starting_within_the_band_reports_not_in_mid_field():
    b = _check_actuator()
    assert b.step(_hoe(0.02)) is False


def test_no_pose_keeps_the_last_value():
    b = _check_actuator()
    assert b.step(_hoe(0.5)) is True
    assert b.step(sensed(None)) is True
    assert b.step(_hoe(-0.5)) is False
    assert b.step(sensed(None)) is False


def test_unrelease_resets_to_false():
    b = _check_actuator()
    assert b.step(_hoe(0.5)) is True
    b.set_state(False, False)
    assert b.act_in_mid_field is False
    b.set_state(True, False)
    # Released again within the band: not in mid field until clearly inside.
    assert b.step(_hoe(0.02)) is False


# --- CheckRowsInViewOfCam -------------------------------------------------------------------


def _check_rows() -> CheckRowsInViewOfCam:
    b = CheckRowsInViewOfCam(main_ring(), FOOTPRINT)
    b.set_state(True, False)
    return b


def test_footprint_is_ahead_of_the_robot_and_wider_far_away():
    near_right, far_right, far_left, near_left = FOOTPRINT
    assert 1.0 < near_right[0] < far_right[0]
    assert far_left[1] > near_left[1] > 0.0 > near_right[1] > far_right[1]


def test_whole_footprint_inside_the_main_field_means_rows_in_view():
    b = _check_rows()
    pose = middle_pose(mission().line(2), 20.0)
    assert b.step(sensed(pose)) is True
    assert b.rows_in_view is True


def test_one_footprint_corner_outside_means_rows_not_in_view():
    b = _check_rows()
    line = mission().line(0)
    assert b.step(sensed(middle_pose(line, 20.0))) is True
    # 0.8 m left of pass 0 (1.2 m from the field side): the far-left corner sticks out.
    pose = middle_pose(line, 20.0, left=0.8)
    corners = pose.transform_all(FOOTPRINT)
    inside = [point_in_ring(x, y, main_ring()) for x, y in corners]
    assert inside == [True, True, False, True]
    assert min(distance_to_ring(x, y, main_ring()) for x, y in corners) > 0.05
    assert b.step(sensed(pose)) is False


def test_footprint_reaching_into_the_headland_means_rows_not_in_view():
    b = _check_rows()
    line = mission().line(2)
    assert b.step(sensed(middle_pose(line, 40.0))) is True
    # Robot middle 3 m before the end: the far corners (3.67 m ahead) are in the headland.
    length = ((line.end[0] - line.start[0]) ** 2 + (line.end[1] - line.start[1]) ** 2) ** 0.5
    assert b.step(sensed(middle_pose(line, length - 3.0))) is False


def test_rows_no_pose_keeps_value_and_unrelease_resets():
    b = _check_rows()
    assert b.step(sensed(middle_pose(mission().line(2), 20.0))) is True
    assert b.step(sensed(None)) is True
    b.set_state(False, False)
    assert b.rows_in_view is False
