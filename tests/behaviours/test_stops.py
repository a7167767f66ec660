"""StopOutsideField and StopOnEmergency (paper §3.6): zero setpoints, latched, with events."""

from __future__ import annotations

import math

import pytest

from rowpilot.behaviours.stop_on_emergency import EmergencyParams, StopOnEmergency
from rowpilot.behaviours.stop_outside_field import StopOutsideField
from rowpilot.events import EventKind
from rowpilot.geometry.polygon import point_in_ring
from rowpilot.robot import RemoteControl
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import STOP

from .conftest import VEHICLE, all_rings, main_ring, middle_pose, mission, sensed


def _length(line) -> float:
    return math.hypot(line.end[0] - line.start[0], line.end[1] - line.start[1])


# --- StopOutsideField -----------------------------------------------------------------------


def _stop_outside() -> StopOutsideField:
    b = StopOutsideField(all_rings(), VEHICLE)
    b.set_state(True, False)
    return b


def test_inside_the_main_field_not_engaged():
    b = _stop_outside()
    m = b.step(sensed(middle_pose(mission().line(0), 20.0)))
    assert m.engaged is False
    assert m.command == STOP
    assert b.engaged is False
    assert b.take_events() == []


def test_half_width_sticking_out_of_the_side_engages_and_names_the_point():
    b = _stop_outside()
    # Pass 0 lies 2.0 m from the field side on its left. With the middle 1.5 m left of the
    # pass, the middle is inside (0.5 m) but the left side (0.875 m out) is 0.375 m outside.
    pose = middle_pose(mission().line(0), 20.0, left=1.5)
    assert point_in_ring(pose.x, pose.y, main_ring())
    m = b.step(sensed(pose, t_s=3.5))
    assert m.engaged is True
    assert m.command == STOP
    assert b.engaged is True
    events = b.take_events()
    assert [e.kind for e in events] == [EventKind.STOP_OUTSIDE_FIELD]
    e = events[0]
    assert e.t_s == 3.5
    assert e.behaviour == "StopOutsideField"
    # The first contour point outside: the front-left corner.
    fx, fy = pose.transform(VEHICLE.front_x_m, VEHICLE.half_width_m)
    assert e.data["point"] == pytest.approx([fx, fy])
    assert not any(point_in_ring(fx, fy, r) for r in all_rings())


def test_a_no_go_zone_counts_as_outside_the_field():
    line = mission().line(0)
    ahead = middle_pose(line, 20.0)
    # A 2 m square "pole" 2.5 m to the left of the robot middle, inside the main field.
    h = line.heading_rad
    cx, cy = ahead.x - 2.5 * math.sin(h), ahead.y + 2.5 * math.cos(h)
    pole = [(cx - 1, cy - 1), (cx + 1, cy - 1), (cx + 1, cy + 1), (cx - 1, cy + 1)]
    b = StopOutsideField(all_rings(), VEHICLE, exclusions=[pole])
    b.set_state(True, False)
    assert b.step(sensed(ahead)).engaged is False  # 0.6 m clear of its left side
    assert b.take_events() == []
    closer = middle_pose(line, 20.0, left=1.0)
    m = b.step(sensed(closer, t_s=4.0))
    assert m.engaged is True and m.command == STOP
    (event,) = b.take_events()
    assert event.reason.endswith("is in a no-go zone")
    assert point_in_ring(*event.data["point"], pole)


def test_only_just_inside_the_side_not_engaged():
    b = _stop_outside()
    # The middle 1.1 m left of the pass is 0.9 m from the side: its left side 0.025 m inside.
    assert b.step(sensed(middle_pose(mission().line(0), 20.0, left=1.1))).engaged is False


def test_latches_after_the_pose_comes_back_in():
    b = _stop_outside()
    line = mission().line(0)
    assert b.step(sensed(middle_pose(line, 20.0, left=1.5))).engaged is True
    b.take_events()
    for k in range(5):
        assert b.step(sensed(middle_pose(line, 20.0), t_s=1.0 + k)).engaged is True
    assert b.take_events() == []  # one event, not one per tick


def test_a_new_release_resets_the_latch():
    b = _stop_outside()
    line = mission().line(0)
    assert b.step(sensed(middle_pose(line, 20.0, left=1.5))).engaged is True
    b.set_state(False, False)  # manual mode: the operator drives back
    b.set_state(True, False)
    assert b.engaged is False
    assert b.step(sensed(middle_pose(line, 20.0))).engaged is False


def test_released_anew_while_still_outside_engages_again_with_a_new_event():
    b = _stop_outside()
    outside = sensed(middle_pose(mission().line(0), 20.0, left=1.5))
    b.step(outside)
    assert len(b.take_events()) == 1
    b.set_state(False, False)
    b.set_state(True, False)
    assert b.step(outside).engaged is True
    assert [e.kind for e in b.take_events()] == [EventKind.STOP_OUTSIDE_FIELD]


