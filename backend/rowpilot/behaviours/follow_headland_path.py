"""FollowHeadlandPath (paper §3.4): generates the turn at the headland by itself and lets the
robot middle follow it.

While suppressed (the hoe still in the main field) it keeps track of its distance to the
headland along its heading, the heading taken from the positions of the last 3 driven metres;
when the robot middle is less than 3 m from the headland it generates the headland path from
points a–f. Released and not suppressed it follows that path with two P controllers
(Kc = −2): lateral error to the parallel steering part, heading error to the opposite part.
It is initialised when it becomes suppressed on entering the main field.

The turn is generated and chosen by the deliberate layer (``planning/turn_choice.py``: the
paper's spline, the smooth turn, and the turns planned in legs this robot can drive), which the
route check runs for every turn before the start: the behaviour generates it as that plans it,
and follows it — a path with the P controllers (and the smooth turn's curvature fed forward), a
turn planned in legs leg by leg (``behaviours/manoeuvre.py``). At the end of a curved pass the
heading of the last 3 m still decides when the turn is generated.

Transmitted without a path after its turn was forgotten on a suppression that came before the
hoe reached the next pass (RowsInViewOfCam on and off again in the headland: the camera's view
can leave a curved field's main field on the outside of a bend), it leads the robot onto the
pass it turned to rather than standing still there.
"""

from __future__ import annotations

import math
from collections import deque

from rowpilot.behaviours.base import Mover
from rowpilot.behaviours.manoeuvre import LegFollower
from rowpilot.behaviours.tracking import SteerOn, steering_pose, track
from rowpilot.control.pid import PController
from rowpilot.events import Event, EventKind
from rowpilot.geometry import Pose, normalize_angle
from rowpilot.geometry.projection import PathProjector, Projection
from rowpilot.planning import headland
from rowpilot.planning.mission import Mission
from rowpilot.planning.turn_choice import (
    AUTO_MAX_TRACKING_M,
    Generator,
    HeadlandParams,
    HeadlandTurn,
    choose_turn,
    generate_turn,
    ideal_turn_start,
    turn_after_pass,
    turn_clearance,
)
from rowpilot.robot import Motion, Sensed
from rowpilot.vehicle.kinematics import STOP
from rowpilot.vehicle.params import VehicleParams

# The turn's generation and choice live in the deliberate layer (planning/turn_choice.py); these
# names are the behaviour's settings and what it generates, importable with it too.
__all__ = [
    "AUTO_MAX_TRACKING_M",
    "FollowHeadlandPath",
    "Generator",
    "HeadlandParams",
    "HeadlandTurn",
    "choose_turn",
    "generate_turn",
    "ideal_turn_start",
    "turn_after_pass",
    "turn_clearance",
]


