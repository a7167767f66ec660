"""Driving a turn planned in legs (``planning/legs.py``, built by ``planning/turns.py`` and
``planning/shift_turn.py``) leg by leg: FollowHeadlandPath's follower for the turns only a
four-wheel-steered robot can make.

A drive leg is followed as the paper follows a path (§3.3/§3.4, P controllers with Kc = −2),
except that the heading reference is the leg's held heading rather than the path's direction:
the parallel (crab) part of the steering gets the angle between the two as feed-forward, so a
sideways shift is driven with the heading kept. A drive that backs up runs at most at
``REVERSE_MPS``, its turning part negated (backing up, opposite steering turns the robot the
other way). A spin leg turns the robot on the spot with opposite steering at the virtual wheels'
limit until the heading is reached, slowing over the last 20°. A path leg (the loop of the turn
that shifts before it) is followed as FollowHeadlandPath follows the smooth turn: the heading
along the tangent, the curvature fed forward. Between legs whose steering set-ups or directions
differ the robot stands while its wheels steer, until every measured wheel angle is within
``STEERED_RAD`` of its setpoint: each leg is driven with the steering it was planned with.

With RTK not fixed the errors are zeroed for control (as for every path the robot follows); the
turn on the spot then keeps turning on the measured heading, which is the dual antenna's and is
not zeroed.
"""

from __future__ import annotations

import math

from rowpilot.control.pid import PController
from rowpilot.geometry import Pose, normalize_angle
from rowpilot.geometry.projection import PathProjector
from rowpilot.planning.turns import (
    BRAKE_MPS2,
    REVERSE_MPS,
    Leg,
    LegTurn,
    spin_middle_speed,
    spin_radius_m,
)
from rowpilot.robot import Motion, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.kinematics import DriveCommand, crab_and_turn, wheel_setpoints
from rowpilot.vehicle.params import VehicleParams

#: A wheel counts as steered when within this of its setpoint.
STEERED_RAD = math.radians(3.0)
#: The robot drives on after standing this long for its wheels to steer (a wheel that cannot reach
#: its angle is WheelSpeedControl's and CheckActuator's matter, not a reason to stand for ever).
STEER_TIMEOUT_S = 4.0
#: The turn on the spot is done when the heading is within this of the leg's.
SPIN_DONE_RAD = math.radians(0.5)
#: The turn on the spot slows down linearly over this last part.
_SPIN_SLOW_RAD = math.radians(20.0)
#: ... to this fraction of its speed.
_SPIN_CREEP = 0.15
#: A drive leg that ends in a stand slows down so that it stops there, not a drive lag past it:
#: the speed stays below sqrt(2 · BRAKE_MPS2 · the distance left), and above this creep.
_CREEP_MPS = 0.05


