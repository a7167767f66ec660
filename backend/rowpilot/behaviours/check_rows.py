"""CheckRowsInViewOfCam (paper §3.6): is the camera's whole ground footprint inside the main
field, so that the rows are in view? Perception only; RowsInViewOfCam goes to the supervisor."""

from __future__ import annotations

from collections.abc import Sequence

from rowpilot.behaviours.base import HYSTERESIS_M, Behaviour, Sensed
from rowpilot.geometry.polygon import inside_with_hysteresis


class CheckRowsInViewOfCam(Behaviour):
    """Sets ``rows_in_view`` when every corner of the camera footprint is in the main field."""

    name = "CheckRowsInViewOfCam"

    def __init__(
        self,
        main_ring: Sequence[tuple[float, float]],
        footprint: Sequence[tuple[float, float]],
        band_m: float = HYSTERESIS_M,
    ) -> None:
        super().__init__()
        self.ring = list(main_ring)
        self._footprint = tuple(footprint)
        self.rows_in_view = False
        self.band_m = band_m

    def on_unrelease(self) -> None:
        self.rows_in_view = False

    def step(self, sensed: Sensed) -> bool:
        """Update and return RowsInViewOfCam (kept as it was while there is no position)."""
        if sensed.pose is not None and self.ring:
            self.rows_in_view = inside_with_hysteresis(
                sensed.pose.transform_all(self._footprint),
                self.ring,
                self.rows_in_view,
                self.band_m,
            )
        return self.rows_in_view
