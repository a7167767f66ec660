"""What a derivation of headlands and rows from a boundary alone is given
(``field/derive.py``): the headland width and row bearing, the room the robot's turns need, how
a caller spells the options in its messages, and the check that refuses options no field can
have.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from rowpilot.field.errors import FieldError, Where

#: The widest headland a derivation accepts (a typo guard: 1 000 for 10).
MAX_HEADLAND_WIDTH_M = 100.0


@dataclass(frozen=True, slots=True)
class TurnRoom:
    """The room the robot needs for its headland turns, for a working width.

    Attributes:
        side_m: from an outer pass to a side boundary without headland beyond it (the body's
            sweep beyond the pass in a turn, and the tracking error).
        depth_m: from the main field's end into the headland, along the rows (the turn's
            reach, the rear overhang and the tracking error).
    """

    side_m: float
    depth_m: float


#: The default room, for the paper's robot at 1.5 m working width
#: (``rowpilot.planning.route.turn_room``): its B-spline turn reaches 9.5 m past the main field
#: and sweeps the 1.75 × 2.80 m body 1.47 m beyond the pass it leaves (the smooth turn up to
#: 1.67 m at 1 m/s), plus 0.5 m each for the tracking error in a turn (up to 52 cm, §4.2).
DEFAULT_TURN_ROOM = TurnRoom(side_m=2.2, depth_m=10.0)


@dataclass(frozen=True, slots=True)
class DeriveOptions:
    """What a boundary alone needs to become a field.

    Attributes:
        headland_width_m: headland width, measured square to the boundary.
        row_bearing_deg: the rows' bearing (clockwise from north, degrees); None: the
            guidance line's, else the longest boundary edge's.
        room: the room the robot's turns need, for a working width
            (``rowpilot.planning.route.turn_room``); None: ``DEFAULT_TURN_ROOM``.
    """

    headland_width_m: float
    row_bearing_deg: float | None = None
    room: Callable[[float], TurnRoom] | None = None

    def turn_room(self, working_width_m: float) -> TurnRoom:
        """The room the robot's turns need at a working width."""
        return DEFAULT_TURN_ROOM if self.room is None else self.room(working_width_m)


@dataclass(frozen=True, slots=True)
class OptionNames:
    """How a caller spells the derivation's options, for messages that say what to give."""

    headland_width: str
    row_bearing: str


CLI_OPTIONS = OptionNames("--headland-width M", "--row-bearing DEG")
FORM_OPTIONS = OptionNames("the form field headland_width_m", "row_bearing_deg")


def check_options(opts: DeriveOptions, where: Where) -> None:
    """Reject a headland width or bearing that no field can have.

    Raises:
        FieldError: at ``where``, naming the option.
    """
    w = opts.headland_width_m
    if not math.isfinite(w) or w <= 0.0:
        raise FieldError(where, f"the headland width must be a positive number of metres, not {w}")
    if w > MAX_HEADLAND_WIDTH_M:
        raise FieldError(
            where, f"the headland width is {w:g} m: at most {MAX_HEADLAND_WIDTH_M:g} m is accepted"
        )
    b = opts.row_bearing_deg
    if b is not None and not math.isfinite(b):
        raise FieldError(where, f"the row bearing must be a number of degrees, not {b}")
