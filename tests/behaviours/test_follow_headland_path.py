"""FollowHeadlandPath (paper §3.4): while suppressed it tracks its distance to the headland and
generates the turn 3 m before it; released and not suppressed it follows the turn with two P
controllers (Kc = −2)."""

from __future__ import annotations

import itertools
import math

import pytest

from rowpilot.behaviours.follow_headland_path import FollowHeadlandPath, HeadlandParams
from rowpilot.events import EventKind
from rowpilot.geometry import Pose
from rowpilot.planning.mission import PassLine
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import STOP

from .conftest import VEHICLE, along_left, middle_pose, mission, sensed

DT = 0.1
SPEED = 0.3
STEP_M = SPEED * DT  # 3 cm per tick


def _length(line: PassLine) -> float:
    return math.hypot(line.end[0] - line.start[0], line.end[1] - line.start[1])


def _heading(p: tuple[float, float], q: tuple[float, float]) -> float:
    return math.atan2(q[1] - p[1], q[0] - p[0])


def _angle_diff(a: float, b: float) -> float:
    return (a - b + math.pi) % (2.0 * math.pi) - math.pi


def _behaviour(m=None, **params) -> FollowHeadlandPath:
    params.setdefault("generator", "paper")  # these tests are about the paper's turn (§3.4)
    b = FollowHeadlandPath(m or mission(), VEHICLE, DT, SPEED, HeadlandParams(**params))
    b.set_state(True, True)  # released, suppressed: the hoe is in the main field
    return b


def _drive(
    b: FollowHeadlandPath,
    line: PassLine,
    start: float,
    stop: float,
    left: float = 0.0,
    dheading: float = 0.0,
) -> float | None:
    """Step the robot middle along the pass from ``start`` to ``stop`` (m from the pass start),
    STEP_M a tick, until a path appears; returns where it appeared, None if it did not."""
    n = round((stop - start) / STEP_M)
    for k in range(n + 1):
        s = start + k * STEP_M
        out = b.step(sensed(middle_pose(line, s, left, dheading), t_s=k * DT))
        assert out is None  # suppressed: nothing transmitted
        if b.path is not None:
            return s
    return None


def _generated(**params) -> tuple[FollowHeadlandPath, PassLine, float]:
    b = _behaviour(**params)
    line = b.mission.line(0)
    at = _drive(b, line, _length(line) - 7.0, _length(line) - 2.0)
    assert at is not None
    return b, line, at


def test_no_path_while_more_than_3_m_from_the_headland():
    b = _behaviour()
    line = b.mission.line(0)
    length = _length(line)
    assert _drive(b, line, length - 10.0, length - 3.05) is None
    assert b.path is None and b.points is None
    assert b.distance_m == pytest.approx(3.05, abs=STEP_M)
    assert b.take_events() == []


def test_path_appears_within_3_m_with_159_points_from_the_middle_to_the_next_pass():
    b = _behaviour()
    line = b.mission.line(0)
    length = _length(line)
    at = _drive(b, line, length - 7.0, length - 2.0)
    assert at is not None
    assert length - 3.0 < at <= length - 3.0 + STEP_M + 1e-9
    assert b.distance_m == pytest.approx(length - at, abs=1e-6)
    assert b.distance_m < 3.0
    path = b.path
    assert len(path) == 159  # a, 157 B-spline points, d
    a = middle_pose(line, at)
    assert path[0] == pytest.approx((a.x, a.y), abs=1e-12)
    # d: one working width to the turn side, which for pass 0 is the mission's right.
    assert line.turn == "right"
    along, left = along_left(line, path[-1])
    assert along == pytest.approx(at, abs=1e-9)
    assert left == pytest.approx(-b.mission.plan.working_width_m, abs=1e-9)
    # ... which is on the next pass line.
    assert along_left(b.mission.line(1), path[-1])[1] == pytest.approx(0.0, abs=1e-6)


def test_the_path_turns_through_the_headland_and_comes_back():
    b, line, _ = _generated()
    alongs = [along_left(line, p)[0] for p in b.path]
    length = _length(line)
    # The deepest point: between b and c, 6.5 to 8 m past the boundary.
    assert length + 6.5 < max(alongs) < length + 8.0
    # It ends heading back along the next pass.
    back = _heading(b.path[-2], b.path[-1])
    assert abs(_angle_diff(back, b.mission.line(1).heading_rad)) < 0.01


