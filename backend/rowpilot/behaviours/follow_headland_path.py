"""FollowHeadlandPath (paper §3.4): generates the turn at the headland by itself and lets the
robot middle follow it.

While suppressed (the hoe still in the main field) it keeps track of its distance to the
headland along its heading, the heading taken from the positions of the last 3 driven metres;
when the robot middle is less than 3 m from the headland it generates the headland path from
points a–f. Released and not suppressed it follows that path with two P controllers
(Kc = −2): lateral error to the parallel steering part, heading error to the opposite part.
It is initialised when it becomes suppressed on entering the main field.

Two generators: ``paper`` — the quadratic uniform B-spline of 157 points over {b, c, f, e} with
a and d added, the reference; ``smooth`` — a continuous-curvature turn within the wheel-angle and
steering-rate limits, followed with curvature feed-forward.

At the end of a curved pass the heading of the last 3 m still decides when the path is
generated, but a curve has no one heading to build the turn on: b and c lie on the pass's end
tangent, e and f on the next pass's start tangent, d on the next pass beside a, and the path
follows the passes up to the boundary and back from it (:func:`headland.pass_ends`).

Transmitted without a path after its turn was forgotten on a suppression that came before the
hoe reached the next pass (RowsInViewOfCam on and off again in the headland: the camera's view
can leave a curved field's main field on the outside of a bend), it leads the robot onto the
pass it turned to rather than standing still there.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rowpilot.behaviours.base import Behaviour
from rowpilot.behaviours.manoeuvre import LegFollower
from rowpilot.behaviours.tracking import track
from rowpilot.control.pid import PController
from rowpilot.events import Event, EventKind
from rowpilot.geometry import Pose, normalize_angle, polyline
from rowpilot.geometry.projection import PathProjector, Projection
from rowpilot.planning import headland, route, shift_turn, turns
from rowpilot.planning.mission import Mission, PassLine
from rowpilot.robot import Motion, Sensed
from rowpilot.vehicle.kinematics import STOP
from rowpilot.vehicle.params import VehicleParams

Generator = Literal["auto", "paper", "smooth"]
#: ``auto`` prefers the turn types whose tracking allowance (``route.TRACKING_ALLOWANCE_M``) is
#: at most this: the largest lateral error a turn may have (issue 13's acceptance).
AUTO_MAX_TRACKING_M = 0.15


@dataclass(frozen=True, slots=True)
class HeadlandParams:
    """FollowHeadlandPath settings (§3.4).

    Attributes:
        kc: P gain for both errors.
        generate_within_m: generate the path when the robot middle is this close to the headland.
        heading_history_m: the heading is taken over this much driven distance.
        overshoot_m, extension_m: how far b and e lie past the boundary, and c and f past them.
        generator: ``paper`` or ``smooth``.
        max_crab_rad, max_turn_rad: limits of the two steering parts.
    """

    kc: float = -2.0
    generate_within_m: float = 3.0
    heading_history_m: float = 3.0
    overshoot_m: float = 6.5
    extension_m: float = 1.5
    generator: Generator = "auto"
    max_crab_rad: float = math.radians(45.0)
    max_turn_rad: float = math.radians(80.0)


@dataclass(frozen=True, slots=True)
class HeadlandTurn:
    """A generated headland turn.

    Attributes:
        points: the construction points a–f (for ``smooth``, from the anchored start).
        path: the robot middle's path, from a to d.
        curvature: for ``smooth``, the discrete curvature at each interior path point (the
            feed-forward); empty for ``paper``.
        kind: the turn's type: ``paper``, ``smooth``, ``spin``, ``reverse``, ``shift`` or
            ``transit``.
        legged: for the turns planned in legs (``spin``, ``reverse``, ``shift``), their legs
            (``planning/turns.py``).
    """

    points: headland.HeadlandPoints
    path: list[tuple[float, float]]
    curvature: list[float]
    kind: str = "paper"
    legged: turns.LegTurn | None = None
    #: ``path`` as an array (rows of x, y), when the generator has it: measured without
    #: converting the list again.
    xy: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)

    def _xy(self) -> np.ndarray:
        return self.xy if self.xy is not None else np.asarray(self.path, dtype=float)

    def poses(self) -> np.ndarray:
        """The robot middle's poses along the turn, rows of (x, y, heading): the heading along
        the path's tangent, or a spin turn's held and turned headings."""
        if self.legged is not None:
            return self.legged.poses()
        xy = self._xy()
        return np.column_stack([xy, route.tangent_headings(xy)])

    @property
    def length_m(self) -> float:
        """The distance the robot middle drives."""
        return (
            self.legged.length_m
            if self.legged is not None
            else float(polyline.stations(self._xy())[-1])
        )

    def time_s(self, speed_mps: float, vehicle: VehicleParams | None = None) -> float:
        """How long the turn takes at a speed."""
        if self.legged is not None:
            return self.legged.time_s(speed_mps, vehicle or VehicleParams())
        return self.length_m / speed_mps


def generate_turn(
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    working_width_m: float,
    a: tuple[float, float],
    heading_rad: float,
    params: HeadlandParams,
    limits: headland.TurnLimits,
    next_line: PassLine | None = None,
) -> HeadlandTurn:
    """The headland turn at the end of a pass, as FollowHeadlandPath generates it (§3.4).

    Args:
        line: the pass being driven (its turn gives the side).
        boundary: the main-field edge the pass ends at (``Mission.boundary_ahead``).
        working_width_m: the offset to the next pass.
        a: the robot middle where the path starts (field frame, m).
        heading_rad: the robot's heading there (CCW from east); unused between curved passes.
        params: the behaviour's settings (generator, overshoot, extension).
        limits: the curvature limits for ``smooth`` (:func:`headland.turn_limits`).
        next_line: the pass the turn leads to; between curved passes the turn joins it (default:
            the current pass offset by the working width to the turn side).

    Returns:
        The construction points, the path and, for ``smooth``, its curvature.

    Raises:
        ValueError: a pass line that does not cross the boundary ahead, or a smooth turn that
            does not fit.
    """
    if line.curved or (next_line is not None and next_line.curved):
        return _curved_turn(line, boundary, working_width_m, a, params, limits, next_line)
    if params.generator == "smooth":
        return _smooth_turn(*_smooth_parts(line, boundary, working_width_m, a, params, limits))
    pts = _points(line, boundary, working_width_m, a, heading_rad, params)
    return HeadlandTurn(pts, headland.paper_headland_path(pts), [], "paper")


def _points(
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    working_width_m: float,
    a: tuple[float, float],
    heading_rad: float,
    params: HeadlandParams,
) -> headland.HeadlandPoints:
    """The paper's construction points a–f of the turn from a straight pass."""
    return headland.headland_points(
        a,
        heading_rad,
        boundary,
        working_width_m,
        line.turn,
        params.overshoot_m,
        params.extension_m,
    )


