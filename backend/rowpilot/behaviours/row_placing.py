"""FollowRow's robot frame (issue 16): where the row positions and the hoe are placed when
FollowRow steers by the rows the camera sees rather than by the GNSS (``behaviours/follow_row.py``,
``FollowRowParams.frame = "robot"``).

The frame is the wheels' odometry (``Sensed.odometry``, ``sensors/odometry.py``), moved aside by
the crab the odometry still has once its filter has learnt what it can from the fixes: the
GNSS's heading error is correlated over seconds, and to a filter a heading error looks just like
a crab. The rows themselves tell it: a row position the camera saw at its far border (c1 of an
earlier image) and sees again at its near border (c2), 2.4 m of travel later, lies in one place
if the frame moves as the robot does, and apart sideways by the crab left over times the travel
between. Each match moves the estimate by ``CRAB_GAIN`` of what it measured, and the frame is
moved aside against it as the robot drives.
"""

from __future__ import annotations

import math
from collections import deque

from rowpilot.geometry import Pose

#: The odometry moving this far in one tick has begun a new frame (``sensors/odometry.py``
#: resets it on a fix it cannot believe): what was placed before no longer fits.
JUMP_M = 0.5
#: A near-border position (c2) is matched with a far-border one (c1) of an earlier image within
#: this much along the row (m) ...
SEEN_TWICE_ALONG_M = 0.05
#: ... taken at least this much travel before (m); far-border positions older than
#: ``SEEN_TWICE_KEEP_M`` of travel are dropped.
SEEN_TWICE_MIN_M = 1.0
SEEN_TWICE_KEEP_M = 5.0
#: Each match moves the crab estimate by this share of what it measured ...
CRAB_GAIN = 0.02
#: ... within this bound (rad).
CRAB_MAX_RAD = 0.02
#: RowsInViewOfCam back within this much travel of going 0 is a flicker (m): the GNSS's scatter
#: at the field's edge, not another stretch of rows.
FLICKER_M = 1.0

Point = tuple[float, float]


class OdometryPlacing:
    """The robot's frame: the odometry's pose, moved aside by the crab left over (kept through
    FollowRow's clears: it is the wheels' property)."""

    def __init__(self) -> None:
        #: The robot middle's pose in the frame at the last tick (None without odometry).
        self.placed: Pose | None = None
        #: The crab left over (rad per metre driven, positive left), and the matches it is from.
        self.crab_rad = 0.0
        self.seen_twice = 0
        #: Distance driven along the heading (m).
        self.travel_m = 0.0
        self._prev: Pose | None = None
        self._shift = (0.0, 0.0)
        self._far: deque[tuple[float, float, float]] = deque()
        self._out_at_m = -math.inf

    def move(self, odo: Pose | None) -> bool:
        """The tick's odometry pose taken in; returns True when it began a new frame."""
        if odo is None:
            self.placed = None
            return False
        prev, self._prev = self._prev, odo
        jumped = False
        if prev is not None:
            dx, dy = odo.x - prev.x, odo.y - prev.y
            if math.hypot(dx, dy) > JUMP_M:
                self._far.clear()
                jumped = True
            else:
                c, s = math.cos(odo.heading), math.sin(odo.heading)
                ds = dx * c + dy * s
                self.travel_m += ds
                sx, sy = self._shift  # the crab left over, taken out: aside to its right
                self._shift = (sx + s * self.crab_rad * ds, sy - c * self.crab_rad * ds)
        self.placed = Pose(odo.x + self._shift[0], odo.y + self._shift[1], odo.heading)
        return jumped

    def seen_at(self, c1: Point, c2: Point, xi: Pose, hoe: Pose, row_rad: float) -> None:
        """An image's row positions, placed from the hoe pose ``xi`` it was taken at (``hoe``:
        the hoe's pose now; ``row_rad``: the row's direction from the heading in the image):
        c2 matched against the far-border positions of earlier images, c1 kept for later."""
        c, s = math.cos(xi.heading), math.sin(xi.heading)
        travel = self.travel_m - ((hoe.x - xi.x) * c + (hoe.y - xi.y) * s)
        c, s = math.cos(xi.heading + row_rad), math.sin(xi.heading + row_rad)
        best: tuple[float, float, float] | None = None
        for fx, fy, ft in self._far:
            along = (c2[0] - fx) * c + (c2[1] - fy) * s
            near = abs(along) <= SEEN_TWICE_ALONG_M and travel - ft >= SEEN_TWICE_MIN_M
            if near and (best is None or abs(along) < abs(best[0])):
                best = (along, -(c2[0] - fx) * s + (c2[1] - fy) * c, travel - ft)
        if best is not None:
            measured = best[1] / best[2]
            self.crab_rad = max(
                -CRAB_MAX_RAD, min(CRAB_MAX_RAD, self.crab_rad + CRAB_GAIN * measured)
            )
            self.seen_twice += 1
        self._far.append((c1[0], c1[1], travel))
        while self._far and self._far[0][2] < travel - SEEN_TWICE_KEEP_M:
            self._far.popleft()

    def left_view(self) -> None:
        """RowsInViewOfCam went 1 → 0 here."""
        self._out_at_m = self.travel_m

    def flicker(self) -> bool:
        """RowsInViewOfCam came back within ``FLICKER_M`` of travel of leaving."""
        return self.travel_m - self._out_at_m < FLICKER_M


__all__ = ["OdometryPlacing"]
