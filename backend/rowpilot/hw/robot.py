"""The robot over its standard protocols: NMEA 0183 from the GNSS receiver, ISO 11783-style CAN
to the wheel modules, the hitch, the lamps and the IMU (paper §2.2) — for the real platform and
for the embedded simulator alike.

* :class:`HardwareRobot` implements ``rowpilot.robot.Robot`` over a
  :class:`~rowpilot.sensors.gnss.GnssSource` (``open_gnss(url)``: serial, TCP, UDP, file),
  :class:`~rowpilot.hw.can_nodes.CanWheelModules`, :class:`~rowpilot.hw.can_nodes.CanImplements`
  and :class:`~rowpilot.hw.can_nodes.CanImu`, and optionally a row camera (``hw.capture``). It
  gives the navigator the same ``Sensed`` as the simulator: the pose from
  :class:`~rowpilot.sensors.gnss.GnssPose` (roll-compensated), the wheel modules' feedback and
  their silence (a module silent for 200 ms is StopOnEmergency's ``can`` source).
* ``sim.protocol_robot.ProtocolSimRobot`` is the same class with the simulated platform on the
  other side of the protocols; this module never builds on the simulator.

Choosing one is the composition root's work (``api/system.py``, ``sim/simulation.py``).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os

import can

from rowpilot.clock import Clock, WallClock
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.hw.can_nodes import (
    CanImplements,
    CanImu,
    CanWheelModules,
    open_bus,
)
from rowpilot.hw.gnss import (
    open_gnss,
)
from rowpilot.robot import Actuation, RemoteControl, Sensed, perceive
from rowpilot.sensors.gnss import GnssPose, GnssReading, GnssSource
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.vehicle.kinematics import BodyFromWheels
from rowpilot.vehicle.params import VehicleParams

log = logging.getLogger("rowpilot.hw")

_channels = itertools.count()


def parse_can(spec: str) -> tuple[str, str]:
    """``INTERFACE:CHANNEL`` (``socketcan:can0``, ``virtual:rowpilot``) as python-can's
    interface and channel.

    Raises:
        ValueError: no interface or no channel.
    """
    interface, sep, channel = spec.partition(":")
    if not (sep and interface and channel):
        raise ValueError(
            f"CAN bus {spec!r}: expected INTERFACE:CHANNEL, e.g. socketcan:can0 or virtual:rowpilot"
        )
    return interface, channel


def private_channel() -> str:
    """A virtual CAN channel name no other simulation in this process uses."""
    return f"rowpilot-sim-{os.getpid()}-{next(_channels)}"


# --- the robot -------------------------------------------------------------------------------


class HardwareRobot:
    """The robot over NMEA 0183 and CAN (implements ``rowpilot.robot.Robot``).

    ``sense`` polls the GNSS source (through :class:`GnssPose`: roll and pitch from the
    receiver's ``$PSSN,HRP`` when it reports them, else from the CAN IMU), the wheel modules'
    feedback and silence, and the row camera; ``actuate`` sends each tick's wheel commands
    (setpoints and valve openings), the hitch valve and the lamps; ``neutral`` puts every valve
    in neutral at once.

    Args:
        gnss: the receiver (``open_gnss(url)``), or any GnssSource.
        wheels, implements: the CAN adapters of the wheel modules and of the hitch and lamps.
        frame: the field frame positions are taken into.
        vehicle: the platform's dimensions (antenna lever arms, wheel positions).
        control_dt: the control period (the receiver's 10 Hz).
        clock: the navigation clock (monotonic for hardware, the simulated one behind
            ``sim.protocol_robot.ProtocolSimRobot``); the adapters must stamp with the same
            clock.
        imu: the CAN IMU, if fitted.
        row_camera: the row camera (``hw.capture.CaptureRowCamera``), if any.
        roll_compensation: correct the antenna positions for roll and pitch.
        poll_bus: take the CAN frames off the bus in ``sense`` (the simulator, deterministic);
            False: the adapters' receive threads do (hardware).
    """

    def __init__(
        self,
        gnss: GnssSource,
        wheels: CanWheelModules,
        implements: CanImplements,
        *,
        frame: FieldFrame,
        vehicle: VehicleParams,
        control_dt: float = 0.1,
        clock: Clock | None = None,
        imu: CanImu | None = None,
        row_camera: RowCameraSource | None = None,
        roll_compensation: bool = True,
        poll_bus: bool = False,
    ) -> None:
        self.gnss = gnss
        self.wheels = wheels
        self.implements = implements
        self.imu = imu
        self.vehicle = vehicle
        self.control_dt = control_dt
        self._clock: Clock = clock or WallClock()
        self.row_camera = row_camera
        self.poll_bus = poll_bus
        self.localisation = GnssPose(frame, vehicle, imu, roll_compensation=roll_compensation)
        self.last_reading: GnssReading | None = None
        self.command_errors = 0
        self._body = BodyFromWheels(vehicle)
        self._measured_speed = 0.0

    @property
    def frame(self) -> FieldFrame:
        """The field frame (a new field's frame replaces it: the robot stays where it is)."""
        return self.localisation.frame

    @frame.setter
    def frame(self, frame: FieldFrame) -> None:
        self.localisation.frame = frame
        self.localisation.pose = None

    def now(self) -> float:
        """The navigation clock."""
        return self._clock.now()

    def advance_period(self) -> None:
        """Nothing: the real world moves on by itself."""

    @property
    def hitch_height_m(self) -> float:
        """The hitch controller's last reported height (nan before it or on a sensor fault)."""
        return self.implements.hitch_height_m

    @property
    def speed_mps(self) -> float:
        """The robot middle's speed from the wheels' measured angles and speeds."""
        return self._measured_speed

    def truth(self) -> Pose | None:
        """No truth on a real robot."""
        return None

    def place(self, pose: Pose) -> bool:
        """A real robot is driven there by the operator."""
        return False

    def sense(
        self, remote: RemoteControl, link_age_s: float = 0.0, console_estop: bool = False
    ) -> Sensed:
        """Poll the receiver, the bus and the camera."""
        t = self._clock.now()
        if self.poll_bus:
            self.wheels.poll()
            self.implements.poll()
            if self.imu is not None:
                self.imu.poll()
        wheels = self.wheels.measurements(t)
        sensed = perceive(
            t,
            self.localisation,
            self.gnss,
            wheels,
            self.wheels.silence_s(t),
            self.row_camera,
            remote,
            link_age_s,
            console_estop,
        )
        self.last_reading = self.localisation.last_reading
        heard = [w for w in wheels if w is not None]
        if len(heard) == len(wheels):
            bv = self._body([w.angle_rad for w in heard], [w.speed_mps for w in heard])
            self._measured_speed = math.hypot(bv.vx_mps, bv.vy_mps)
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
        self.implements.command_hitch(act.hitch_valve)
        self.implements.command_lamps(act.lamps)

    def neutral(self) -> None:
        """Every valve to neutral now: the wheel modules' and the hitch's."""
        self.wheels.neutral()
        self.implements.command_hitch(0)

    def close(self) -> None:
        """Stop the receiver's and the adapters' threads and close their ports and buses."""
        for part in (self.gnss, self.wheels, self.implements, self.imu, self.row_camera):
            close = getattr(part, "close", None)
            if close is not None:
                with contextlib.suppress(Exception):
                    close()


# --- builders --------------------------------------------------------------------------------


def hardware_robot(
    frame: FieldFrame,
    vehicle: VehicleParams,
    *,
    gnss_url: str,
    can_spec: str,
    row_camera: RowCameraSource | None = None,
    roll_compensation: bool = True,
    control_dt: float = 0.1,
    gnss_latency_s: float = 0.0,
) -> HardwareRobot:
    """The real robot: the receiver at ``gnss_url``, the controllers on the bus ``can_spec``
    (``socketcan:can0``), every adapter with a receive thread, on the monotonic clock.

    Raises:
        ValueError: a malformed URL or bus.
        OSError (serial.SerialException is one): a bus, port or file that does not open.
    """
    interface, channel = parse_can(can_spec)
    clock = WallClock()
    kernel = interface == "socketcan"  # identifier filters in the kernel
    opened: list[object] = []
    try:
        try:
            wheels = CanWheelModules(open_bus(interface, channel), clock=clock, bus_filters=kernel)
            opened.append(wheels)
            implements = CanImplements(
                open_bus(interface, channel), clock=clock, bus_filters=kernel
            )
            opened.append(implements)
            imu = CanImu(open_bus(interface, channel), clock=clock, bus_filters=kernel)
            opened.append(imu)
        except (OSError, can.CanError) as exc:
            raise OSError(f"cannot open the CAN bus {can_spec}: {exc}") from exc
        gnss = open_gnss(gnss_url, clock=clock, latency_s=gnss_latency_s)
    except BaseException:
        for part in opened:
            with contextlib.suppress(Exception):
                part.close()  # type: ignore[attr-defined]
        raise
    wheels.start()
    implements.start()
    imu.start()
    return HardwareRobot(
        gnss,
        wheels,
        implements,
        frame=frame,
        vehicle=vehicle,
        control_dt=control_dt,
        clock=clock,
        imu=imu,
        row_camera=row_camera,
        roll_compensation=roll_compensation,
    )
