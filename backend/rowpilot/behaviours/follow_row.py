"""FollowRow (paper §3.5): follows the crop row seen by the camera, combined with RTK-GPS.

Its perception (row detection, the row position array C and the fitted line m) lands with the
vision work. As in the paper's mission its outputs are always suppressed (Table 1): here it is
released and suppressed by the supervisor like every behaviour, and it produces no setpoints.
"""

from __future__ import annotations

from rowpilot.behaviours.base import Behaviour, Motion, Sensed


class FollowRow(Behaviour):
    """Row following from vision; no row perception yet, so no output."""

    name = "FollowRow"

    def __init__(self) -> None:
        super().__init__()
        self.row_positions: list[tuple[float, float]] = []  # the array C of §3.5

    def on_release(self) -> None:
        self.row_positions.clear()  # §3.5: C is cleared on a release of FollowRow

    def step(self, sensed: Sensed) -> Motion | None:
        """No row perception yet: nothing to transmit."""
        return None