class FollowHeadlandPath(Mover):
    """Headland turn generation and following."""

    name = "FollowHeadlandPath"

    def __init__(
        self,
        mission: Mission | None,
        vehicle: VehicleParams,
        dt_s: float,
        speed_mps: float,
        params: HeadlandParams | None = None,
        steer_on: SteerOn = "fused",
    ) -> None:
        super().__init__()
        self.params = p = params or HeadlandParams()
        self.steer_on: SteerOn = steer_on
        self.mission = mission
        self.vehicle = vehicle
        self.speed_mps = speed_mps
        self._dt = dt_s
        self._lat = PController(p.kc, p.max_crab_rad)
        self._head = PController(p.kc, p.max_turn_rad)
        self._limits = headland.turn_limits(vehicle, speed_mps)
        self._history: deque[tuple[float, float]] = deque()
        self._driven_m = 0.0
        self.path: list[tuple[float, float]] | None = None
        self.points: headland.HeadlandPoints | None = None
        self.distance_m: float | None = None
        self._curvature: list[float] = []
        self._projector: PathProjector | None = None
        self.projection: Projection | None = None
        self._idle_reported = False
        self.generation = 0  # headland paths generated so far
        self._turned_to: int | None = None  # the pass the last generated turn leads to
        self._follower: LegFollower | None = None  # a spin turn's, leg by leg
        # A resumed run's turn to take up: point a, the heading there, the leg, the robot's
        # heading (``resume_turn``).
        self._resume: tuple[tuple[float, float], float, int | None, float] | None = None
        #: The last generated turn.
        self.turn: HeadlandTurn | None = None

    def initialise(self) -> None:
        """Forget the last turn and the heading history."""
        self._history.clear()
        self._driven_m = 0.0
        self.path = None
        self.points = None
        self.distance_m = None
        self._projector = None
        self._follower = None
        self.projection = None
        self._idle_reported = False

    def on_suppress(self) -> None:
        self.initialise()  # §3.4: initialised when suppressed on entering the main field

    def on_release(self) -> None:
        self.initialise()

    def _track(self, x: float, y: float) -> None:
        h = self._history
        if h and math.hypot(x - h[-1][0], y - h[-1][1]) < 0.02:
            return
        if h:
            self._driven_m += math.hypot(x - h[-1][0], y - h[-1][1])
        h.append((x, y))
        while len(h) > 2 and math.hypot(x - h[1][0], y - h[1][1]) >= self.params.heading_history_m:
            h.popleft()

    def _heading(self, fallback: float) -> float:
        h = self._history
        if len(h) < 2 or math.hypot(h[-1][0] - h[0][0], h[-1][1] - h[0][1]) < 1.0:
            return fallback
        return math.atan2(h[-1][1] - h[0][1], h[-1][0] - h[0][0])

    def _generate(
        self, mission: Mission, t_s: float, a: tuple[float, float], heading: float
    ) -> None:
        p = self.params
        line = mission.line(mission.current)
        transit = mission.transit_after(mission.current)
        turn = turn_after_pass(mission, a, heading, p, self._limits, self.vehicle, self.speed_mps)
        path = turn.path
        curv = turn.curvature
        self._curvature = [curv[0], *curv, curv[-1]] if curv else []
        self.generation += 1
        self._turned_to = line.index + 1
        self.points = pts = turn.points
        self.path = path
        self.turn = turn
        if turn.legged is not None:
            self._follower = LegFollower(
                turn.legged, self.vehicle, self.speed_mps, p.kc, p.max_crab_rad, p.max_turn_rad
            )
        else:
            self._projector = PathProjector(path)
        self.events.append(
            Event(
                t_s,
                EventKind.HEADLAND_PATH,
                (
                    f"transit path generated {self.distance_m:.2f} m before headland "
                    f"{line.end_headland + 1}, to pass {line.index + 2} in another cell"
                    if transit is not None
                    else f"headland path generated {self.distance_m:.2f} m before headland "
                    f"{line.end_headland + 1}, turning {line.turn} ({turn.kind})"
                ),
                self.name,
                {
                    "points": {k: list(getattr(pts, k)) for k in "abcdef"},
                    "path": [list(q) for q in path],
                    "turn": line.turn,
                    "generator": turn.kind,
                    "pass": line.index,
                    # what the turn was generated from: a run resumed in it generates it again
                    "heading_rad": heading,
                    "speed_mps": self.speed_mps,
                },
            )
        )

    @property
    def leg(self) -> int | None:
        """The leg of a turn planned in legs being driven (None: no such turn)."""
        return None if self._follower is None else self._follower.leg

    def resume_turn(
        self,
        t_s: float,
        a: tuple[float, float],
        heading: float,
        leg: int | None,
        robot_heading: float,
    ) -> None:
        """Take up the turn an interrupted run was in: generated again from where it was
        generated (its point a and the heading there: the generator is deterministic), followed
        from where the robot stands; a turn planned in legs at the leg it was on."""
        # Taken up at the first step it is transmitted in (its release first forgets a turn).
        self._resume = (a, heading, leg, robot_heading)

    def _take_up(self, t_s: float) -> None:
        mission, resume = self.mission, self._resume
        self._resume = None
        if mission is None or resume is None:
            return
        a, heading, leg, robot_heading = resume
        d = headland.distance_to_boundary(a, heading, mission.boundary_ahead())
        self.distance_m = d if d is not None else 0.0
        self._generate(mission, t_s, a, heading)
        if self._follower is not None and leg is not None:
            self._follower.resume_at(leg, robot_heading)

    def leg_errors(self, x: float, y: float, heading: float) -> tuple[float, float] | None:
        """While a turn planned in legs is followed, the errors a pose has on its current leg
        (``LegFollower.errors_of``); None otherwise."""
        if self._follower is None:
            return None
        return self._follower.errors_of(x, y, heading)

    def _onto_pass(self, mission: Mission, pose: Pose, t_s: float) -> PathProjector | None:
        """The pass to lead the robot onto when it is transmitted with no path, though its last
        turn led to the current pass and the hoe has not reached that pass yet, the robot heading
        along it: the turn was forgotten on a suppression before the hoe entered the main field
        (the camera's view entered it and left it again: on the outside of a curved field's
        bend the edge comes nearer to the view ahead than it is beside the robot)."""
        k = mission.current
        if mission.done or mission.completed != k or self._turned_to != k:
            return None
        line = mission.line(k)
        h = line.heading_rad
        hx, hy = pose.transform(self.vehicle.hoe_x_m, self.vehicle.hoe_y_m)
        along = (hx - line.start[0]) * math.cos(h) + (hy - line.start[1]) * math.sin(h)
        if along >= 0.0 or abs(normalize_angle(pose.heading - h)) >= math.radians(60.0):
            return None
        self._curvature = []
        self.events.append(
            Event(
                t_s,
                EventKind.MODE,
                f"no turn to follow: leading the robot onto pass {k + 1}, which it turned to",
                self.name,
            )
        )
        return PathProjector(line.waypoints)

    def step(self, sensed: Sensed) -> Motion | None:
        """Track the headland while suppressed; follow the turn when transmitted."""
        pose = steering_pose(sensed, self.steer_on)
        mission = self.mission
        if pose is None or mission is None:
            return None
        self._track(pose.x, pose.y)
        if self._resume is not None and not self.suppressed:
            self._take_up(sensed.t_s)
        if self.suppressed:
            if self.path is None and mission.has_next:
                heading = self._heading(pose.heading)
                d = headland.distance_to_boundary(
                    (pose.x, pose.y), heading, mission.boundary_ahead()
                )
                self.distance_m = d
                if d is not None and d < self.params.generate_within_m:
                    self._generate(mission, sensed.t_s, (pose.x, pose.y), heading)
            return None
        if self._follower is not None:
            return self._follower.step(sensed, self._dt, pose)
        if self._projector is None:
            self._projector = self._onto_pass(mission, pose, sensed.t_s)
        if self._projector is None:
            # Nothing to follow: the mission is over, or the robot reached the headland without
            # a turn generated ahead of it. Stand still.
            if not self._idle_reported:
                self._idle_reported = True
                why = "mission complete" if mission.done else "no headland path generated"
                self.events.append(
                    Event(sensed.t_s, EventKind.MODE, f"standing still: {why}", self.name)
                )
            return Motion(STOP)
        proj = self._projector.project(pose.x, pose.y, pose.heading)
        self.projection = proj
        feedforward = 0.0
        if self._curvature:
            k = self._curvature[min(proj.segment, len(self._curvature) - 1)]
            # Opposite steering that makes the robot middle run on curvature k.
            feedforward = math.atan(0.5 * k * self.vehicle.wheelbase_m)
        return track(
            proj, sensed.gnss_quality, self._lat, self._head, self._dt, self.speed_mps, feedforward
        )