def _smooth_parts(
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    working_width_m: float,
    a: tuple[float, float],
    params: HeadlandParams,
    limits: headland.TurnLimits,
) -> tuple[headland.HeadlandPoints, headland.SmoothPath]:
    """The smooth turn from a straight pass: its construction points and its path."""
    a = _on_pass(line, a)
    heading_rad = line.heading_rad
    pts = _points(line, boundary, working_width_m, a, heading_rad, params)
    path = headland.smooth_headland(
        a,
        heading_rad,
        boundary,
        working_width_m,
        line.turn,
        limits,
        overshoot_m=params.overshoot_m,
        extension_m=params.extension_m,
    )
    return pts, path


def _on_pass(line: PassLine, a: tuple[float, float]) -> tuple[float, float]:
    """Where a smooth turn from a straight pass starts: anchored on the pass lines themselves
    (not on the noisy momentary pose), at the robot middle's foot on the current pass, so the
    turn ends exactly on the next pass, heading along it."""
    ux, uy = math.cos(line.heading_rad), math.sin(line.heading_rad)
    along = (a[0] - line.start[0]) * ux + (a[1] - line.start[1]) * uy
    return (line.start[0] + along * ux, line.start[1] + along * uy)


def _smooth_turn(
    pts: headland.HeadlandPoints,
    path: headland.SmoothPath | list[tuple[float, float]],
    xy: np.ndarray | None = None,
) -> HeadlandTurn:
    """A smooth turn, its path as a list and as an array (``xy``, when the caller has it)."""
    points = path.points() if isinstance(path, headland.SmoothPath) else path
    if xy is None:
        xy = path.xy() if isinstance(path, headland.SmoothPath) else np.asarray(path, dtype=float)
    xy.flags.writeable = False
    return HeadlandTurn(pts, points, headland.path_curvature(xy), "smooth", xy=xy)


