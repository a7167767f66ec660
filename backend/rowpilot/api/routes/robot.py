"""The robot's geometry for drawing it, and the behaviours with the key to the stored
behaviour bitmask and Table 1."""

from __future__ import annotations

from typing import Literal, cast

from fastapi import APIRouter
from pydantic import BaseModel
from pydantic import Field as PydField

from rowpilot.api.deps import Sys
from rowpilot.supervisor import BEHAVIOURS, TABLE_1
from rowpilot.vehicle.params import WHEELS

router = APIRouter(prefix="/api", tags=["robot"])

XY = tuple[float, float]
WheelName = Literal["front_left", "front_right", "rear_left", "rear_right"]


class RobotWheel(BaseModel):
    """A wheel's steering axis in the vehicle frame."""

    name: WheelName
    x: float
    y: float


class RobotAntenna(BaseModel):
    """A GNSS antenna in the vehicle frame (z above the soil)."""

    name: Literal["antenna1", "antenna2"]
    role: Literal["position", "heading"] = PydField(
        description="antenna 1 gives the position, the pair the heading"
    )
    x: float
    y: float
    z: float


class RobotCamera(BaseModel):
    """The row camera: its mounting and the ground it sees."""

    x: float
    y: float
    height_m: float
    tilt_deg: float = PydField(description="optical axis from the vertical, looking forward")
    footprint: list[XY] = PydField(
        description="ground footprint, counter-clockwise: near right, far right, far left, "
        "near left"
    )


class RobotGeometry(BaseModel):
    """The vehicle for drawing, in the vehicle frame: origin at the robot middle (exactly
    between the four wheels), x forward, y left, metres."""

    contour: list[XY] = PydField(
        description="outline, counter-clockwise: corners and edge middles (the points "
        "StopOutsideField checks)"
    )
    wheels: list[RobotWheel] = PydField(
        description="in the telemetry's wheel order: front left, front right, rear left, rear right"
    )
    wheel_radius_m: float
    wheel_width_m: float
    hoe: XY
    antennas: list[RobotAntenna]
    wheelbase_m: float
    track_m: float
    max_wheel_angle_rad: float
    camera: RobotCamera


class Table1Row(BaseModel):
    """A row of the paper's Table 1; null where the paper leaves a cell blank (any value)."""

    autonomous: int | None
    act_in_mid_field: int | None
    rows_in_view: int | None
    behaviour: str
    released: int
    suppressed: int


class Behaviours(BaseModel):
    """The behaviours in bit order and the key to a sample's ``behaviours`` bitmask."""

    names: list[str] = PydField(description="behaviour i is names[i]")
    bits_per_behaviour: int = PydField(description="2: behaviour i owns bits 2i and 2i + 1")
    released_bit: int = PydField(
        description="offset of the released bit: bit bits_per_behaviour·i + released_bit"
    )
    suppressed_bit: int = PydField(
        description="offset of the suppressed bit: bit bits_per_behaviour·i + suppressed_bit"
    )
    table_1: list[Table1Row]


@router.get("/robot")
def robot(system: Sys) -> RobotGeometry:
    """The vehicle's geometry in the vehicle frame (x forward, y left, metres)."""
    v = system.loop.vehicle
    cam = system.loop.camera
    a1, a2 = v.antenna1, v.antenna2
    return RobotGeometry(
        contour=list(v.contour),
        wheels=[
            RobotWheel(name=cast(WheelName, name), x=x, y=y)
            for name, (x, y) in zip(WHEELS, v.wheel_positions, strict=True)
        ],
        wheel_radius_m=v.wheel_radius_m,
        wheel_width_m=v.wheel_width_m,
        hoe=(v.hoe_x_m, v.hoe_y_m),
        antennas=[
            RobotAntenna(name="antenna1", role="position", x=a1[0], y=a1[1], z=a1[2]),
            RobotAntenna(name="antenna2", role="heading", x=a2[0], y=a2[1], z=a2[2]),
        ],
        wheelbase_m=v.wheelbase_m,
        track_m=v.track_m,
        max_wheel_angle_rad=v.max_wheel_angle_rad,
        camera=RobotCamera(
            x=cam.x_m,
            y=cam.y_m,
            height_m=cam.height_m,
            tilt_deg=cam.tilt_deg,
            footprint=list(cam.footprint()),
        ),
    )


@router.get("/behaviours")
def behaviours() -> Behaviours:
    """The behaviours in the order of a sample's ``behaviours`` bitmask, the bit convention,
    and Table 1 (which behaviour is released and suppressed under which perception)."""
    return Behaviours(
        names=list(BEHAVIOURS),
        bits_per_behaviour=2,
        released_bit=0,
        suppressed_bit=1,
        table_1=[
            Table1Row(
                autonomous=r.autonomous,
                act_in_mid_field=r.act_in_mid_field,
                rows_in_view=r.rows_in_view,
                behaviour=r.behaviour,
                released=r.released,
                suppressed=r.suppressed,
            )
            for r in TABLE_1
        ],
    )
