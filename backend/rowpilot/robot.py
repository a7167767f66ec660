"""The robot seam: what the navigation core perceives of a robot in a tick (:class:`Sensed`, the
operator's :class:`RemoteControl` among it), what a wheel-setpoint behaviour outputs
(:class:`Motion`), what a tick commands (:class:`Actuation`), and the :class:`Robot` protocol
that the simulated robots (``sim/``) and the hardware robot (``hw/``) implement below it. The core
defines these; the devices import them, never the other way round.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from rowpilot.geometry import FieldFrame, Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssPose, GnssReading, GnssSource
from rowpilot.sensors.odometry import WheelOdometry
from rowpilot.sensors.row_camera import RowCameraSource, RowImage
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.kinematics import DriveCommand, SteeringMode, WheelSetpoints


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
        hitch_height_m: the hitch's measured height (nan if unknown).
        odometry: the robot middle's pose by the wheels' odometry, its biases corrected, in
            the odometry's own frame (``sensors/odometry.py``; None before a fix or without).
        fused: the odometry filter's estimate of the robot middle's field pose, the fixes
            fused with the wheels (``sensors/odometry.py``; None before a fix or without): what
            path following steers on (``behaviours/tracking.py``).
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
    hitch_height_m: float = math.nan
    odometry: Pose | None = None
    fused: Pose | None = None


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


@dataclass(frozen=True, slots=True)
class Actuation:
    """What one tick commands, and what it knew when it did.

    Attributes:
        steer_valves, drive_valves: per wheel, in [-1, 1].
        hitch_valve: +1 up, -1 down, 0 hold.
        lamps: the five lamps.
        setpoints: the four-wheel setpoints transmitted.
        transmitted: the behaviour whose setpoints were transmitted.
        motion: its output (errors included).
        command: the virtual-wheel setpoints transmitted (zero speed while paused).
    """

    steer_valves: list[float]
    drive_valves: list[float]
    hitch_valve: int
    lamps: dict[str, bool]
    setpoints: WheelSetpoints
    transmitted: str | None
    motion: Motion | None
    command: DriveCommand


class Robot(Protocol):
    """What the control loop needs of a robot, simulated or real (a hardware adapter implements
    the same calls over NMEA and CAN)."""

    control_dt: float
    frame: FieldFrame
    last_reading: GnssReading | None
    #: The embedded simulator: it can be put anywhere (``place``), is made anew for a field
    #: elsewhere on Earth, and takes the simulated crop's row camera for a camera mission.
    simulated: bool
    #: A camera device of the robot's own (a simulated robot with one keeps it).
    has_own_camera: bool
    #: The row camera navigation polls (set by the live server for a simulated robot).
    row_camera: RowCameraSource | None

    def now(self) -> float:
        """The robot's clock (simulated, or the computer's for hardware)."""
        ...

    def advance_period(self) -> None:
        """Let one control period pass (the simulator steps its dynamics; hardware: nothing)."""
        ...

    def sense(
        self, remote: RemoteControl, link_age_s: float = 0.0, console_estop: bool = False
    ) -> Sensed:
        """The sensors' latest state as one tick's perception."""
        ...

    def actuate(self, act: Actuation) -> None:
        """Send the tick's valve commands."""
        ...

    def neutral(self) -> None:
        """All valves to neutral at once (the emergency stop's hardware path)."""
        ...

    @property
    def hitch_height_m(self) -> float:
        """Measured hitch height."""
        ...

    @property
    def speed_mps(self) -> float:
        """The robot middle's speed (measured, or the simulator's truth)."""
        ...

    def truth(self) -> Pose | None:
        """The true pose, where known (the simulator); None for hardware."""
        ...

    def place(self, pose: Pose) -> bool:
        """Put the robot at a pose if this robot can (the simulator); False for hardware,
        which the operator drives there."""
        ...

    def close(self) -> None:
        """Release buses, ports and threads."""
        ...


#: Builds a robot on a field's frame, standing at a pose (the composition root chooses it).
RobotFactory = Callable[[FieldFrame, Pose], Robot]


def perceive(
    t_s: float,
    localisation: GnssPose,
    gnss: GnssSource,
    wheels: tuple[WheelMeasurement | None, ...],
    wheel_silence_s: tuple[float, ...],
    camera: RowCameraSource | None,
    remote: RemoteControl,
    link_age_s: float = 0.0,
    console_estop: bool = False,
    hitch_height_m: float = math.nan,
    odometry: WheelOdometry | None = None,
) -> Sensed:
    """One tick's :class:`Sensed` from a robot's devices, as every robot builds it (``sense``):
    the GNSS readings arrived by ``t_s`` taken into the roll-compensated pose, the wheel
    modules' measurements as the robot read them, the camera's images processed since the
    last tick, the hitch's height; the wheels' odometry moved on and corrected by the fixes."""
    localisation.update(gnss, t_s)
    odo: Pose | None = None
    fused: Pose | None = None
    if odometry is not None:
        if localisation.pose is None:
            odometry.clear()
        else:
            odo = odometry.step(t_s, wheels, localisation.new_fixes)
            fused = odometry.fused
    return Sensed(
        t_s=t_s,
        pose=localisation.pose,
        gnss_quality=localisation.quality,
        gnss_age_s=t_s - localisation.last_fix_t_s,
        wheels=wheels,
        wheel_silence_s=wheel_silence_s,
        remote=remote,
        link_age_s=link_age_s,
        console_estop=console_estop,
        row_images=camera.poll(t_s) if camera is not None else (),
        hitch_height_m=hitch_height_m,
        odometry=odo,
        fused=fused,
    )
