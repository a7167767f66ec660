"""Simulator tools: put the simulated robot somewhere (a teleport, as in Gazebo), for demos and
for the browser tests of the survey wizard. Refused for a real robot."""

from __future__ import annotations

import math

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel
from pydantic import Field as PydField

from rowpilot.api.deps import Operator, Strict, Sys
from rowpilot.api.errors import errors
from rowpilot.geometry import GeoPoint, Pose, normalize_angle
from rowpilot.live import ControlError

router = APIRouter(prefix="/api/sim", tags=["simulator"])

#: The simulator works in the field's local frame: farther than this from its origin is refused.
MAX_DISTANCE_M = 10_000.0


class SimPlace(Strict):
    """Where to put the simulated robot: its position antenna (above the hoe, the point a survey
    captures) at ``lat``, ``lon``, the robot heading ``heading_rad``."""

    lat: float = PydField(ge=-90.0, le=90.0, description="WGS 84 latitude, degrees")
    lon: float = PydField(ge=-180.0, le=180.0, description="WGS 84 longitude, degrees")
    heading_rad: float = PydField(
        ge=-2.0 * math.pi,
        le=2.0 * math.pi,
        description="field-frame heading: radians counter-clockwise from east",
    )


class SimPlaced(BaseModel):
    """Where the simulated robot now stands."""

    x: float = PydField(description="robot middle, field frame, metres east of the origin")
    y: float = PydField(description="robot middle, field frame, metres north of the origin")
    heading: float = PydField(description="radians CCW from east, in [-π, π)")
    lat: float = PydField(description="the position antenna's latitude, degrees")
    lon: float = PydField(description="the position antenna's longitude, degrees")


@router.post(
    "/place",
    responses=errors(
        400,
        401,
        (409, "not a simulator, or a run is in progress"),
        413,
        (422, "invalid position, or too far from the field's origin for the simulator"),
    ),
)
def place(body: SimPlace, system: Sys, _: Operator) -> SimPlaced:
    """Put the simulated robot's position antenna (above the hoe: the point a survey captures)
    at a position, the robot at a heading (manual mode, no run in progress). The next telemetry
    frames show it there."""
    loop = system.loop
    frame = loop.robot.frame
    x, y = frame.point_to_local(GeoPoint(body.lat, body.lon))
    if not (math.isfinite(x) and math.isfinite(y)) or math.hypot(x, y) > MAX_DISTANCE_M:
        distance = math.hypot(x, y) if math.isfinite(x) and math.isfinite(y) else math.inf
        raise HTTPException(
            422,
            detail=f"({body.lat}, {body.lon}) is {distance:.0f} m from the field's origin: the "
            f"simulator places the robot within {MAX_DISTANCE_M:.0f} m of it",
        )
    heading = normalize_angle(body.heading_rad)
    ax, ay, _z = loop.vehicle.antenna1
    c, s = math.cos(heading), math.sin(heading)
    x, y = x - (c * ax - s * ay), y - (s * ax + c * ay)  # the robot middle
    try:
        loop.place_robot(Pose(x, y, heading))
    except ControlError as exc:
        raise HTTPException(409, detail=str(exc)) from None
    return SimPlaced(x=x, y=y, heading=heading, lat=body.lat, lon=body.lon)
