"""FollowPath (paper §3.3): the hoe, in the middle of the rear hitch, follows the current pass.

The lateral and heading errors of the hoe to the path come from the orthogonal projection of
the pose it steers on (``behaviours/tracking.py``: the fixes fused with the wheels' odometry by
default, each fix with ``steer_on="gnss"``, as the paper did). Two PI controllers (Kc = −2,
Ki = 0.5) turn them into virtual-wheel setpoints: the lateral controller's output is the
parallel (crab) part of the steering and the heading controller's the opposite (turning) part,
δf = u_lat + u_head, δr = u_lat − u_head. While the GPS quality is poor the errors are set to
zero (§3.3).

Resuming a run away from where its work stopped on the pass (``runs.resume.plan_join``),
FollowPath first drives the robot along the pass, the hoe raised (``Decided.hoe_held_up``),
until the hoe is back at that point: on from behind it, slowing down near it; backwards, slowly,
from a little ahead of it, with the same controllers and the speed and both steering parts
negated (a four-wheel-steered robot driven backwards moves sideways and turns the other way for
the same wheel angles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rowpilot.behaviours.base import Mover
from rowpilot.behaviours.tracking import SteerOn, steering_pose, track
from rowpilot.control.pid import PIController
from rowpilot.events import Event, EventKind
from rowpilot.geometry.projection import PathProjector, Projection
from rowpilot.planning.mission import Mission
from rowpilot.robot import Motion, Sensed
from rowpilot.vehicle.kinematics import DriveCommand
from rowpilot.vehicle.params import VehicleParams


@dataclass(frozen=True, slots=True)
class FollowPathParams:
    """FollowPath settings (§3.3).

    Attributes:
        kc: controller gain for both errors.
        ki: integration gain (1/s) for both errors.
        max_crab_rad: limit of the parallel steering part.
        max_turn_rad: limit of the opposite steering part.
        integrate_lateral_within_m, integrate_heading_within_rad: the integrators run only for
            errors below these, so the take-over after a turn (errors of some centimetres) does
            not wind them up into an overshoot.
    """

    kc: float = -2.0
    ki: float = 0.5
    max_crab_rad: float = math.radians(30.0)
    max_turn_rad: float = math.radians(45.0)
    integrate_lateral_within_m: float = 0.04
    integrate_heading_within_rad: float = 0.04


#: Backing up to where the work stopped this slow, and driving on to it no slower ...
JOIN_SPEED_MPS = 0.1
#: ... until the hoe is within this of that point.
JOIN_WITHIN_M = 0.01


class FollowPath(Mover):
    """Pre-planned path following of the hoe."""

    name = "FollowPath"

    def __init__(
        self,
        mission: Mission | None,
        vehicle: VehicleParams,
        dt_s: float,
        speed_mps: float,
        params: FollowPathParams | None = None,
        steer_on: SteerOn = "fused",
    ) -> None:
        super().__init__()
        self.params = p = params or FollowPathParams()
        self.steer_on: SteerOn = steer_on
        self.mission = mission
        self.speed_mps = speed_mps
        self._dt = dt_s
        self._hoe = (vehicle.hoe_x_m, vehicle.hoe_y_m)
        self._lat = PIController(p.kc, p.ki, p.max_crab_rad, p.integrate_lateral_within_m)
        self._head = PIController(p.kc, p.ki, p.max_turn_rad, p.integrate_heading_within_rad)
        self._pass: int | None = None
        self._projector: PathProjector | None = None
        # The last projection; kept while suppressed: the mission reads how far along its pass
        # the hoe was when it left the main field.
        self.projection: Projection | None = None
        #: The robot is held standing (a pause, the hoe going down, the GNSS policy): the
        #: integrals wait, rather than wind up on an error the standing robot cannot remove.
        self.holding = False
        #: Drive along the pass, the hoe raised, until the hoe is this far along it (None: work).
        self.join_at_m: float | None = None

    def _restart(self) -> None:
        self._pass = None
        self._lat.reset()
        self._head.reset()

    def on_release(self) -> None:
        self._restart()

    def on_unsuppress(self) -> None:
        self._restart()  # a new pass after a turn: initialise the projection again

    def step(self, sensed: Sensed) -> Motion | None:
        """Errors of the hoe to the current pass and the resulting setpoints."""
        pose = steering_pose(sensed, self.steer_on)
        if self.suppressed or pose is None or self.mission is None:
            return None
        k = self.mission.current
        if k != self._pass or self._projector is None:
            self._projector = PathProjector(self.mission.line(k).waypoints)
            self._pass = k
        x, y = pose.transform(*self._hoe)
        proj = self._projector.project(x, y, pose.heading)
        self.projection = proj
        dt = 0.0 if self.holding else self._dt
        if self.join_at_m is not None:
            ahead = self.mission.line(k).along_m(x, y) - self.join_at_m
            if ahead > JOIN_WITHIN_M:
                m = track(proj, sensed.gnss_quality, self._lat, self._head, dt, JOIN_SPEED_MPS)
                c = m.command
                back = DriveCommand(-c.speed_mps, -c.front_angle_rad, -c.rear_angle_rad)
                return Motion(back, m.lateral_error_m, m.heading_error_rad)
            if ahead < -JOIN_WITHIN_M:
                v = min(self.speed_mps, max(JOIN_SPEED_MPS, -ahead))  # a second to go, or less
                return track(proj, sensed.gnss_quality, self._lat, self._head, dt, v)
            self.events.append(
                Event(
                    sensed.t_s,
                    EventKind.PERCEPTION,
                    f"back where the work stopped on pass {k + 1} "
                    f"(the hoe {ahead * 100:+.1f} cm from it): lowering the hoe",
                    self.name,
                    {"joined": True, "pass": k, "ahead_m": ahead},
                )
            )
            self.join_at_m = None
            self._lat.reset()
            self._head.reset()
        return track(proj, sensed.gnss_quality, self._lat, self._head, dt, self.speed_mps)
