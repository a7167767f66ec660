"""The route check (issue 13): does the whole route fit the robot, before the start?

The robot's contour is swept along the route as the robot will drive it — every pass, and
every headland turn exactly as FollowHeadlandPath generates it (the same generator, the same
limits for the speed, from the pose where it generates it) — and widened by the tracking error
expected on that stretch (``planning.route.TRACKING_ALLOWANCE_M``). It must stay where
StopOutsideField lets the robot be: the main field and its headlands, grown by the boundary
margin, less the no-go zones (``planning.route.allowed_region``).

The turns are FollowHeadlandPath's own: the behaviour and the check both call the deliberate
layer's turn generator (``planning.turn_choice.turn_after_pass``; its ``auto`` generator chooses
the turn type per turn), so the check sweeps exactly the turn the robot will drive. The route
check is a pure function (plain data in, plain data out) of the deliberate layer, used by the CLI
and the API, which gate a run on it; it imports no behaviour. The headless ``Simulation`` does
not gate: it drives what it is given.

What is swept:

- a pass: the robot middle from where it begins the pass (the start pose, or where the turn
  before ended) to where it generates the turn at its end (``ideal_turn_start``), or, on the
  last pass, to where it stands after the hoe has left the main field (``|hoe_x|`` and
  ``STOPPING_M`` past the pass end). A straight pass is exact: the area the convex contour
  covers is the convex hull of the contour at both ends. A curved pass is sampled along its
  waypoints, heading along the tangent.
- a turn: the robot's poses along the generated turn (``HeadlandTurn.poses``: a four-wheel-
  steered turn's heading need not follow the path's tangent), StopOutsideField's eight contour
  points at poses interpolated so that no point moves more than 0.3 m from one to the next,
  then every 2 cm in the intervals that could hide less than the least sampled: to 1 cm.

Passes beyond the plan (a first turn towards the outside) are swept like any other — they lie
outside: misfits. Once one lies wholly outside, the rest lie further out still: they are named
(``RouteFit.unchecked``), not swept one by one.

Cost (``bench/bench_route.py``): the turns are generated one by one, as the robot would, then
the straight passes and the turns are each swept all at once, a few numpy and shapely calls for
the whole route. The numbers are those of sweeping each stretch alone, every point against
every edge segment (``tests/test_route_check.py`` holds them to it): a point's clearance does
not depend on the others measured with it, so only the edge segments near each turn are
measured; a point nearer to its neighbour at the pose before than that one is to the edge lies
on its side (``RegionEdges.signed``); and a refined point is measured only where its bound (its
interval's samples less the station moved) could reach the least sampled.

The package, one module per job (every name importable from ``rowpilot.route_check``):

* this module — :func:`check_route`: the route walked pass by pass, each turn generated as
  FollowHeadlandPath would, then everything swept;
* :mod:`~rowpilot.route_check.fit` — the answer: :class:`Stretch` (one pass or turn, its words
  and its line) and :class:`RouteFit` (the whole route, its ``route:`` line);
* :mod:`~rowpilot.route_check.stretches` — a pass or a batch of passes or turns swept into
  stretches;
* :mod:`~rowpilot.route_check.sweep` — the measuring: signed clearances of contour points and
  swept areas to the edge of where the robot may be, refined where the least could hide.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rowpilot.planning import headland
from rowpilot.planning.mission import Mission, PassLine
from rowpilot.planning.turn_choice import (
    Generator,
    HeadlandParams,
    ideal_turn_start,
    turn_after_pass,
)
from rowpilot.route_check.fit import RouteFit, Stretch, StretchKind
from rowpilot.route_check.stretches import (
    _Generated,
    _pass_stretch,
    _pass_stretches,
    _PassRun,
    _turn_stretches,
)
from rowpilot.route_check.sweep import OUTLINE_TOLERANCE_M, _Sweep
from rowpilot.vehicle.params import VehicleParams

__all__ = [
    "OUTLINE_TOLERANCE_M",
    "STOPPING_M",
    "RouteFit",
    "Stretch",
    "StretchKind",
    "check_route",
]

#: How far the robot rolls on after the mission is complete (the hoe left the main field at the
#: last pass's end) before it stands: the drive's deceleration at up to 1 m/s, with room.
STOPPING_M = 0.5


def _pass_end(
    mission: Mission, line: PassLine, params: HeadlandParams
) -> tuple[tuple[float, float], float]:
    """Where the robot generates the turn at the end of the mission's current pass, and its
    heading there; on a pass that does not cross the boundary ahead (beyond the plan), at
    ``generate_within_m`` before the pass's end."""
    got = ideal_turn_start(line, mission.boundary_ahead(), params)
    if got is not None:
        return got
    h = line.end_heading_rad
    back = params.generate_within_m
    return (line.end[0] - back * math.cos(h), line.end[1] - back * math.sin(h)), h