def test_headland_path_event_with_points_a_to_f():
    b, line, _ = _generated()
    events = b.take_events()
    assert [e.kind for e in events] == [EventKind.HEADLAND_PATH]
    data = events[0].data
    assert sorted(data["points"]) == ["a", "b", "c", "d", "e", "f"]
    pts = data["points"]
    assert pts["a"] == pytest.approx(list(b.path[0]))
    assert pts["d"] == pytest.approx(list(b.path[-1]))
    length = _length(line)
    # b 6.5 m past the boundary along the pass, c 1.5 m beyond; e and f the same on pass 1.
    assert along_left(line, pts["b"]) == pytest.approx((length + 6.5, 0.0), abs=1e-6)
    assert along_left(line, pts["c"]) == pytest.approx((length + 8.0, 0.0), abs=1e-6)
    for k, depth in (("e", 6.5), ("f", 8.0)):
        along, left = along_left(line, pts[k])
        assert left == pytest.approx(-1.5, abs=1e-6)
        assert along == pytest.approx(length + depth, abs=1e-3)  # square headland edge
    assert data["turn"] == "right"
    assert data["pass"] == 0
    assert data["generator"] == "paper"
    assert len(data["path"]) == 159
    assert b.generation == 1


def test_heading_comes_from_the_last_3_m_driven_not_from_the_gnss_heading():
    b = _behaviour()
    line = b.mission.line(0)
    length = _length(line)
    # A constant 10 cm lateral offset and a GNSS heading 0.1 rad off the pass.
    at = _drive(b, line, length - 7.0, length - 2.0, left=0.10, dheading=0.1)
    assert at is not None
    a, b_pt = b.path[0], b.points.b
    assert abs(_angle_diff(_heading(a, b_pt), line.heading_rad)) < 0.01
    # The distance is measured along the driven direction too.
    assert b.distance_m == pytest.approx(length - at, abs=0.01)
    # The turn ends one working width right of the driven line: 1.4 m right of the pass.
    assert along_left(line, b.path[-1])[1] == pytest.approx(0.10 - 1.5, abs=0.01)


def test_without_3_m_of_history_the_gnss_heading_is_used():
    b = _behaviour()
    line = b.mission.line(0)
    # Released right before the headland: one position, so the heading is the GNSS one.
    b.step(sensed(middle_pose(line, _length(line) - 2.5, dheading=0.1)))
    assert b.path is not None
    assert _angle_diff(_heading(b.path[0], b.points.b), line.heading_rad) == pytest.approx(
        0.1, abs=1e-9
    )


def test_suppressed_again_on_entering_the_main_field_clears_the_path():
    b, line, at = _generated()
    b.set_state(True, False)  # the hoe left the main field: follow the turn
    assert b.step(sensed(middle_pose(line, at + 0.3))) is not None
    assert b.path is not None
    b.set_state(True, True)  # the hoe entered the main field of the next pass
    assert b.path is None and b.points is None and b.projection is None
    assert b.distance_m is None


def test_next_turn_is_generated_for_the_next_pass_with_its_own_turn():
    b, _, _ = _generated()
    b.set_state(True, False)
    b.set_state(True, True)
    b.mission.current = 1
    b.take_events()
    line1 = b.mission.line(1)
    assert line1.turn == "left"
    length1 = _length(line1)
    at1 = _drive(b, line1, length1 - 7.0, length1 - 2.0)
    assert at1 is not None and length1 - 3.0 < at1 <= length1 - 3.0 + STEP_M + 1e-9
    along, left = along_left(line1, b.path[-1])
    assert along == pytest.approx(at1, abs=1e-9)
    assert left == pytest.approx(1.5, abs=1e-9)  # to the left this time
    assert along_left(b.mission.line(2), b.path[-1])[1] == pytest.approx(0.0, abs=1e-6)
    assert b.take_events()[0].data["turn"] == "left"
    assert b.generation == 2


def test_no_second_path_while_one_exists():
    b, line, at = _generated()
    b.take_events()
    first = list(b.path)
    _drive(b, line, at + STEP_M, at + 1.0)
    assert b.path == first
    assert b.take_events() == []


def _on_first_segment(b: FollowHeadlandPath, ahead: float, left: float, dheading: float) -> Pose:
    (ax, ay), q = b.path[0], b.path[1]
    h = _heading((ax, ay), q)
    ux, uy = math.cos(h), math.sin(h)
    return Pose(ax + ahead * ux - left * uy, ay + ahead * uy + left * ux, h + dheading)


def test_unsuppressed_follows_with_p_controllers_no_integral():
    b, _, _ = _generated()
    b.set_state(True, False)
    s = sensed(_on_first_segment(b, 0.3, 0.05, 0.02))
    m1, m2 = b.step(s), b.step(s)
    assert m1 == m2  # the same error twice: the same output (no integral)
    assert m1.lateral_error_m == pytest.approx(0.05, abs=1e-9)
    assert m1.heading_error_rad == pytest.approx(0.02, abs=1e-9)
    crab, turn = -2.0 * 0.05, -2.0 * 0.02
    assert m1.command.speed_mps == SPEED
    assert m1.command.front_angle_rad == pytest.approx(crab + turn, abs=1e-9)
    assert m1.command.rear_angle_rad == pytest.approx(crab - turn, abs=1e-9)
    assert b.projection.segment == 0


