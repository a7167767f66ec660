"""FollowPath (paper §3.3): the hoe follows the current pass with two PI controllers
(Kc = −2, Ki = 0.5): the lateral one gives the parallel (crab) part, the heading one the
opposite (turn) part; δf = crab + turn, δr = crab − turn."""

from __future__ import annotations

import math

import pytest

from rowpilot.behaviours.follow_path import FollowPath, FollowPathParams
from rowpilot.geometry import Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import body_velocity

from .conftest import VEHICLE, along_left, hoe_pose, mission, sensed

DT = 0.1
SPEED = 0.3


def _follow(m=None, dt: float = DT) -> FollowPath:
    b = FollowPath(m or mission(), VEHICLE, dt, SPEED)
    b.set_state(True, False)
    return b


def _pi_first_step(e: float, dt: float = DT) -> float:
    """−2·(e + 0.5·∫e) after one step from a zero integral."""
    return -2.0 * (e + 0.5 * e * dt)


def test_hoe_left_of_the_path_gives_a_right_crab_with_the_pi_value():
    b = _follow()
    m = b.step(sensed(hoe_pose(b.mission.line(0), 10.0, left=0.03)))
    assert m is not None
    assert m.lateral_error_m == pytest.approx(0.03, abs=1e-9)
    assert m.heading_error_rad == pytest.approx(0.0, abs=1e-12)
    crab = _pi_first_step(0.03)
    assert crab == pytest.approx(-0.063)
    assert m.command.speed_mps == SPEED
    assert m.command.front_angle_rad == pytest.approx(crab, abs=1e-9)
    assert m.command.rear_angle_rad == pytest.approx(crab, abs=1e-9)


def test_large_errors_do_not_wind_up_the_integrals():
    p = FollowPathParams()
    b = _follow()
    line = b.mission.line(0)
    e = p.integrate_lateral_within_m + 0.01  # 5 cm: proportional only
    s = sensed(hoe_pose(line, 10.0, left=e))
    outs = [b.step(s).command.front_angle_rad for _ in range(5)]
    assert outs == pytest.approx([-2.0 * e] * 5, abs=1e-9)
    # Back within the band the integral starts from zero.
    m = b.step(sensed(hoe_pose(line, 10.0, left=0.03)))
    assert m.command.front_angle_rad == pytest.approx(_pi_first_step(0.03), abs=1e-9)
    h = p.integrate_heading_within_rad + 0.01
    b2 = _follow()
    s2 = sensed(hoe_pose(line, 10.0, dheading=h))
    turns = [b2.step(s2).command.front_angle_rad for _ in range(3)]
    assert turns == pytest.approx([-2.0 * h] * 3, abs=1e-9)


def test_heading_error_to_the_left_gives_a_right_turn():
    b = _follow()
    m = b.step(sensed(hoe_pose(b.mission.line(0), 10.0, dheading=0.02)))
    assert m.heading_error_rad == pytest.approx(0.02, abs=1e-12)
    assert m.lateral_error_m == pytest.approx(0.0, abs=1e-9)
    turn = _pi_first_step(0.02)
    assert turn < 0.0
    assert m.command.front_angle_rad == pytest.approx(turn, abs=1e-9)
    assert m.command.rear_angle_rad == pytest.approx(-turn, abs=1e-9)


def test_front_and_rear_angles_are_crab_plus_and_minus_turn():
    b = _follow()
    m = b.step(sensed(hoe_pose(b.mission.line(0), 10.0, left=-0.03, dheading=-0.01)))
    assert m.lateral_error_m == pytest.approx(-0.03, abs=1e-9)
    assert m.heading_error_rad == pytest.approx(-0.01, abs=1e-12)
    crab, turn = _pi_first_step(-0.03), _pi_first_step(-0.01)
    assert crab > 0.0 and turn > 0.0  # hoe right of the path, heading right: turn left
    assert m.command.front_angle_rad == pytest.approx(crab + turn, abs=1e-9)
    assert m.command.rear_angle_rad == pytest.approx(crab - turn, abs=1e-9)


