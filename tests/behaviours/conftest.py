"""Shared inputs of the behaviour tests: a field the robot fits on, its mission, and poses and
``Sensed`` values built by hand (the behaviour's whole input)."""

from __future__ import annotations

import functools
import math

from rowpilot.field import build_field
from rowpilot.field.model import Field, polygon_xy
from rowpilot.field.synthetic import FieldLayout, make_field
from rowpilot.geometry import Pose
from rowpilot.planning.mission import Mission, PassLine
from rowpilot.planning.passes import PassPlan, plan_passes
from rowpilot.robot import RemoteControl, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.params import VehicleParams

VEHICLE = VehicleParams()
#: 11.5 m wide, the first row 2 m from the side: six passes of 45 m, 1.5 m apart, first turn
#: right (towards the field), rows at bearing 17°.
LAYOUT = FieldLayout(width_m=11.5, first_row_offset_m=2.0)
#: The hoe's distance behind the robot middle.
HOE_BEHIND_M = -VEHICLE.hoe_x_m


@functools.cache
def field() -> Field:
    return build_field(make_field(LAYOUT))


@functools.cache
def plan() -> PassPlan:
    return plan_passes(field())


def mission(**kw) -> Mission:
    """A fresh mission (it is mutable: ``current`` advances)."""
    return Mission.create(field(), plan(), **kw)


def main_ring() -> list[tuple[float, float]]:
    return [tuple(c) for c in polygon_xy(field().main).tolist()]


def all_rings() -> list[list[tuple[float, float]]]:
    """Main field, then both headlands (what StopOutsideField checks against)."""
    return [main_ring()] + [[tuple(c) for c in polygon_xy(h).tolist()] for h in field().headlands]


def unit(angle: float) -> tuple[float, float]:
    return math.cos(angle), math.sin(angle)


def point_on(line: PassLine, along: float, left: float = 0.0) -> tuple[float, float]:
    """A point ``along`` metres from the pass start and ``left`` metres to its left."""
    ux, uy = unit(line.heading_rad)
    return (line.start[0] + along * ux - left * uy, line.start[1] + along * uy + left * ux)


def middle_pose(line: PassLine, along: float, left: float = 0.0, dheading: float = 0.0) -> Pose:
    """Robot middle at a point of the pass, heading along it turned by ``dheading``."""
    x, y = point_on(line, along, left)
    return Pose(x, y, line.heading_rad + dheading)


def hoe_pose(line: PassLine, along: float, left: float = 0.0, dheading: float = 0.0) -> Pose:
    """The robot-middle pose that puts the hoe (1.40 m behind the middle) at a point of the pass."""
    hx, hy = point_on(line, along, left)
    h = line.heading_rad + dheading
    ux, uy = unit(h)
    return Pose(hx + HOE_BEHIND_M * ux, hy + HOE_BEHIND_M * uy, h)


def along_left(line: PassLine, p: tuple[float, float]) -> tuple[float, float]:
    """A point's distance along the pass from its start and its offset to the left of it."""
    ux, uy = unit(line.heading_rad)
    dx, dy = p[0] - line.start[0], p[1] - line.start[1]
    return dx * ux + dy * uy, ux * dy - uy * dx


LIVE_WHEEL = WheelMeasurement(0.0, 0.0, 0)


def sensed(
    pose: Pose | None,
    t_s: float = 0.0,
    quality: FixQuality = FixQuality.RTK_FIXED,
    *,
    gnss_age_s: float = 0.0,
    wheel_silence_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    remote: RemoteControl | None = None,
    link_age_s: float = 0.0,
    safety_switch: bool = False,
    console_estop: bool = False,
    fused: Pose | None = None,
) -> Sensed:
    """One control tick's perception, healthy unless told otherwise (``fused``: the odometry
    filter's pose; None as without a filter)."""
    return Sensed(
        t_s=t_s,
        pose=pose,
        gnss_quality=quality,
        gnss_age_s=gnss_age_s,
        wheels=tuple(None if s > 0.2 else LIVE_WHEEL for s in wheel_silence_s),
        wheel_silence_s=wheel_silence_s,
        remote=remote or RemoteControl(),
        link_age_s=link_age_s,
        safety_switch=safety_switch,
        console_estop=console_estop,
        fused=fused,
    )