def _curved_turn(
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    working_width_m: float,
    a: tuple[float, float],
    params: HeadlandParams,
    limits: headland.TurnLimits,
    next_line: PassLine | None,
) -> HeadlandTurn:
    """The turn from a curved pass: on the passes' tangents (:func:`headland.pass_ends`)."""
    path = line.waypoints
    if next_line is not None:
        next_path = next_line.waypoints
    else:
        side = 1.0 if line.turn == "left" else -1.0
        next_path = polyline.offset(path, side * working_width_m)[::-1]
    ends = headland.pass_ends(a, path, next_path, boundary, params.overshoot_m, params.extension_m)
    if params.generator == "smooth":
        turn_path = headland.curved_smooth_headland_path(
            ends,
            boundary,
            working_width_m,
            line.turn,
            limits,
            overshoot_m=params.overshoot_m,
            extension_m=params.extension_m,
        )
        pts = dataclasses.replace(ends.points, a=ends.foot)
        return _smooth_turn(pts, turn_path)
    return HeadlandTurn(ends.points, headland.curved_paper_headland_path(ends), [], "paper")


def turn_after_pass(
    mission: Mission,
    a: tuple[float, float],
    heading_rad: float,
    params: HeadlandParams,
    limits: headland.TurnLimits,
    vehicle: VehicleParams | None = None,
    speed_mps: float = 0.3,
) -> HeadlandTurn:
    """What leads from the mission's current pass to the next: the headland turn generated
    from ``a`` (:func:`generate_turn`), or, to a pass in another cell, the planned transit
    through the headland (``planning/cells.py``) from ``a`` on.

    Raises:
        ValueError: as :func:`generate_turn`.
    """
    transit = mission.transit_after(mission.current)
    if transit is not None:
        points = headland.HeadlandPoints(a, transit[0], transit[0], *(transit[-1],) * 3)
        return HeadlandTurn(points, [a, *transit], [], "transit")
    line, next_line = mission.line(mission.current), mission.line(mission.current + 1)
    boundary = mission.boundary_ahead()
    width = mission.plan.working_width_m
    if params.generator != "auto":
        return generate_turn(line, boundary, width, a, heading_rad, params, limits, next_line)
    return choose_turn(
        mission,
        line,
        next_line,
        boundary,
        a,
        heading_rad,
        params,
        limits,
        vehicle or VehicleParams(),
        speed_mps,
    )


def turn_clearance(turn: HeadlandTurn, mission: Mission, vehicle: VehicleParams) -> float:
    """The smallest clearance of the robot's contour along a turn to the edge of where it may
    be (``Mission.region``), less the tracking error allowed for the turn's type."""
    px, py = route.contour_at_poses(turn.poses(), vehicle)
    allowance = route.TRACKING_ALLOWANCE_M.get(turn.kind, route.TURN_TRACKING_ALLOWANCE_M)
    return route.clearance(mission.region_edges, px, py).clearance_m - allowance


def _shift_turns(
    mission: Mission,
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    a: tuple[float, float],
    params: HeadlandParams,
    limits: headland.TurnLimits,
    vehicle: VehicleParams,
    speed_mps: float,
) -> tuple[list[_Built], list[str]]:
    """The turns that crab inward before the smooth turn's loop (``planning/shift_turn.py``),
    one per shift tried, and why the others could not be built."""
    width = mission.plan.working_width_m
    out: list[_Built] = []
    problems: list[str] = []
    for shift in shift_turn.shifts_m(width):
        try:
            legged = shift_turn.shift_turn(
                a,
                line.heading_rad,
                line.start,
                boundary,
                width,
                line.turn,
                vehicle,
                shift,
                limits,
                speed_mps,
                overshoot_m=params.overshoot_m,
                extension_m=params.extension_m,
            )
        except ValueError as exc:
            problems.append(f"shift {shift:.2f} m: {exc}")
            continue
        turn = _legged_turn(legged)
        out.append(_Built(turn, turn.time_s(speed_mps, vehicle), mission, vehicle, "shift"))
    return out, problems


