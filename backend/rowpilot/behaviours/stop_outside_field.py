"""StopOutsideField (paper §3.6): stop when any point of the robot contour lies outside the
main field and outside both headlands, or inside a no-go zone (a pond, a pole).

Rowpilot also checks the contour where the robot will be after ``lookahead_s`` at its present
motion (from the measured wheels), about the time it takes to stop: so the robot stops at the
boundary instead of a stopping distance beyond it.

Once engaged it stays engaged until it is released anew (the operator takes over in manual
mode, where this behaviour is not released, and drives the robot back), so GNSS noise at the
boundary cannot make a stopped robot creep on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rowpilot.behaviours.base import Mover
from rowpilot.events import Event, EventKind
from rowpilot.geometry import Pose
from rowpilot.geometry.polygon import distance_to_ring, first_outside, point_in_ring
from rowpilot.robot import Motion, Sensed
from rowpilot.vehicle.kinematics import STOP, BodyFromWheels
from rowpilot.vehicle.params import VehicleParams

#: About the time from a decision to stop to standing still (a tick, valve delay, drive lag).
LOOKAHEAD_S = 0.4
_STOP = Motion(STOP, engaged=True)
_IDLE = Motion(STOP, engaged=False)


class StopOutsideField(Mover):
    """Zero wheel setpoints once the contour leaves field ∪ headlands."""

    name = "StopOutsideField"

    def __init__(
        self,
        rings: Sequence[Sequence[tuple[float, float]]],
        vehicle: VehicleParams,
        lookahead_s: float = LOOKAHEAD_S,
        exclusions: Sequence[Sequence[tuple[float, float]]] = (),
    ) -> None:
        super().__init__()
        self.rings = [list(r) for r in rings]
        #: No-go zones: a contour point inside one is outside the field.
        self.exclusions = [list(r) for r in exclusions]
        self._contour = vehicle.contour
        self._body = BodyFromWheels(vehicle)
        self.lookahead_s = lookahead_s
        self.engaged = False
        #: The GNSS policy holds the robot on a degraded fix: no contour is judged meanwhile (a
        #: float position scatters by decimetres; the robot stands and cannot leave).
        self.standing_blind = False
        # Every contour point lies within this radius of the robot middle.
        self._radius = max(math.hypot(x, y) for x, y in self._contour)
        self._top_speed = vehicle.max_wheel_speed_mps

    def _clear(self, sensed: Sensed) -> bool:
        """Whether the whole robot, now and ``lookahead_s`` on at top speed, is certainly
        inside: the middle inside one ring, farther from its edge than the contour reaches."""
        pose = sensed.pose
        assert pose is not None
        reach = self._radius + self.lookahead_s * self._top_speed
        return any(
            point_in_ring(pose.x, pose.y, r) and distance_to_ring(pose.x, pose.y, r) > reach
            for r in self.rings
        ) and all(
            not point_in_ring(pose.x, pose.y, z) and distance_to_ring(pose.x, pose.y, z) > reach
            for z in self.exclusions
        )

    def _outside(self, points: Sequence[tuple[float, float]]) -> tuple[float, float] | None:
        """The first contour point outside field ∪ headlands or inside a no-go zone."""
        out = first_outside(points, self.rings)
        if out is None and self.exclusions:
            out = next(
                (q for q in points if any(point_in_ring(q[0], q[1], z) for z in self.exclusions)),
                None,
            )
        return out

    def _ahead(self, sensed: Sensed) -> Pose | None:
        """The pose after ``lookahead_s`` at the motion the wheels measure now."""
        pose = sensed.pose
        wheels = sensed.wheels
        if pose is None or self.lookahead_s <= 0.0 or any(w is None for w in wheels):
            return None
        bv = self._body(
            [w.angle_rad for w in wheels if w is not None],
            [w.speed_mps for w in wheels if w is not None],
        )
        t = self.lookahead_s
        th = pose.heading + 0.5 * bv.yaw_rate_rad_s * t
        c, s = math.cos(th), math.sin(th)
        return Pose(
            pose.x + (c * bv.vx_mps - s * bv.vy_mps) * t,
            pose.y + (s * bv.vx_mps + c * bv.vy_mps) * t,
            pose.heading + bv.yaw_rate_rad_s * t,
        )

    def on_release(self) -> None:
        self.engaged = False

    def step(self, sensed: Sensed) -> Motion:
        """Check the contour; engaged means the robot must stop."""
        if not self.engaged and sensed.pose is not None and self.rings and not self.standing_blind:
            if self._clear(sensed):
                return _IDLE
            out = self._outside(sensed.pose.transform_all(self._contour))
            when = "is"
            if out is None:
                ahead = self._ahead(sensed)
                if ahead is not None:
                    out = self._outside(ahead.transform_all(self._contour))
                    when = f"would be within {self.lookahead_s:.1f} s"
            if out is not None:
                self.engaged = True
                where = (
                    "in a no-go zone"
                    if any(point_in_ring(out[0], out[1], z) for z in self.exclusions)
                    else "outside the field and both headlands"
                )
                self.events.append(
                    Event(
                        sensed.t_s,
                        EventKind.STOP_OUTSIDE_FIELD,
                        f"robot contour point ({out[0]:.2f}, {out[1]:.2f}) {when} {where}",
                        self.name,
                        {"point": [out[0], out[1]], "predicted": when != "is"},
                    )
                )
        return _STOP if self.engaged else _IDLE
