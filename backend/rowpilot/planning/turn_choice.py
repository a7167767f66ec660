"""Which headland turn a pass ends with: the deliberate layer's choice, which FollowHeadlandPath
makes when the robot nears the headland and the route check (``route_check/``) makes for every
turn before the start.

``auto`` (the default) builds, per turn, every type that can be built there — the paper's spline
and the smooth turn (``planning/headland_turn.py``), the spin turn or the one that backs up
(``planning/turns.py``), the ones that shift inward before the smooth turn's loop
(``planning/shift_turn.py``) — and takes the quickest whose contour, widened by its tracking
allowance, stays where the robot may be (:func:`choose_turn`); a forced generator builds its
type only; a pass into another cell gets the planned transit (``planning/cells.py``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Literal

from rowpilot.geometry import polyline
from rowpilot.planning import headland, route, shift_turn, turns
from rowpilot.planning.headland_turn import (
    Generator,
    HeadlandParams,
    HeadlandTurn,
    generate_turn,
    ideal_turn_start,
    on_pass,
    smooth_parts,
    smooth_turn,
)
from rowpilot.planning.mission import Mission, PassLine
from rowpilot.vehicle.params import VehicleParams

__all__ = [
    "AUTO_MAX_TRACKING_M",
    "Generator",
    "HeadlandParams",
    "HeadlandTurn",
    "choose_turn",
    "generate_turn",
    "ideal_turn_start",
    "turn_after_pass",
    "turn_clearance",
]

#: ``auto`` prefers the turn types whose tracking allowance (``route.TRACKING_ALLOWANCE_M``) is
#: at most this: the largest lateral error a turn may have (issue 13's acceptance).
AUTO_MAX_TRACKING_M = 0.15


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
                pts, path = smooth_parts(line, boundary, width, a, p, limits)
                xy = path.xy()
                time = float(polyline.stations(xy)[-1]) / speed_mps
                built.append(
                    _Built(lambda: smooth_turn(pts, path, xy), time, mission, vehicle, kind)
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
                on_pass(line, a),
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