def _legged_turn(legged: turns.LegTurn) -> HeadlandTurn:
    """A turn planned in legs as a HeadlandTurn, with construction points for the map: a, where
    the first drive ends (b), where the turning begins (c: the turn on the spot or the loop),
    where it ends (e: the turn on the spot's end, or the loop's deepest point), where the last
    drive begins (f) and d."""
    legs = legged.legs
    drives = [leg for leg in legs if leg.kind == "drive"]
    turning = next(leg for leg in legs if leg.kind != "drive")
    if turning.kind == "spin":
        e = turning.path[-1]
        f = drives[-1].path[0]
    else:
        h = legged.start_heading_rad
        e = max(turning.path, key=lambda p: p[0] * math.cos(h) + p[1] * math.sin(h))
        f = e
    pts = headland.HeadlandPoints(
        a=legs[0].path[0], b=drives[0].path[-1], c=turning.path[0], d=legs[-1].path[-1], e=e, f=f
    )
    return HeadlandTurn(pts, legged.path, [], legged.kind, legged)


def _spin_turn(
    mission: Mission,
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    a: tuple[float, float],
    vehicle: VehicleParams,
    speed_mps: float,
) -> tuple[HeadlandTurn, float]:
    """The spin turn from a straight pass (``planning/turns.py``), turning on the spot where it
    keeps the most room, and that room (m, before the tracking allowance; a floor of it, at
    least ``turns.ROOMY_M``, when it keeps that for sure: :func:`choose_turn` asks only
    whether it fits then)."""
    spin, room = turns.best_spin_turn(
        a,
        line.heading_rad,
        line.start,
        boundary,
        mission.field.main,
        mission.region_edges,
        mission.plan.working_width_m,
        line.turn,
        vehicle,
        speed_mps,
        roomy_floor=True,
    )
    return _legged_turn(spin), room


def choose_turn(
    mission: Mission,
    line: PassLine,
    next_line: PassLine,
    boundary: Sequence[tuple[float, float]],
    a: tuple[float, float],
    heading_rad: float,
    params: HeadlandParams,
    limits: headland.TurnLimits,
    vehicle: VehicleParams,
    speed_mps: float,
) -> HeadlandTurn:
    """The ``auto`` generator: of the turn types that can be built here (the smooth turn and,
    between straight passes, the spin turn or the one that backs up, and where the smooth turn
    does not fit, the ones that shift inward before its loop; the paper's spline only when none
    of those fits), the
    quickest whose contour, widened by its tracking allowance, stays where the robot may be;
    when none fits, the one with the most clearance (the route check refuses it before the start,
    StopOutsideField stops it if driven all the same).

    Raises:
        ValueError: no turn type can be built here.
    """
    width = mission.plan.working_width_m
    built: list[_Built] = []
    problems: list[str] = []
    straight = not (line.curved or next_line.curved)

    def build(kind: Literal["paper", "smooth", "spin"]) -> None:
        if kind == "spin":
            if not straight:
                return
            try:
                turn, room = _spin_turn(mission, line, boundary, a, vehicle, speed_mps)
            except ValueError as exc:
                problems.append(f"spin: {exc}")
                return
            built.append(_Built(turn, turn.time_s(speed_mps, vehicle), mission, vehicle, turn.kind))
            built[-1].known = room - route.TRACKING_ALLOWANCE_M[turn.kind]
            return
        p = dataclasses.replace(params, generator=kind)
        try:
            if kind == "smooth" and straight:
                # Its time first (its path's length, as HeadlandTurn.length_m measures it):
                # the turn itself only when it is measured or chosen.
                pts, path = _smooth_parts(line, boundary, width, a, p, limits)
                xy = path.xy()
                time = float(polyline.stations(xy)[-1]) / speed_mps
                built.append(
                    _Built(lambda: _smooth_turn(pts, path, xy), time, mission, vehicle, kind)
                )
                return
            turn = generate_turn(line, boundary, width, a, heading_rad, p, limits, next_line)
        except ValueError as exc:
            problems.append(f"{kind}: {exc}")
            return
        built.append(_Built(turn, turn.time_s(speed_mps, vehicle), mission, vehicle, kind))

    # The types followed within AUTO_MAX_TRACKING_M first (the paper's spline, with its
    # curvature jumps, is not: up to 52 cm, §4.2); the others only when none of those fits.
    kinds: tuple[Literal["paper", "smooth", "spin"], ...] = ("paper", "smooth", "spin")
    close = [k for k in kinds if route.TRACKING_ALLOWANCE_M[k] <= AUTO_MAX_TRACKING_M]
    if straight and close == ["smooth", "spin"]:
        # A spin turn that fits and is quicker than the smooth turn can be is chosen without
        # the smooth turn (built, it would be slower: the same choice).
        build("spin")
        spin = built.pop() if built else None
        if spin is not None and spin.room() >= 0.0:
            floor = headland.smooth_length_floor(
                _on_pass(line, a),
                line.heading_rad,
                boundary,
                width,
                line.turn,
                limits,
                overshoot_m=params.overshoot_m,
                extension_m=params.extension_m,
            )
            if floor is not None and spin.time_s < floor / speed_mps:
                return spin.turn
        # Built in the usual order: the smooth turn, then the spin turn (or why it failed).
        spin_problems = problems[:]
        problems.clear()
        build("smooth")
        problems.extend(spin_problems)
        if spin is not None:
            built.append(spin)
    else:
        for kind in close:
            build(kind)
    # The quickest that fits (the first built of equally quick ones): the rooms of the quicker
    # ones only are measured. Where the smooth turn does not fit, the turns that shift inward
    # before its loop join in (never quicker than it: built only then).
    queue = sorted(built, key=lambda b: b.time_s)
    shifted = False
    while queue:
        b = queue.pop(0)
        if b.room() >= 0.0:
            return b.turn
        if b.kind == "smooth" and straight and not shifted:
            shifted = True
            shifts = _shift_turns(mission, line, boundary, a, params, limits, vehicle, speed_mps)
            problems.extend(shifts[1])
            built.extend(shifts[0])
            queue = sorted(queue + shifts[0], key=lambda b: b.time_s)
    for kind in kinds:
        if kind not in close:
            build(kind)
    if not built:
        raise ValueError("no headland turn can be built here: " + "; ".join(problems))
    fitting = [b for b in built if b.room() >= 0.0]
    if not fitting:
        return max(built, key=lambda b: b.room()).turn
    return min(
        fitting,
        key=lambda b: (route.TRACKING_ALLOWANCE_M[b.kind] > AUTO_MAX_TRACKING_M, b.time_s),
    ).turn


