"""CheckRowsInViewOfCam (paper §3.6): is "the contour of the area covered by the camera performing
row recognition" inside the main field, so that the rows are in view? Perception only;
RowsInViewOfCam goes to the supervisor.

The area performing row recognition is the part of the camera's footprint where the rows the
robot works lie: the row under the camera's centre line and one each side (the three rows the
detector fits, §3.5), each with the band in which it is fitted. The rest of the footprint
widens to 3.8 m at the far border; beside the outer pass of a field surveyed as the paper did
(its middle row 0.75 m from the edge) it always reaches over the edge, where there are no rows
to see, and FollowRow would never be released there.
"""

from __future__ import annotations

from collections.abc import Sequence

from rowpilot.behaviours.base import HYSTERESIS_M, Perceiver
from rowpilot.geometry.polygon import inside_with_hysteresis
from rowpilot.robot import Sensed


class CheckRowsInViewOfCam(Perceiver):
    """Sets ``rows_in_view`` when every corner of ``area`` (the camera's row-recognition area,
    :func:`rowpilot.sensors.camera.rows_area`, vehicle frame) is in the main field."""

    name = "CheckRowsInViewOfCam"

    def __init__(
        self,
        main_ring: Sequence[tuple[float, float]],
        area: Sequence[tuple[float, float]],
        band_m: float = HYSTERESIS_M,
    ) -> None:
        super().__init__()
        self.ring = list(main_ring)
        self._area = tuple(area)
        self.rows_in_view = False
        self.band_m = band_m

    def on_unrelease(self) -> None:
        self.rows_in_view = False

    def step(self, sensed: Sensed) -> bool:
        """Update and return RowsInViewOfCam (kept as it was while there is no position)."""
        if sensed.pose is not None and self.ring:
            self.rows_in_view = inside_with_hysteresis(
                sensed.pose.transform_all(self._area),
                self.ring,
                self.rows_in_view,
                self.band_m,
            )
        return self.rows_in_view
