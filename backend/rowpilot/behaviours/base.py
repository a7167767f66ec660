"""What every behaviour shares (paper §2.3): it can be released and suppressed, it perceives and
acts in one step, and it never calls another behaviour.

A released behaviour is active: it steps every tick. A suppressed behaviour still steps (it may
keep perceiving, as FollowHeadlandPath does), but its output is not transmitted: the supervisor
replaces it with the suppressing signal. Subclasses override ``step`` and, where they keep state,
the lifecycle hooks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from rowpilot.events import Event
from rowpilot.geometry import Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.row_camera import RowImage
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.kinematics import DriveCommand, SteeringMode

#: Hysteresis band of the Check behaviours along the main field's boundary: 5 cm, over three
#: times the RTK noise, so their flags do not flicker while a point crosses it (the
#: point-in-polygon test itself is §3.6's).
HYSTERESIS_M = 0.05


@dataclass(slots=True)
class RemoteControl:
    """The operator's remote control as last received.

    Attributes:
        autonomous: the mode switch (§3.2: set by the user with the remote control).
        speed_mps, steer_rad, mode: the joystick and the steering-mode selector.
        emergency: the remote's emergency button.
    """

    autonomous: bool = False
    speed_mps: float = 0.0
    steer_rad: float = 0.0
    mode: SteeringMode = SteeringMode.OPPOSITE
    emergency: bool = False


@dataclass(slots=True)
class Sensed:
    """Everything the reactive layer perceives in one control tick.

    Attributes:
        t_s: time of the tick.
        pose: robot-middle pose from the GNSS (None without a position fix).
        gnss_quality: fix quality of the latest reading.
        gnss_age_s: time since the latest reading with a position (inf if none yet).
        wheels: each wheel module's latest measurement (None if it has gone silent).
        wheel_silence_s: per module, time since its last measurement arrived.
        remote: the remote control state.
        link_age_s: time since the operator link was last heard (0 when no link is supervised).
        safety_switch: the safety officer's remote switch.
        console_estop: the emergency stop of the operator console.
        row_images: the row camera's images processed since the last tick, oldest first (each
            with its row detection, capture time and processing time; empty without a camera).
    """

    t_s: float
    pose: Pose | None
    gnss_quality: FixQuality
    gnss_age_s: float
    wheels: tuple[WheelMeasurement | None, ...]
    wheel_silence_s: tuple[float, ...]
    remote: RemoteControl
    link_age_s: float = 0.0
    safety_switch: bool = False
    console_estop: bool = False
    row_images: tuple[RowImage, ...] = ()


@dataclass(frozen=True, slots=True)
class Motion:
    """A wheel-setpoint behaviour's output: virtual-wheel setpoints and what they came from.

    Attributes:
        command: virtual wheel setpoints.
        lateral_error_m, heading_error_rad: the errors the behaviour controlled (0 if none).
        engaged: for the stop behaviours, whether they demand a stop.
    """

    command: DriveCommand
    lateral_error_m: float = 0.0
    heading_error_rad: float = 0.0
    engaged: bool = True


class Behaviour:
    """Base of every behaviour: release and suppression state and the lifecycle hooks."""

    name: ClassVar[str] = "Behaviour"

    def __init__(self) -> None:
        self.released = False
        self.suppressed = False
        self.events: list[Event] = []

    def set_state(self, released: bool, suppressed: bool) -> None:
        """Apply the supervisor's decision, calling the hooks on changes."""
        if released != self.released:
            self.released = released
            if released:
                self.on_release()
            else:
                self.on_unrelease()
        if suppressed != self.suppressed:
            self.suppressed = suppressed
            if suppressed:
                self.on_suppress()
            else:
                self.on_unsuppress()

    def on_release(self) -> None:
        """Called when the behaviour is released."""

    def on_unrelease(self) -> None:
        """Called when the behaviour stops being released."""

    def on_suppress(self) -> None:
        """Called when the behaviour becomes suppressed."""

    def on_unsuppress(self) -> None:
        """Called when the behaviour's suppression is lifted."""

    def take_events(self) -> list[Event]:
        """Events the behaviour raised since the last call."""
        out, self.events = self.events, []
        return out