class _Built:
    """A turn :func:`choose_turn` built, its time and its room (its contour's clearance less
    its tracking allowance), measured when first asked for; the turn itself may be made when
    first asked for too."""

    def __init__(
        self,
        turn: HeadlandTurn | Callable[[], HeadlandTurn],
        time_s: float,
        mission: Mission,
        vehicle: VehicleParams,
        kind: str,
    ) -> None:
        self._turn = turn
        self.time_s = time_s
        self.kind = kind
        self._mission = mission
        self._vehicle = vehicle
        self.known: float | None = None

    @property
    def turn(self) -> HeadlandTurn:
        if not isinstance(self._turn, HeadlandTurn):
            self._turn = self._turn()
        return self._turn

    def room(self) -> float:
        if self.known is None:
            self.known = turn_clearance(self.turn, self._mission, self._vehicle)
        return self.known


def ideal_turn_start(
    line: PassLine, boundary: Sequence[tuple[float, float]], params: HeadlandParams
) -> tuple[tuple[float, float], float] | None:
    """Where a robot driving the pass exactly generates its turn: the robot middle on the pass
    line, heading along it, ``generate_within_m`` before the boundary ahead (or at the pass
    start if the pass is shorter than that); on a curved pass, that far along the path before
    its end, heading along its tangent there.

    Returns:
        The position and heading, or None when the pass line does not cross the boundary ahead.
    """
    if line.curved:
        path = line.waypoints
        at = polyline.point_at(path, max(0.0, line.length_m - params.generate_within_m))
        return at, line.heading_at(*at)
    heading = line.heading_rad
    d = headland.distance_to_boundary(line.start, heading, boundary)
    if d is None:
        return None
    along = max(0.0, d - params.generate_within_m)
    ux, uy = math.cos(heading), math.sin(heading)
    return (line.start[0] + along * ux, line.start[1] + along * uy), heading


class FollowHeadlandPath(Behaviour):
    """Headland turn generation and following."""

    name = "FollowHeadlandPath"

    def __init__(
        self,
        mission: Mission | None,
        vehicle: VehicleParams,
        dt_s: float,
        speed_mps: float,
        params: HeadlandParams | None = None,
    ) -> None:
        super().__init__()
        self.params = p = params or HeadlandParams()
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
                },
            )
        )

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
        pose = sensed.pose
        mission = self.mission
        if pose is None or mission is None:
            return None
        self._track(pose.x, pose.y)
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
            return self._follower.step(sensed, self._dt)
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