def test_headlands_count_as_field():
    b = _stop_outside()
    line = mission().line(0)
    length = _length(line)
    # Straddling the main field / headland boundary, then wholly in headland 2.
    assert b.step(sensed(middle_pose(line, length))).engaged is False
    assert b.step(sensed(middle_pose(line, length + 8.0))).engaged is False
    # Headland 1 at the start of the pass, driving backwards into it.
    assert b.step(sensed(middle_pose(line, -10.0))).engaged is False
    assert b.take_events() == []


def test_front_past_the_outer_headland_edge_engages():
    b = _stop_outside()
    line = mission().line(0)
    # Headland depth 18 m: the front (1.33 m ahead) of a middle 17.5 m in is 0.83 m beyond.
    assert b.step(sensed(middle_pose(line, _length(line) + 17.5))).engaged is True


def test_no_pose_keeps_state():
    b = _stop_outside()
    assert b.step(sensed(None)).engaged is False
    b.step(sensed(middle_pose(mission().line(0), 20.0, left=1.5)))
    assert b.step(sensed(None)).engaged is True


# --- StopOnEmergency ------------------------------------------------------------------------

POSE = middle_pose(mission().line(0), 20.0)


def _stop(params: EmergencyParams | None = None, autonomous: bool = False) -> StopOnEmergency:
    b = StopOnEmergency(params)
    b.set_state(True, False)
    b.autonomous = autonomous
    return b


def _sources(events) -> list[tuple[EventKind, str]]:
    return [(e.kind, e.data["source"]) for e in events]


def test_healthy_not_engaged():
    b = _stop(autonomous=True)
    m = b.step(sensed(POSE))
    assert m.engaged is False and m.command == STOP
    assert b.engaged is False
    assert b.take_events() == []


@pytest.mark.parametrize(
    ("kw", "source"),
    [
        ({"console_estop": True}, "console"),
        ({"remote": RemoteControl(emergency=True)}, "remote"),
        ({"safety_switch": True}, "safety_switch"),
        ({"link_age_s": 1.5}, "link"),
        ({"wheel_silence_s": (0.0, 0.0, 0.25, 0.0)}, "can"),
    ],
)
def test_each_source_engages_and_latches(kw, source):
    b = _stop()
    m = b.step(sensed(POSE, t_s=2.0, **kw))
    assert m.engaged is True and m.command == STOP
    assert list(b.active) == [source]
    assert _sources(b.take_events()) == [(EventKind.EMERGENCY, source)]
    # The cause goes away: still stopped, no new event.
    assert b.step(sensed(POSE, t_s=2.1)).engaged is True
    assert b.take_events() == []
    # reset with the cause gone clears it.
    assert b.reset(sensed(POSE, t_s=3.0)) == []
    assert b.engaged is False
    events = b.take_events()
    assert _sources(events) == [(EventKind.EMERGENCY_CLEARED, source)]
    assert events[0].t_s == 3.0
    assert b.step(sensed(POSE, t_s=3.1)).engaged is False


def test_link_timeout_boundaries():
    assert _stop().step(sensed(POSE, link_age_s=0.9)).engaged is False
    assert _stop().step(sensed(POSE, link_age_s=1.1)).engaged is True
    # No link supervised: never out of range.
    b = _stop(EmergencyParams(link_timeout_s=None))
    assert b.step(sensed(POSE, link_age_s=1e6)).engaged is False


def test_can_error_after_0_2_s_of_silence_not_at_0_15_s():
    b = _stop()
    assert b.step(sensed(POSE, wheel_silence_s=(0.15, 0.15, 0.15, 0.15))).engaged is False
    m = b.step(sensed(POSE, t_s=0.1, wheel_silence_s=(0.0, 0.21, 0.0, 0.0)))
    assert m.engaged is True
    assert b.active["can"].endswith("wheel module 1 silent")


def test_gnss_timeout_only_in_autonomous_mode():
    manual = _stop(autonomous=False)
    assert manual.step(sensed(None, gnss_age_s=5.0)).engaged is False
    auto = _stop(autonomous=True)
    assert auto.step(sensed(None, gnss_age_s=0.9)).engaged is False
    assert auto.step(sensed(None, t_s=0.2, gnss_age_s=1.1)).engaged is True
    assert list(auto.active) == ["gnss"]


def test_degraded_fix_stops_after_5_s_in_autonomous_mode():
    b = _stop(autonomous=True)
    float_ = FixQuality.RTK_FLOAT
    assert b.step(sensed(POSE, t_s=10.0, quality=float_)).engaged is False
    assert b.step(sensed(POSE, t_s=14.9, quality=float_)).engaged is False
    assert b.step(sensed(POSE, t_s=15.0, quality=float_)).engaged is True
    assert list(b.active) == ["gnss"]