def test_integral_accumulates_over_steps():
    b = _follow()
    s = sensed(hoe_pose(b.mission.line(0), 10.0, left=0.03))
    outs = [b.step(s).command.front_angle_rad for _ in range(3)]
    assert outs == pytest.approx([-2.0 * (0.03 + 0.5 * 0.03 * DT * k) for k in (1, 2, 3)])


def test_crab_is_limited_to_30_degrees():
    b = _follow()
    m = b.step(sensed(hoe_pose(b.mission.line(0), 10.0, left=1.0)))
    assert m.command.front_angle_rad == pytest.approx(-math.radians(30.0))
    assert m.command.rear_angle_rad == pytest.approx(-math.radians(30.0))


def test_poor_fix_zeroes_the_errors_but_reports_the_measured_ones():
    b = _follow()
    line = b.mission.line(0)
    b.step(sensed(hoe_pose(line, 10.0, left=0.03, dheading=0.02)))  # fills the integrals
    m = b.step(sensed(hoe_pose(line, 10.0, left=0.30, dheading=0.2), quality=FixQuality.RTK_FLOAT))
    # The command comes from the integral only, which a zero error leaves as it was.
    crab = -2.0 * 0.5 * (0.03 * DT)
    turn = -2.0 * 0.5 * (0.02 * DT)
    assert m.command.front_angle_rad == pytest.approx(crab + turn, abs=1e-12)
    assert m.command.rear_angle_rad == pytest.approx(crab - turn, abs=1e-12)
    assert m.lateral_error_m == pytest.approx(0.30, abs=1e-9)
    assert m.heading_error_rad == pytest.approx(0.2, abs=1e-12)


def test_poor_fix_from_the_start_commands_straight():
    b = _follow()
    m = b.step(sensed(hoe_pose(b.mission.line(0), 10.0, left=0.3), quality=FixQuality.DGPS))
    assert m.command.front_angle_rad == 0.0 and m.command.rear_angle_rad == 0.0
    assert m.lateral_error_m == pytest.approx(0.3, abs=1e-9)


def test_no_pose_no_output():
    assert _follow().step(sensed(None)) is None


def test_projection_reinitialises_when_the_current_pass_changes():
    b = _follow()
    m0 = b.mission.line(0)
    b.step(sensed(hoe_pose(m0, 10.0, left=0.02)))
    assert b.projection.path_heading_rad == pytest.approx(m0.heading_rad)
    b.mission.current = 1
    m1 = b.mission.line(1)
    m = b.step(sensed(hoe_pose(m1, 5.0, left=0.03)))
    assert b.projection.path_heading_rad == pytest.approx(m1.heading_rad)
    assert m.lateral_error_m == pytest.approx(0.03, abs=1e-9)
    assert m.heading_error_rad == pytest.approx(0.0, abs=1e-9)


def test_suppressed_gives_no_output_and_does_not_integrate():
    b = FollowPath(mission(), VEHICLE, DT, SPEED)
    b.set_state(True, True)
    s = sensed(hoe_pose(b.mission.line(0), 10.0, left=0.03, dheading=0.02))
    for _ in range(10):
        assert b.step(s) is None
    assert b.projection is None
    assert b._lat.integral == 0.0 and b._head.integral == 0.0


def test_unsuppress_resets_the_integral():
    b = _follow()
    s = sensed(hoe_pose(b.mission.line(0), 10.0, left=0.03))
    first = b.step(s).command
    for _ in range(20):
        b.step(s)
    assert b.step(s).command.front_angle_rad < first.front_angle_rad - 0.01
    b.set_state(True, True)
    b.set_state(True, False)
    assert b.step(s).command == first


