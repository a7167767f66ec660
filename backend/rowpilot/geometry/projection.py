"""The orthogonal projection of a pose on a path of waypoints (paper §3.3).

At initialisation the projection with the smallest lateral error over all path segments is
taken; if no segment admits an orthogonal projection, the segment whose start is nearest is
extended. After initialisation the last segment used is tried first, then its successors on the
side where the pose has moved to, until a projection is possible; before the first segment or
past the last one, that end segment is extended.

Signs: the lateral error is positive when the point lies to the LEFT of the path direction, and
the heading error is positive when the heading points left of (counter-clockwise from) the path.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Projection:
    """Where a pose lies relative to a path.

    Attributes:
        lateral_error_m: signed distance to the segment's line, positive to the left.
        heading_error_rad: heading minus segment heading, in [-π, π).
        segment: index of the segment used.
        along_m: distance along that segment from its start (negative before it, beyond its
            length past it).
        extended: True when the segment had to be extended (no orthogonal projection on it).
        path_heading_rad: the segment's heading.
    """

    lateral_error_m: float
    heading_error_rad: float
    segment: int
    along_m: float
    extended: bool
    path_heading_rad: float


class PathProjector:
    """Projects poses on a fixed path, remembering the last segment used."""

    __slots__ = ("_segments", "last_segment", "waypoints")

    def __init__(self, waypoints: Sequence[tuple[float, float]]) -> None:
        pts = [(float(x), float(y)) for x, y in waypoints]
        segs = []
        for (ax, ay), (bx, by) in itertools.pairwise(pts):
            length = math.hypot(bx - ax, by - ay)
            if length > 1e-9:
                segs.append((ax, ay, (bx - ax) / length, (by - ay) / length, length))
        if not segs:
            raise ValueError("a path needs at least two distinct waypoints")
        self.waypoints = pts
        self._segments = segs
        self.last_segment: int | None = None

    @property
    def segment_count(self) -> int:
        """Number of path segments."""
        return len(self._segments)

    def reset(self) -> None:
        """Forget the last segment: the next projection initialises."""
        self.last_segment = None

    def _on(self, i: int, x: float, y: float) -> tuple[float, float]:
        ax, ay, ux, uy, _ = self._segments[i]
        dx, dy = x - ax, y - ay
        return dx * ux + dy * uy, ux * dy - uy * dx  # along, lateral (left positive)

    def _result(self, i: int, x: float, y: float, heading: float, extended: bool) -> Projection:
        along, lateral = self._on(i, x, y)
        _, _, ux, uy, _ = self._segments[i]
        ph = math.atan2(uy, ux)
        he = (heading - ph + math.pi) % (2.0 * math.pi) - math.pi
        return Projection(lateral, he, i, along, extended, ph)

    def _fits(self, i: int, along: float) -> bool:
        return 0.0 <= along <= self._segments[i][4]

    def project(self, x: float, y: float, heading: float) -> Projection:
        """Project a point with a heading on the path."""
        n = len(self._segments)
        last = self.last_segment
        if last is None:
            best: tuple[float, int] | None = None
            for i in range(n):
                along, lateral = self._on(i, x, y)
                if self._fits(i, along) and (best is None or abs(lateral) < best[0]):
                    best = (abs(lateral), i)
            if best is not None:
                self.last_segment = best[1]
                return self._result(best[1], x, y, heading, False)
            nearest = min(
                range(n),
                key=lambda i: math.hypot(x - self._segments[i][0], y - self._segments[i][1]),
            )
            self.last_segment = nearest
            return self._result(nearest, x, y, heading, True)

        along, _ = self._on(last, x, y)
        if self._fits(last, along):
            return self._result(last, x, y, heading, False)
        step = 1 if along > self._segments[last][4] else -1
        i = last
        while 0 <= i + step < n:
            i += step
            a_i, _ = self._on(i, x, y)
            if self._fits(i, a_i):
                self.last_segment = i
                return self._result(i, x, y, heading, False)
            # Stop searching once the point lies on the far side of a segment's start (moving
            # forward) or end (moving back): the point is in the gap outside a corner.
            if (step > 0 and a_i < 0.0) or (step < 0 and a_i > self._segments[i][4]):
                self.last_segment = i
                return self._result(i, x, y, heading, True)
        # Before the first or past the last segment: extend that end segment.
        self.last_segment = i
        return self._result(i, x, y, heading, True)
