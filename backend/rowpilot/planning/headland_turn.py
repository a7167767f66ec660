"""The headland turn of the paper's kind (§3.4), as FollowHeadlandPath generates it at the end
of a pass: its settings, the generated turn, the paper's quadratic uniform B-spline over
{b, c, f, e} (the reference) and the smooth continuous-curvature turn within the wheel-angle and
steering-rate limits, from straight and from curved passes; and where a robot driving a pass
exactly generates it. Which type a turn gets is ``planning/turn_choice.py``'s.

At the end of a curved pass b and c lie on the pass's end tangent, e and f on the next pass's
start tangent, d on the next pass beside a, and the path follows the passes up to the boundary
and back from it (:func:`headland.pass_ends`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rowpilot.geometry import polyline
from rowpilot.planning import headland, route, turns
from rowpilot.planning.mission import PassLine
from rowpilot.vehicle.params import VehicleParams

Generator = Literal["auto", "paper", "smooth"]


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
            (``planning/legs.py``).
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
        return smooth_turn(*smooth_parts(line, boundary, working_width_m, a, params, limits))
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


def smooth_parts(
    line: PassLine,
    boundary: Sequence[tuple[float, float]],
    working_width_m: float,
    a: tuple[float, float],
    params: HeadlandParams,
    limits: headland.TurnLimits,
) -> tuple[headland.HeadlandPoints, headland.SmoothPath]:
    """The smooth turn from a straight pass: its construction points and its path."""
    a = on_pass(line, a)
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


def on_pass(line: PassLine, a: tuple[float, float]) -> tuple[float, float]:
    """Where a smooth turn from a straight pass starts: anchored on the pass lines themselves
    (not on the noisy momentary pose), at the robot middle's foot on the current pass, so the
    turn ends exactly on the next pass, heading along it."""
    ux, uy = math.cos(line.heading_rad), math.sin(line.heading_rad)
    along = (a[0] - line.start[0]) * ux + (a[1] - line.start[1]) * uy
    return (line.start[0] + along * ux, line.start[1] + along * uy)


def smooth_turn(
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
        return smooth_turn(pts, turn_path)
    return HeadlandTurn(ends.points, headland.curved_paper_headland_path(ends), [], "paper")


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