def test_unsuppressed_poor_fix_zeroes_the_errors():
    b, _, _ = _generated()
    b.set_state(True, False)
    m = b.step(sensed(_on_first_segment(b, 0.3, 0.2, 0.1), quality=FixQuality.RTK_FLOAT))
    assert m.command.front_angle_rad == 0.0 and m.command.rear_angle_rad == 0.0
    assert m.command.speed_mps == SPEED
    assert m.lateral_error_m == pytest.approx(0.2, abs=1e-9)


def test_unsuppressed_limits_the_steering_parts():
    b, _, _ = _generated()
    b.set_state(True, False)
    m = b.step(sensed(_on_first_segment(b, 0.3, 2.0, 0.0)))
    # crab −4 rad clamped to −45°.
    assert m.command.front_angle_rad == pytest.approx(-math.radians(45.0))
    assert m.command.rear_angle_rad == pytest.approx(-math.radians(45.0))


def test_unsuppressed_without_a_path_stops_and_says_why_once():
    b = FollowHeadlandPath(mission(), VEHICLE, DT, SPEED)
    b.set_state(True, False)
    s = sensed(middle_pose(b.mission.line(0), 20.0), t_s=4.0)
    m = b.step(s)
    assert m is not None and m.command == STOP and m.command.speed_mps == 0.0
    events = b.take_events()
    assert [(e.kind, e.t_s) for e in events] == [(EventKind.MODE, 4.0)]
    assert "no headland path" in events[0].reason
    assert b.step(s).command == STOP
    assert b.take_events() == []


def test_unsuppressed_after_the_mission_says_mission_complete():
    m = mission()
    m.completed = m.pass_count
    b = FollowHeadlandPath(m, VEHICLE, DT, SPEED)
    b.set_state(True, False)
    assert b.step(sensed(middle_pose(m.line(5), 10.0))).command == STOP
    assert "mission complete" in b.take_events()[0].reason


def test_no_pose_no_output():
    b, _, _ = _generated()
    b.set_state(True, False)
    assert b.step(sensed(None)) is None


def test_mission_without_a_next_pass_generates_no_path():
    b = _behaviour(m=mission(pass_count=1))
    assert not b.mission.has_next
    line = b.mission.line(0)
    assert _drive(b, line, _length(line) - 7.0, _length(line) - 0.5) is None
    assert b.path is None
    assert b.take_events() == []


def test_smooth_generator_starts_on_the_pass_and_ends_on_the_next_one():
    b = _behaviour(generator="smooth")
    line = b.mission.line(0)
    length = _length(line)
    # 4 cm left of the pass with a slightly wrong GNSS heading.
    at = _drive(b, line, length - 7.0, length - 2.0, left=0.04, dheading=0.02)
    assert at is not None
    path = b.path
    along0, left0 = along_left(line, path[0])
    assert left0 == pytest.approx(0.0, abs=1e-9)  # the foot of the robot middle
    assert along0 == pytest.approx(at, abs=1e-6)
    assert abs(along_left(b.mission.line(1), path[-1])[1]) < 1e-3
    assert along_left(line, path[-1])[0] == pytest.approx(at, abs=1e-3)
    assert max(math.dist(p, q) for p, q in itertools.pairwise(path)) < 0.0501
    # It stays within the paper's depth (c and f, 8 m past the boundary).
    assert max(along_left(line, p)[0] for p in path) < length + 8.0
    events = b.take_events()
    assert [e.kind for e in events] == [EventKind.HEADLAND_PATH]
    assert events[0].data["generator"] == "smooth"


def test_smooth_generator_feeds_the_curvature_forward_in_the_turn():
    b = _behaviour(generator="smooth")
    line = b.mission.line(0)
    _drive(b, line, _length(line) - 7.0, _length(line) - 2.0)
    b.set_state(True, False)
    path = b.path
    # The deepest point of the turn: the middle of the arc, turning right.
    i = max(range(len(path)), key=lambda j: along_left(line, path[j])[0])
    h = _heading(path[i], path[i + 1])
    m = b.step(sensed(Pose(*path[i], h)))
    assert abs(m.lateral_error_m) < 1e-9 and abs(m.heading_error_rad) < 1e-9
    # No error, yet opposite steering to the right: δf = −δr < 0.
    assert m.command.front_angle_rad < -0.2
    assert m.command.rear_angle_rad == pytest.approx(-m.command.front_angle_rad, abs=1e-9)
