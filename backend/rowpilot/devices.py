"""The robot's devices, one interface each, and the one robot built over them.

Every device a robot has is named here by what navigation asks of it, and each has a hardware
and a simulated implementation:

- GNSS receiver (``sensors.gnss_reading.GnssSource``): ``hw.gnss.NmeaGnssSource`` (NMEA 0183);
  ``sensors.gnss_sim.GnssSim``, or its NMEA bytes read back (``sim.nmea_receiver``);
- wheel modules (:class:`WheelModules`): ``hw.can_nodes.CanWheelModules`` (CAN);
  ``sim.robot.SimWheelModules``;
- hitch (:class:`Hitch`) and lamps (:class:`Lamps`): ``hw.can_nodes.CanImplements`` (CAN);
  ``sim.robot.SimImplements``;
- IMU (``sensors.imu.AttitudeSource``): ``hw.can_nodes.CanImu`` (CAN); ``sensors.imu.ImuSim``;
- row camera (``sensors.row_camera.RowCameraSource``): ``hw.capture.CaptureRowCamera``;
  ``sensors.row_camera.RowCamera`` (rendered or geometric images).

:class:`DeviceRobot` is the robot over any set of them (``robot.Robot``): ``sense`` polls them
and builds the tick's ``Sensed`` (``robot.perceive``), ``actuate`` sends the tick's commands,
``neutral`` puts every valve in neutral. The hardware robot (``hw.robot.HardwareRobot``: CAN
devices, a receiver at a URL), the simulator behind the same protocols
(``sim.protocol_robot.ProtocolSimRobot``) and the simulator called directly
(``sim.robot.SimRobot``) are this class with their devices: ``sense`` and ``actuate`` are written
once.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Mapping, Sequence
from typing import Protocol

from rowpilot.clock import Clock, WallClock
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.robot import Actuation, RemoteControl, Sensed, perceive
from rowpilot.sensors.gnss import GnssPose, GnssReading, GnssSource
from rowpilot.sensors.imu import AttitudeSource
from rowpilot.sensors.odometry import WheelOdometry
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.kinematics import BodyFromWheels
from rowpilot.vehicle.params import VehicleParams

log = logging.getLogger("rowpilot.hw")


class WheelModules(Protocol):
    """The four hydraulic wheel modules (WHEELS order): their measurements and their commands."""

    def measurements(self, now_s: float) -> tuple[WheelMeasurement | None, ...]:
        """Each module's latest angle and speed (None: not heard from)."""
        ...

    def silence_s(self, now_s: float) -> tuple[float, ...]:
        """How long each module has been silent (StopOnEmergency's ``can`` source)."""
        ...

    def command(
        self,
        angles_rad: Sequence[float | None],
        speeds_mps: Sequence[float | None],
        steer_valves: Sequence[float | None] | None = None,
        drive_valves: Sequence[float | None] | None = None,
    ) -> object:
        """The tick's setpoints and valve openings.

        Raises:
            ValueError: a value the device cannot take (a bug upstream: never sent clipped).
        """
        ...

    def neutral(self) -> object:
        """Every valve to neutral now."""
        ...


class Hitch(Protocol):
    """The three-point hitch that lifts and lowers the hoe."""

    @property
    def hitch_height_m(self) -> float:
        """The hitch's measured height (nan before it is known, or on a sensor fault)."""
        ...

    def command_hitch(self, valve: int) -> object:
        """The hitch valve: +1 up, −1 down, 0 hold."""
        ...


class Lamps(Protocol):
    """The five lamps (OperateLamp's states)."""

    def command_lamps(self, lamps: Mapping[str, bool]) -> object:
        """Switch the lamps."""
        ...