# Here, not in a submodule: it calls turn_after_pass by this module's name, which tests replace.
def check_route(
    mission: Mission,
    vehicle: VehicleParams | None = None,
    generator: Generator = "auto",
    speed_mps: float | None = None,
    *,
    outlines: bool = False,
    turns: int | None = None,
    params: HeadlandParams | None = None,
) -> RouteFit:
    """Sweep the robot's contour along the whole route of a mission (see the module's words).

    Args:
        mission: the run's mission (``Mission.for_run``); its field's settings give the margin.
        vehicle: the robot (default: the paper's).
        generator: the headland turn generator the run uses (``auto``: per turn, as the robot
            chooses).
        speed_mps: the run's speed (default: the field's): the smooth turn's limits and the
            times.
        outlines: also give each stretch's swept outline (for the console; slower).
        turns: check only the route up to and including this many turns (the first-turn
            preview: 1); default: all of it.
        params: FollowHeadlandPath's settings (default: its defaults, ``generator`` as given).

    Returns:
        Every pass and turn in driving order and how each fits.
    """
    v = vehicle or VehicleParams()
    speed = speed_mps if speed_mps is not None else mission.field.settings.speed_mps
    p = dataclasses.replace(params or HeadlandParams(), generator=generator)
    limits = headland.turn_limits(v, speed)
    # One private copy, its current pass moved along the route: the allowed region it caches is
    # built once (dataclasses.replace per turn would build it again for every turn).
    m = dataclasses.replace(mission, current=0, completed=0)
    sweep = _Sweep(m, v)
    start = m.start_pose(v)
    begin = (start.x, start.y)
    out: list[Stretch | _PassRun | None] = []
    # The straight passes and the turns are swept together once all are generated (their
    # places in ``out`` held).
    generated: list[_Generated] = []
    last = m.pass_count - 1
    unchecked: tuple[int, int] | None = None
    for k in range(m.pass_count):
        m.current = k
        line = m.line(k)
        if k == last:
            stop = abs(v.hoe_x_m) + STOPPING_M
            if line.curved:
                out.append(_pass_stretch(line, begin, line.end, stop, sweep, speed, outlines)[0])
            else:
                out.append(_PassRun(line, begin, line.end, stop))
            break
        a, heading = _pass_end(m, line, p)
        outside = False
        if line.planned and not line.curved:
            out.append(_PassRun(line, begin, a, 0.0))
        else:
            stretch, outside = _pass_stretch(line, begin, a, 0.0, sweep, speed, outlines)
            out.append(stretch)
        if outside and not line.planned:
            # Beyond the plan the passes go on outwards one working width at a time: after one
            # wholly outside, the rest lie further out still — misfits all, not swept one by one.
            unchecked = (k + 1, last)
            break
        try:
            turn = turn_after_pass(m, a, heading, p, limits, v, speed)
        except ValueError as exc:
            out.append(_unbuilt(k, line, a, str(exc)))
            begin = m.line(k + 1).start
        else:
            out.append(None)
            poses = np.asarray(turn.poses(), dtype=float)
            generated.append(_Generated(k, line, turn, poses, turn.time_s(speed)))
            begin = (float(turn.path[-1][0]), float(turn.path[-1][1]))
        if turns is not None and k + 1 >= turns:
            break
    runs = [s for s in out if isinstance(s, _PassRun)]
    passes = iter(_pass_stretches(runs, sweep, speed, outlines))
    swept = iter(_turn_stretches(generated, sweep, outlines))
    stretches = tuple(
        next(swept) if s is None else next(passes) if isinstance(s, _PassRun) else s for s in out
    )
    return RouteFit(stretches, m.field.settings.margin_m, generator, speed, unchecked)


def _unbuilt(k: int, line: PassLine, a: tuple[float, float], problem: str) -> Stretch:
    return Stretch(
        kind="turn",
        index=k,
        turn_type=None,
        headland=line.end_headland + 1,
        clearance_m=-math.inf,
        contour_clearance_m=-math.inf,
        at=(float(a[0]), float(a[1])),
        along_m=0.0,
        allowance_m=0.0,
        length_m=0.0,
        time_s=0.0,
        problem=problem,
    )