def test_release_resets_the_integral():
    b = _follow()
    s = sensed(hoe_pose(b.mission.line(0), 10.0, left=0.03))
    first = b.step(s).command
    for _ in range(20):
        b.step(s)
    b.set_state(False, False)
    b.set_state(True, False)
    assert b.step(s).command == first


def test_custom_gains():
    b = FollowPath(mission(), VEHICLE, DT, SPEED, FollowPathParams(kc=-1.0, ki=0.0))
    b.set_state(True, False)
    m = b.step(sensed(hoe_pose(b.mission.line(0), 10.0, left=0.05)))
    assert m.command.front_angle_rad == pytest.approx(-0.05, abs=1e-9)


def _closed_loop(start_left: float, start_heading: float, duration_s: float, dt: float):
    """Euler-integrate a slip-free robot driven by FollowPath's commands; hoe errors per tick."""
    b = _follow(dt=dt)
    line = b.mission.line(0)
    pose = hoe_pose(line, 3.0, left=start_left, dheading=start_heading)
    lat, head = [], []
    for k in range(round(duration_s / dt)):
        m = b.step(sensed(pose, t_s=k * dt))
        lat.append(m.lateral_error_m)
        head.append(m.heading_error_rad)
        bv = body_velocity(m.command, VEHICLE)
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        pose = Pose(
            pose.x + (bv.vx_mps * c - bv.vy_mps * s) * dt,
            pose.y + (bv.vx_mps * s + bv.vy_mps * c) * dt,
            pose.heading + bv.yaw_rate_rad_s * dt,
        )
    # Cross-check the reported error against the geometry at the end.
    hoe = pose.transform(VEHICLE.hoe_x_m, VEHICLE.hoe_y_m)
    return lat, head, along_left(line, hoe)


@pytest.mark.parametrize(
    ("start_left", "start_heading"), [(0.20, 0.0), (-0.20, 0.0), (0.20, 0.05), (0.0, -0.05)]
)
def test_closed_loop_converges_from_20_cm_off_the_path(start_left, start_heading):
    dt = 0.05
    lat, head, (along, left_end) = _closed_loop(start_left, start_heading, 30.0, dt)
    assert lat[0] == pytest.approx(start_left, abs=1e-9)
    assert head[0] == pytest.approx(start_heading, abs=1e-9)
    # Within 1 cm before 20 s and from then on.
    last_out = max(k for k, e in enumerate(lat) if abs(e) >= 0.01)
    assert (last_out + 1) * dt < 20.0
    assert max(abs(h) for h in head[last_out + 1 :]) < 0.01
    # Settled at the end of the run, also by the geometry (not only by the reported error).
    assert abs(lat[-1]) < 0.001 and abs(left_end) < 0.001
    assert abs(head[-1]) < 0.001
    assert along == pytest.approx(3.0 + SPEED * 30.0, abs=0.2)  # it drove along the pass


def test_steers_on_the_fused_pose_where_there_is_one():
    line = mission().line(0)
    fix, fused = hoe_pose(line, 10.0, left=0.03), hoe_pose(line, 10.0, left=-0.01)
    m = _follow().step(sensed(fix, fused=fused))
    assert m.lateral_error_m == pytest.approx(-0.01, abs=1e-9)
    assert m.command.front_angle_rad == pytest.approx(_pi_first_step(-0.01), abs=1e-9)
    # Without a filter's pose, the fix; with steer_on="gnss", the fix whatever the filter says.
    assert _follow().step(sensed(fix)).lateral_error_m == pytest.approx(0.03, abs=1e-9)
    paper = FollowPath(mission(), VEHICLE, DT, SPEED, steer_on="gnss")
    paper.set_state(True, False)
    assert paper.step(sensed(fix, fused=fused)).lateral_error_m == pytest.approx(0.03, abs=1e-9)


def test_no_fix_no_output_whatever_the_filter_says():
    line = mission().line(0)
    assert _follow().step(sensed(None, fused=hoe_pose(line, 10.0))) is None