def test_degraded_timer_restarts_on_a_fixed_reading():
    b = _stop(autonomous=True)
    float_ = FixQuality.RTK_FLOAT
    b.step(sensed(POSE, t_s=0.0, quality=float_))
    b.step(sensed(POSE, t_s=4.0, quality=float_))
    b.step(sensed(POSE, t_s=4.5))  # RTK fixed for a moment
    assert b.step(sensed(POSE, t_s=5.0, quality=float_)).engaged is False
    assert b.step(sensed(POSE, t_s=9.9, quality=float_)).engaged is False
    assert b.step(sensed(POSE, t_s=10.0, quality=float_)).engaged is True


def test_degraded_fix_ignored_in_manual_mode_and_timer_starts_when_autonomous():
    b = _stop(autonomous=False)
    dgps = FixQuality.DGPS
    assert b.step(sensed(POSE, t_s=0.0, quality=dgps)).engaged is False
    assert b.step(sensed(POSE, t_s=60.0, quality=dgps)).engaged is False
    b.autonomous = True
    assert b.step(sensed(POSE, t_s=61.0, quality=dgps)).engaged is False
    assert b.step(sensed(POSE, t_s=65.0, quality=dgps)).engaged is False
    assert b.step(sensed(POSE, t_s=66.0, quality=dgps)).engaged is True


def test_degraded_stop_time_is_configurable_and_can_be_off():
    b = _stop(EmergencyParams(gnss_degraded_stop_s=2.0), autonomous=True)
    b.step(sensed(POSE, t_s=0.0, quality=FixQuality.GPS))
    assert b.step(sensed(POSE, t_s=1.9, quality=FixQuality.GPS)).engaged is False
    assert b.step(sensed(POSE, t_s=2.0, quality=FixQuality.GPS)).engaged is True
    never = _stop(EmergencyParams(gnss_degraded_stop_s=None), autonomous=True)
    never.step(sensed(POSE, t_s=0.0, quality=FixQuality.GPS))
    assert never.step(sensed(POSE, t_s=1000.0, quality=FixQuality.GPS)).engaged is False


def test_gnss_source_latches_until_reset_with_a_fixed_position():
    b = _stop(autonomous=True)
    b.step(sensed(None, t_s=0.0, gnss_age_s=2.0))
    assert b.step(sensed(POSE, t_s=1.0)).engaged is True  # position back: still latched
    assert b.reset(sensed(None, t_s=1.5, gnss_age_s=2.5)) == ["gnss"]  # cause still there
    assert b.engaged is True
    assert b.take_events()[-1].kind is EventKind.EMERGENCY  # no clearing event
    assert b.reset(sensed(POSE, t_s=2.0)) == []
    assert b.engaged is False


def test_reset_releases_only_the_sources_whose_cause_is_gone():
    b = _stop()
    b.step(sensed(POSE, t_s=1.0, console_estop=True, safety_switch=True, link_age_s=3.0))
    assert sorted(b.active) == ["console", "link", "safety_switch"]
    b.take_events()
    # The link is back and the console e-stop released; the safety officer still holds.
    still = b.reset(sensed(POSE, t_s=2.0, safety_switch=True))
    assert still == ["safety_switch"]
    assert b.engaged is True
    assert sorted(_sources(b.take_events())) == [
        (EventKind.EMERGENCY_CLEARED, "console"),
        (EventKind.EMERGENCY_CLEARED, "link"),
    ]
    assert b.step(sensed(POSE, t_s=2.1)).engaged is True
    assert b.reset(sensed(POSE, t_s=3.0)) == []
    assert b.step(sensed(POSE, t_s=3.1)).engaged is False


def test_new_cause_while_latched_adds_a_source_and_an_event():
    b = _stop()
    b.step(sensed(POSE, t_s=0.0, console_estop=True))
    b.step(sensed(POSE, t_s=0.1, console_estop=True, remote=RemoteControl(emergency=True)))
    assert _sources(b.take_events()) == [
        (EventKind.EMERGENCY, "console"),
        (EventKind.EMERGENCY, "remote"),
    ]


def test_engage_works_immediately_without_a_tick():
    b = _stop()
    b.engage(7.0, "console", "e-stop from the console")
    assert b.engaged is True
    events = b.take_events()
    assert [(e.t_s, e.kind, e.data["source"]) for e in events] == [
        (7.0, EventKind.EMERGENCY, "console")
    ]
    assert b.step(sensed(POSE, t_s=7.05)).engaged is True
    b.engage(7.1, "console", "pressed again")  # already active: no second event
    assert b.take_events() == []
    assert b.reset(sensed(POSE, t_s=8.0)) == []
    assert b.engaged is False


def test_the_fix_decides_outside_not_the_fused_pose():
    # The safety check works on what the receiver says: a filter's pose inside the field does
    # not hide a fix that puts the robot's side 0.375 m outside it.
    line = mission().line(0)
    out, inside = middle_pose(line, 20.0, left=1.5), middle_pose(line, 20.0)
    b = _stop_outside()
    assert b.step(sensed(out, fused=inside)).engaged is True
    assert _stop_outside().step(sensed(inside, fused=out)).engaged is False