class LegFollower:
    """Follows one spin turn from its first leg to its last."""

    def __init__(
        self,
        turn: LegTurn,
        vehicle: VehicleParams,
        speed_mps: float,
        kc: float,
        max_crab_rad: float,
        max_turn_rad: float,
    ) -> None:
        self.turn = turn
        self.vehicle = vehicle
        self.speed_mps = speed_mps
        self._lat = PController(kc, max_crab_rad)
        self._head = PController(kc, max_turn_rad)
        self.leg = 0
        self._steering = True  # standing while the wheels steer for the current leg
        self._stood_s = 0.0
        self._spun_rad = 0.0  # turned so far on the spot (towards the leg's sweep)
        self._last_heading: float | None = None
        self._projector: PathProjector | None = None
        self._spin_speed = spin_middle_speed(speed_mps, vehicle)
        self._centre: tuple[float, float] | None = None  # where the robot turns on the spot
        self._truth: dict[int, PathProjector] = {}  # per leg, for errors_of
        legs = turn.legs
        #: Per leg, whether the robot stands after it to steer for the next.
        self._stands_after = [
            self._set_up_changes(legs[i], legs[i + 1]) for i in range(len(legs) - 1)
        ] + [False]

    def errors_of(self, x: float, y: float, heading: float) -> tuple[float, float]:
        """The lateral and heading errors a pose (the robot middle) has on the leg being driven,
        as the follower measures its own: on a drive or a path, to that leg's line; turning on
        the spot, from the circle it turns on (heading error 0). For measuring the true pose
        against the plan leg by leg: a turn that backs up runs over its own path, which one
        projection along the whole path cannot follow."""
        leg = self._current()
        if leg.kind == "spin":
            if self._centre is None:
                return 0.0, 0.0
            return math.hypot(x - self._centre[0], y - self._centre[1]) - spin_radius_m(
                self.vehicle
            ), 0.0
        proj = self._truth.get(self.leg)
        if proj is None:
            proj = self._truth[self.leg] = _from_start(leg)
        p = proj.project(x, y, heading)
        if leg.kind == "path":
            return p.lateral_error_m, p.heading_error_rad
        return p.lateral_error_m, normalize_angle(heading - leg.heading_rad)

    def resume_at(self, leg: int, heading: float) -> None:
        """Take the turn up again at ``leg`` (an interrupted run's), the robot heading
        ``heading``: standing first while its wheels steer for the leg; a turn on the spot
        turns what is left of its sweep."""
        self.leg = max(0, min(leg, len(self.turn.legs)))
        self._steering, self._stood_s, self._projector = True, 0.0, None
        self._spun_rad, self._last_heading, self._centre = 0.0, None, None
        if self.done:
            return
        current = self.turn.legs[self.leg]
        if current.kind == "spin":
            sweep = abs(current.sweep_rad)
            left = ((current.heading_rad - heading) * current.sign) % (2.0 * math.pi)
            self._spun_rad = max(0.0, sweep - left) if left <= sweep + SPIN_DONE_RAD else 0.0

    @property
    def done(self) -> bool:
        """Whether the last leg has been driven (the robot then holds the last leg's line)."""
        return self.leg >= len(self.turn.legs)

    def _current(self) -> Leg:
        return self.turn.legs[min(self.leg, len(self.turn.legs) - 1)]

    def _set_up_changes(self, leg: Leg, nxt: Leg) -> bool:
        """Whether the robot stands between the legs: its wheels steer, or it drives the other
        way (it brakes to a stop before it backs up, and after)."""
        v = self.vehicle
        if leg.reverses != nxt.reverses:
            return True
        a = wheel_setpoints(leg.end_command(1.0, v), v).angles_rad
        b = wheel_setpoints(nxt.command(1.0, v), v, a).angles_rad
        return max(abs(x - y) for x, y in zip(a, b, strict=True)) > STEERED_RAD

    def _next_leg(self) -> None:
        self._steering = self._stands_after[min(self.leg, len(self._stands_after) - 1)]
        self.leg += 1
        self._projector = None
        self._spun_rad, self._last_heading, self._centre = 0.0, None, None

    def _steered(self, sensed: Sensed, cmd: DriveCommand) -> bool:
        wheels = sensed.wheels
        if any(w is None for w in wheels) or not wheels:
            return True  # nothing measured to wait for
        measured = tuple(w.angle_rad for w in wheels if w is not None)
        if len(measured) != 4:
            return True
        prev = (measured[0], measured[1], measured[2], measured[3])
        want = wheel_setpoints(cmd, self.vehicle, prev)
        return all(
            abs(normalize_angle(m - s)) <= STEERED_RAD
            for m, s in zip(measured, want.angles_rad, strict=True)
        )

    def step(self, sensed: Sensed, dt_s: float, pose: Pose | None = None) -> Motion:
        """The setpoints for this tick, ``pose`` the one path following steers on (default: the
        receiver's)."""
        if pose is None:
            pose = sensed.pose
        assert pose is not None
        leg = self._current()
        if self._steering and not self.done:
            self._stood_s += dt_s
            steered = self._steered(sensed, leg.command(1.0, self.vehicle))
            if not steered and self._stood_s < STEER_TIMEOUT_S:
                return Motion(leg.command(0.0, self.vehicle))
            self._steering = False
            self._stood_s = 0.0
        if leg.kind == "spin" and not self.done:
            return self._spin(leg, sensed, dt_s, pose)
        return self._drive(leg, sensed, dt_s, pose)

    def _spin(self, leg: Leg, sensed: Sensed, dt_s: float, pose: Pose) -> Motion:
        r0 = spin_radius_m(self.vehicle)
        if self._last_heading is None:
            # Turn about the point beside where the robot stands (not where the plan put it: the
            # next leg takes the robot from wherever it ends onto its line).
            h = pose.heading + leg.sign * 0.5 * math.pi
            self._centre = (pose.x + r0 * math.cos(h), pose.y + r0 * math.sin(h))
        else:
            self._spun_rad += normalize_angle(pose.heading - self._last_heading) * leg.sign
        self._last_heading = pose.heading
        left = abs(leg.sweep_rad) - self._spun_rad  # still to turn
        if left < SPIN_DONE_RAD:
            self._next_leg()
            return self.step(sensed, dt_s, pose)
        scale = min(1.0, _SPIN_CREEP + (1.0 - _SPIN_CREEP) * left / _SPIN_SLOW_RAD)
        cmd = leg.command(self._spin_speed * scale, self.vehicle)
        # How far the middle has strayed from the circle it turns on about the centre. A turn
        # on the spot tracks no heading (it turns until it has turned through its sweep): what is
        # still to turn is no error, and the heading error is 0 (else every turn's largest
        # heading error would read π).
        assert self._centre is not None
        off = math.hypot(pose.x - self._centre[0], pose.y - self._centre[1]) - r0
        return Motion(cmd, off, 0.0)

    def _drive(self, leg: Leg, sensed: Sensed, dt_s: float, pose: Pose) -> Motion:
        if self._projector is None:
            self._projector = _from_start(leg)
        proj = self._projector.project(pose.x, pose.y, pose.heading)
        last = proj.segment == self._projector.segment_count - 1
        seg = self._projector.waypoints
        left = math.dist(seg[-2], seg[-1]) - proj.along_m if last else math.inf
        if not self.done and left <= 0.0:
            self._next_leg()
            if not self.done:
                return self.step(sensed, dt_s, pose)
        back = leg.reverses
        speed = min(self.speed_mps, REVERSE_MPS) if back else self.speed_mps
        if not self.done and self._stands_after[self.leg]:
            speed = min(speed, max(_CREEP_MPS, math.sqrt(2.0 * BRAKE_MPS2 * max(0.0, left))))
        good = sensed.gnss_quality is FixQuality.RTK_FIXED
        if leg.kind == "path":
            # Along a curved path: the heading along its tangent, the curvature fed forward to
            # the opposite steering (as FollowHeadlandPath follows the smooth turn).
            heading_error = proj.heading_error_rad
            k = leg.curvature[min(proj.segment, len(leg.curvature) - 1)]
            crab = self._lat.update(proj.lateral_error_m if good else 0.0, dt_s)
            turn = self._head.update(heading_error if good else 0.0, dt_s)
            turn += math.atan(0.5 * k * self.vehicle.wheelbase_m)
            return Motion(crab_and_turn(speed, crab, turn), proj.lateral_error_m, heading_error)
        heading_error = normalize_angle(pose.heading - leg.heading_rad)
        # The crab angle that runs the middle along the leg with the heading held (backing up:
        # from straight back).
        ff = normalize_angle(proj.path_heading_rad - leg.heading_rad - (math.pi if back else 0.0))
        crab = self._lat.update(proj.lateral_error_m if good else 0.0, dt_s) + ff
        turn = self._head.update(heading_error if good else 0.0, dt_s)
        if back:
            # Backing up, opposite steering turns the robot the other way.
            speed, turn = -speed, -turn
        return Motion(crab_and_turn(speed, crab, turn), proj.lateral_error_m, heading_error)


def _from_start(leg: Leg) -> PathProjector:
    """A projector on a leg's path that begins at its first segment: a leg is begun where it
    starts, and a loop's way back may pass nearer to the start than its first short segment."""
    proj = PathProjector(leg.path)
    proj.last_segment = 0
    return proj
