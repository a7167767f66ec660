"""CheckActuatorInMidField and CheckRowsInViewOfCam (paper §3.6): perception only, from a pose."""

from __future__ import annotations

import pytest

from rowpilot.behaviours.check_actuator import CheckActuatorInMidField
from rowpilot.behaviours.check_rows import CheckRowsInViewOfCam
from rowpilot.geometry.polygon import distance_to_ring, point_in_ring
from rowpilot.sensors.camera import CameraParams, rows_area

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

#: The area performing row recognition for the field's 0.5 m rows: the footprint cut to the
#: three rows the detector fits and their bands.
AREA = rows_area(CameraParams(), 0.5)


def _check_rows() -> CheckRowsInViewOfCam:
    b = CheckRowsInViewOfCam(main_ring(), AREA)
    b.set_state(True, False)
    return b


def test_footprint_is_ahead_of_the_robot_and_wider_far_away():
    near_right, far_right, far_left, near_left = FOOTPRINT
    assert 1.0 < near_right[0] < far_right[0]
    assert far_left[1] > near_left[1] > 0.0 > near_right[1] > far_right[1]


def test_rows_area_is_the_footprint_cut_to_three_rows_and_their_bands():
    # The footprint is 1.48 m wide at the near border (1.26 m ahead) and 3.8 m at the far one
    # (3.67 m ahead): both wider than the 1.12 m of one spacing and a 6 cm band each side.
    assert FOOTPRINT[0][1] < -0.56 and FOOTPRINT[3][1] > 0.56
    xs = sorted({round(x, 6) for x, _ in AREA})
    ys = sorted({round(y, 6) for _, y in AREA})
    assert xs == pytest.approx([FOOTPRINT[0][0], FOOTPRINT[1][0]])
    assert ys == pytest.approx([-0.56, 0.56])
    assert len(AREA) == 4
    # Counter-clockwise, as the footprint (positive shoelace area: 2.41 m × 1.12 m).
    area = 0.5 * sum(
        x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(AREA, AREA[1:] + AREA[:1], strict=True)
    )
    assert area == pytest.approx((FOOTPRINT[1][0] - FOOTPRINT[0][0]) * 1.12)


def test_footprint_within_a_strip_wider_than_the_near_border_keeps_its_slanted_sides():
    # ±0.9 m: the near border (±0.74 m) is whole, the far one cut: six corners.
    cut = CameraParams().footprint_within(0.9)
    assert len(cut) == 6
    assert FOOTPRINT[0] in cut and FOOTPRINT[3] in cut
    assert max(abs(y) for _, y in cut) == pytest.approx(0.9)


def test_whole_rows_area_inside_the_main_field_means_rows_in_view():
    b = _check_rows()
    pose = middle_pose(mission().line(2), 20.0)
    assert b.step(sensed(pose)) is True
    assert b.rows_in_view is True


def test_rows_in_view_on_an_outer_pass_whose_middle_row_is_075_m_from_the_edge():
    # The paper's beds: the first surveyed row 0.75 m from the edge. The footprint's far corner
    # lies 1.9 m to the side, over the edge; the row area (0.56 m) stays 0.19 m inside it.
    b = _check_rows()
    line = mission().line(0)
    pose = middle_pose(line, 20.0, left=2.0 - 0.75)
    corners = pose.transform_all(FOOTPRINT)
    assert not all(point_in_ring(x, y, main_ring()) for x, y in corners)
    area = pose.transform_all(AREA)
    assert min(distance_to_ring(x, y, main_ring()) for x, y in area) == pytest.approx(0.19)
    assert b.step(sensed(pose)) is True


def test_one_area_corner_outside_means_rows_not_in_view():
    b = _check_rows()
    line = mission().line(0)
    assert b.step(sensed(middle_pose(line, 20.0))) is True
    # 1.6 m left of pass 0 (0.4 m from the field side): the row area's left corners stick out.
    pose = middle_pose(line, 20.0, left=1.6)
    corners = pose.transform_all(AREA)
    inside = [point_in_ring(x, y, main_ring()) for x, y in corners]
    assert inside == [True, True, False, False]
    assert min(distance_to_ring(x, y, main_ring()) for x, y in corners) > 0.05
    assert b.step(sensed(pose)) is False


def test_rows_area_reaching_into_the_headland_means_rows_not_in_view():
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
