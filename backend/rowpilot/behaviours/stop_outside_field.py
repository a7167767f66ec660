"""StopOutsideField (paper §3.6): stop when any point of the robot contour lies outside the
main field and outside both headlands.

Once engaged it stays engaged until it is released anew (the operator takes over in manual
mode, where this behaviour is not released, and drives the robot back), so GNSS noise at the
boundary cannot make a stopped robot creep on.
"""

from __future__ import annotations

from collections.abc import Sequence

from rowpilot.behaviours.base import Behaviour, Motion, Sensed
from rowpilot.events import Event, EventKind
from rowpilot.geometry.polygon import first_outside
from rowpilot.vehicle.kinematics import STOP
from rowpilot.vehicle.params import VehicleParams

_STOP = Motion(STOP, engaged=True)
_IDLE = Motion(STOP, engaged=False)


class StopOutsideField(Behaviour):
    """Zero wheel setpoints once the contour leaves field ∪ headlands."""

    name = "StopOutsideField"

    def __init__(
        self, rings: Sequence[Sequence[tuple[float, float]]], vehicle: VehicleParams
    ) -> None:
        super().__init__()
        self._rings = [list(r) for r in rings]
        self._contour = vehicle.contour
        self.engaged = False

    def on_release(self) -> None:
        self.engaged = False

    def step(self, sensed: Sensed) -> Motion:
        """Check the contour; engaged means the robot must stop."""
        if not self.engaged and sensed.pose is not None:
            out = first_outside(sensed.pose.transform_all(self._contour), self._rings)
            if out is not None:
                self.engaged = True
                self.events.append(
                    Event(
                        sensed.t_s,
                        EventKind.STOP_OUTSIDE_FIELD,
                        f"robot contour point ({out[0]:.2f}, {out[1]:.2f}) is outside the field "
                        "and both headlands",
                        self.name,
                        {"point": [out[0], out[1]]},
                    )
                )
        return _STOP if self.engaged else _IDLE