class DeviceRobot:
    """The robot over its devices (implements ``rowpilot.robot.Robot``).

    Args:
        gnss: the receiver navigation reads.
        wheels, hitch, lamps: the actuators' devices.
        frame: the field frame positions are taken into.
        vehicle: the platform's dimensions (antenna lever arms, wheel positions).
        control_dt: the control period (the receiver's 10 Hz).
        clock: the navigation clock; the devices must stamp with the same clock.
        imu: the IMU, if fitted.
        row_camera: the row camera, if any.
        roll_compensation: correct the antenna positions for roll and pitch.
    """

    #: A robot over devices is a real one unless the simulator says otherwise.
    simulated: bool = False

    def __init__(
        self,
        gnss: GnssSource,
        wheels: WheelModules,
        hitch: Hitch,
        lamps: Lamps,
        *,
        frame: FieldFrame,
        vehicle: VehicleParams,
        control_dt: float = 0.1,
        clock: Clock | None = None,
        imu: AttitudeSource | None = None,
        row_camera: RowCameraSource | None = None,
        roll_compensation: bool = True,
    ) -> None:
        self.gnss_source = gnss
        self.wheels = wheels
        self.hitch_device = hitch
        self.lamps = lamps
        self.imu = imu
        self.vehicle = vehicle
        self.control_dt = control_dt
        self._clock: Clock = clock or WallClock()
        self.row_camera = row_camera
        self.has_own_camera = row_camera is not None
        self.localisation = GnssPose(frame, vehicle, imu, roll_compensation=roll_compensation)
        #: The wheels' odometry (``sensors/odometry.py``); None where nothing reads it (a
        #: headless run of a mission that does not follow rows in the robot's frame).
        self.odometry: WheelOdometry | None = WheelOdometry(vehicle)
        self.last_reading: GnssReading | None = None
        self.command_errors = 0
        self._body = BodyFromWheels(vehicle)
        # The last tick's wheels when all four were heard; the speed from them, worked out when
        # first asked for (the simulated robots report their true speed and never ask).
        self._heard: list[WheelMeasurement] = []
        self._measured_speed: float | None = 0.0

    @property
    def frame(self) -> FieldFrame:
        """The field frame (a new field's frame replaces it: the robot stays where it is)."""
        return self.localisation.frame

    @frame.setter
    def frame(self, frame: FieldFrame) -> None:
        self.localisation.frame = frame
        self.localisation.pose = None
        if self.odometry is not None:
            self.odometry.clear()

    def now(self) -> float:
        """The navigation clock."""
        return self._clock.now()

    def advance_period(self) -> None:
        """Nothing: the real world moves on by itself."""

    @property
    def hitch_height_m(self) -> float:
        """The hitch's last measured height."""
        return self.hitch_device.hitch_height_m

    @property
    def speed_mps(self) -> float:
        """The robot middle's speed from the wheels' measured angles and speeds (the last tick
        all four were heard)."""
        if self._measured_speed is None:
            heard = self._heard
            bv = self._body([w.angle_rad for w in heard], [w.speed_mps for w in heard])
            self._measured_speed = math.hypot(bv.vx_mps, bv.vy_mps)
        return self._measured_speed

    def truth(self) -> Pose | None:
        """No truth on a real robot."""
        return None

    def place(self, pose: Pose) -> bool:
        """A real robot is driven there by the operator."""
        return False

    def poll(self) -> None:
        """Take what the devices sent since the last tick (nothing here: a device that needs
        polling says so in its robot)."""

    def sense(
        self, remote: RemoteControl, link_age_s: float = 0.0, console_estop: bool = False
    ) -> Sensed:
        """Poll the receiver, the wheel modules, the IMU, the camera and the hitch sensor."""
        t = self.now()
        self.poll()
        wheels = self.wheels.measurements(t)
        sensed = perceive(
            t,
            self.localisation,
            self.gnss_source,
            wheels,
            self.wheels.silence_s(t),
            self.row_camera,
            remote,
            link_age_s,
            console_estop,
            self.hitch_height_m,
            self.odometry,
        )
        self.last_reading = self.localisation.last_reading
        heard = [w for w in wheels if w is not None]
        if len(heard) == len(wheels):
            self._heard, self._measured_speed = heard, None
        return sensed

    def actuate(self, act: Actuation) -> None:
        """Send the tick's wheel commands, the hitch valve and the lamps."""
        sp = act.setpoints
        try:
            self.wheels.command(sp.angles_rad, sp.speeds_mps, act.steer_valves, act.drive_valves)
        except ValueError as exc:
            # A value the message cannot carry is a bug upstream: never send it clipped.
            self.command_errors += 1
            if self.command_errors == 1:
                log.error("wheel command not sent (%s): valves to neutral", exc)
            self.wheels.neutral()
        self.hitch_device.command_hitch(act.hitch_valve)
        self.lamps.command_lamps(act.lamps)

    def neutral(self) -> None:
        """Every valve to neutral now: the wheel modules' and the hitch's."""
        self.wheels.neutral()
        self.hitch_device.command_hitch(0)

    def close(self) -> None:
        """Stop the devices' threads and close their ports and buses (each device once)."""
        parts: list[object] = []
        for part in (
            self.gnss_source,
            self.wheels,
            self.hitch_device,
            self.lamps,
            self.imu,
            self.row_camera,
        ):
            if part is not None and not any(part is q for q in parts):
                parts.append(part)
        for device in parts:
            close = getattr(device, "close", None)
            if close is not None:
                with contextlib.suppress(Exception):
                    close()
