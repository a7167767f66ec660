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

Choosing one is ``compose.py``'s work, for the server and the headless simulation alike.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os

import can

from rowpilot.clock import Clock, WallClock
from rowpilot.devices import DeviceRobot
from rowpilot.geometry import FieldFrame
from rowpilot.hw.can_nodes import (
    CanImplements,
    CanImu,
    CanWheelModules,
    open_bus,
)
from rowpilot.hw.gnss import (
    open_gnss,
)
from rowpilot.sensors.gnss import GnssSource
from rowpilot.sensors.row_camera import RowCameraSource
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


class HardwareRobot(DeviceRobot):
    """The robot over NMEA 0183 and CAN (``devices.DeviceRobot`` with the CAN devices).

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
        super().__init__(
            gnss,
            wheels,
            implements,
            implements,
            frame=frame,
            vehicle=vehicle,
            control_dt=control_dt,
            clock=clock or WallClock(),
            imu=imu,
            row_camera=row_camera,
            roll_compensation=roll_compensation,
        )
        self.can_wheels = wheels
        self.implements = implements
        self.can_imu = imu
        self.poll_bus = poll_bus

    @property
    def gnss(self) -> GnssSource:
        """The receiver navigation reads."""
        return self.gnss_source

    def poll(self) -> None:
        """Take the CAN frames off the bus (the simulator's deterministic way; on hardware the
        adapters' receive threads do)."""
        if self.poll_bus:
            self.can_wheels.poll()
            self.implements.poll()
            if self.can_imu is not None:
                self.can_imu.poll()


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
