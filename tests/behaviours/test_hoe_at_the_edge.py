"""The hoe works from the field's edge: lowered ahead of a pass's start when the robot is lined
up with it (``Mission.entry_ahead``, ``Decided.hoe_entering``); the paper lowers it only where
it enters the main field, and the hitch's 4 s travel left the first metre or so of every pass
unworked."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from rowpilot.behaviours.base import Decided
from rowpilot.behaviours.operate_hitch import OperateHitch
from rowpilot.vehicle.kinematics import WheelSetpoints

from .conftest import VEHICLE, mission, point_on, sensed

SETPOINTS = WheelSetpoints((0.0,) * 4, (0.3,) * 4)


def test_the_hitch_goes_down_for_a_hoe_entering_the_field():
    b = OperateHitch(VEHICLE)
    tick = replace(sensed(None), hitch_height_m=VEHICLE.hitch_max_m)
    assert b.step(tick, Decided(SETPOINTS, False, False, False, hoe_entering=True)) == -1
    assert b.target_m == VEHICLE.hitch_min_m
    assert b.step(tick, Decided(SETPOINTS, False, False, False)) == 0  # outside: stays up


@pytest.mark.parametrize(
    ("along", "left", "dheading", "within", "expected"),
    [
        (-1.0, 0.0, 0.0, 1.2, True),  # 1 m before the edge, lined up: lower now
        (-1.0, 0.0, 0.0, 0.8, False),  # not yet: the hitch comes down in time
        (0.1, 0.0, 0.0, 1.2, True),  # just in: until the Check behaviour has it
        (0.5, 0.0, 0.0, 1.2, False),  # well in: CheckActuatorInMidField's
        (-1.0, 0.0, math.radians(30.0), 1.2, False),  # still turning towards the pass
        (-1.0, 0.5, 0.0, 1.2, False),  # beside the pass (over a quarter width off its line)
        (-1.0, 0.3, 0.0, 1.2, True),
    ],
)
def test_the_hoe_is_ahead_of_the_pass_it_is_about_to_begin(along, left, dheading, within, expected):
    m = mission()
    line = m.line(0)
    assert m.entry_ahead(point_on(line, along, left), line.heading_rad + dheading, within) is (
        expected
    )


def test_once_the_pass_is_begun_or_done_nothing_is_ahead():
    m = mission()
    line = m.line(0)
    m.entered_current = True
    assert not m.entry_ahead(point_on(line, -1.0), line.heading_rad, 1.2)
    assert not m.entry_ahead(None, line.heading_rad, 1.2)
