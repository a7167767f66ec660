"""The robot over its standard protocols: NMEA 0183 from the GNSS receiver, ISO 11783-style CAN
to the wheel modules, the hitch, the lamps and the IMU (paper §2.2) — for the real platform and
for the embedded simulator alike.

* :class:`HardwareRobot` implements ``sim.robot.Robot`` over a
  :class:`~rowpilot.sensors.gnss.GnssSource` (``open_gnss(url)``: serial, TCP, UDP, file),
  :class:`~rowpilot.hw.can_nodes.CanWheelModules`, :class:`~rowpilot.hw.can_nodes.CanImplements`
  and :class:`~rowpilot.hw.can_nodes.CanImu`, and optionally a row camera (``hw.capture``). It
  gives the navigator the same ``Sensed`` as the simulator: the pose from
  :class:`~rowpilot.sensors.gnss.GnssPose` (roll-compensated), the wheel modules' feedback and
  their silence (a module silent for 200 ms is StopOnEmergency's ``can`` source).
* :class:`ProtocolSimRobot` is the same class with the simulated platform on the other side of
  the protocols: the platform's controllers (:class:`SimBusNodes`) on python-can's virtual bus,
  stepped with the dynamics in the caller's thread (deterministic), and its receiver either read
  directly, or through NMEA bytes (:func:`nmea_loopback`, in the same thread), or over a TCP
  socket (``NmeaTcpServer`` + ``open_gnss``). Only the far side of the protocols differs from
  the real robot.

Choosing one is the composition root's work (``api/system.py``, ``sim/simulation.py``).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import time
from collections import deque
from collections.abc import Callable

import can

from rowpilot.behaviours.base import RemoteControl, Sensed
from rowpilot.clock import Clock, WallClock
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.hw.can_nodes import (
    CanImplements,
    CanImu,
    CanWheelModules,
    SimHitchNode,
    SimImuNode,
    SimLampNode,
    SimWheelModuleNode,
    open_bus,
)
from rowpilot.hw.gnss import (
    Attitude,
    NmeaGnssSource,
    NmeaLoopbackSource,
    SimNmeaReceiver,
    open_gnss,
)
from rowpilot.hw.nmea import NmeaEpoch
from rowpilot.navigator import Actuation
from rowpilot.sensors.gnss import GnssPose, GnssReading, GnssSource
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.sim.robot import SimPlatform, SimulatedRobot
from rowpilot.vehicle.hitch import HitchSim
from rowpilot.vehicle.kinematics import BodyFromWheels
from rowpilot.vehicle.params import VehicleParams

log = logging.getLogger("rowpilot.hw")

#: How long the embedded simulator waits for its own NMEA to come back over its TCP port
#: before the control tick goes on without it (loopback delivers in well under 1 ms).
ECHO_WAIT_S = 0.05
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


# --- GNSS through NMEA bytes ------------------------------------------------------------------


class NmeaLoopbackEpochs(NmeaLoopbackSource):
    """:class:`~rowpilot.hw.gnss.NmeaLoopbackSource` that also hands over the parsed epochs
    (an ``EpochSource``), so the roll and pitch written into ``$PSSN,HRP`` reach
    :class:`~rowpilot.sensors.gnss.GnssPose` as a receiver's would."""

    def poll_epochs(self, now_s: float) -> list[tuple[NmeaEpoch | None, GnssReading]]:
        """The inner source's readings since the last poll, after the NMEA round trip, with
        their epochs."""
        source = self.source
        if source is None:  # staleness counts from the first poll, on the sim clock
            source = self.source = NmeaGnssSource(
                None, latency_s=self.receiver.params.latency_s, start_s=now_s
            )
        for r in self.inner.poll(now_s):
            att = self.attitude(r.t_s) if self.attitude is not None else Attitude()
            data = self.receiver.encode(r, roll_rad=att.roll_rad, pitch_rad=att.pitch_rad)
            if self.on_bytes is not None:
                self.on_bytes(data)
            source.feed(data, r.received_s, end_of_epoch=True)
        return source.poll_epochs(now_s)


def nmea_loopback(
    platform: SimPlatform, on_bytes: Callable[[bytes], object] | None = None
) -> NmeaLoopbackEpochs:
    """The platform's receiver as NMEA bytes parsed back (deterministic, same thread); its
    ``$PSSN,HRP`` carries the simulated IMU's roll and pitch (a receiver with an IMU).
    ``on_bytes`` sees every epoch's bytes (e.g. ``NmeaTcpServer.send``)."""
    imu = platform.imu

    def attitude(t_s: float) -> Attitude:
        a = imu.latest(t_s)
        return Attitude(a.roll_rad, a.pitch_rad) if a is not None else Attitude(math.nan, math.nan)

    return NmeaLoopbackEpochs(
        platform.gnss, SimNmeaReceiver(platform.gnss_params), attitude=attitude, on_bytes=on_bytes
    )


# --- the simulator's controllers on the bus --------------------------------------------------


class SimBusHub:
    """The simulated controllers' one connection to the bus: a single python-can bus shared by
    all of them, each controller with a port of its own (a ``can.BusABC``) that sees every
    frame on the bus and every frame its siblings send.

    python-can's virtual bus copies each frame into every other bus on the channel; with seven
    simulated controllers on buses of their own that copying, and the receiving and discarding
    of one another's frames, took 4 ms of every 10 Hz tick. Behind one connection the
    navigation side's adapters (each on its own bus, as on the robot) see the same frames.
    """

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.ports: list[_HubPort] = []

    def port(self) -> can.BusABC:
        """A new controller's port."""
        p = _HubPort(self)
        self.ports.append(p)
        return p

    def pump(self) -> None:
        """Hand the frames waiting on the bus to every port."""
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            for p in self.ports:
                p.queue.append(msg)

    def send(self, msg: can.Message, sender: _HubPort) -> None:
        """Put a frame on the bus (its siblings see it too, as on a real bus)."""
        self.bus.send(msg)
        for p in self.ports:
            if p is not sender:
                p.queue.append(msg)

    def close(self) -> None:
        """Shut the ports and the bus down."""
        for p in self.ports:
            p.shutdown()
        self.bus.shutdown()


class _HubPort(can.BusABC):
    """One simulated controller's port on a :class:`SimBusHub`."""

    def __init__(self, hub: SimBusHub) -> None:
        self.hub = hub
        self.queue: deque[can.Message] = deque()
        super().__init__(channel="sim-hub")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self.queue:
            self.hub.pump()
        return (self.queue.popleft() if self.queue else None), False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.hub.send(msg, self)


class SimBusNodes:
    """The simulated platform's controllers on a CAN bus: the four wheel modules, the hitch
    valve controller, the lamp controller and the IMU, each with a bus of its own.

    :meth:`step` is the platform's ``device_step``: at every dynamics step the nodes take their
    commands off the bus, drive the modules and the hitch, and send their feedback.
    Fault knobs: ``wheels[i].silent`` / ``.deaf``, ``hitch.silent``, ``imu.silent``.

    Args:
        platform: the simulated platform.
        bus: makes each controller's bus (default on the robot: :meth:`SimBusHub.port`).
    """

    def __init__(self, platform: SimPlatform, bus: Callable[[], can.BusABC]) -> None:
        v = platform.vehicle
        dt = platform.clock.dt_s
        self._dt = dt
        self.wheels = [
            SimWheelModuleNode(bus(), i, m, v, dt) for i, m in enumerate(platform.modules)
        ]
        self.hitch = SimHitchNode(bus(), platform.hitch)
        self.lamps = SimLampNode(bus())
        self.imu = SimImuNode(bus(), platform.imu)

    def step(self, now_s: float) -> None:
        """One dynamics step of every controller."""
        for w in self.wheels:
            w.step(now_s)
        self.hitch.step(now_s, self._dt)
        self.lamps.step(now_s)
        self.imu.step(now_s)

    def close(self) -> None:
        """Shut every node's bus down."""
        for n in (*self.wheels, self.hitch, self.lamps, self.imu):
            n.close()


# --- the robot -------------------------------------------------------------------------------


class HardwareRobot:
    """The robot over NMEA 0183 and CAN (implements ``sim.robot.Robot``).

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
            :class:`ProtocolSimRobot`); the adapters must stamp with the same clock.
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
        loc = self.localisation
        loc.update(self.gnss, t)
        self.last_reading = loc.last_reading
        wheels = self.wheels.measurements(t)
        heard = [w for w in wheels if w is not None]
        if len(heard) == len(wheels):
            bv = self._body([w.angle_rad for w in heard], [w.speed_mps for w in heard])
            self._measured_speed = math.hypot(bv.vx_mps, bv.vy_mps)
        cam = self.row_camera
        return Sensed(
            t_s=t,
            pose=loc.pose,
            gnss_quality=loc.quality,
            gnss_age_s=t - loc.last_fix_t_s,
            wheels=wheels,
            wheel_silence_s=self.wheels.silence_s(t),
            remote=remote,
            link_age_s=link_age_s,
            console_estop=console_estop,
            row_images=cam.poll(t) if cam is not None else (),
        )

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


class ProtocolSimRobot(HardwareRobot, SimulatedRobot):
    """The hardware robot with the simulated platform behind the protocols: its controllers
    on python-can's virtual bus (stepped with the dynamics, in the caller's thread), its IMU
    there too, and its receiver read directly, through NMEA bytes, or over TCP.

    Args:
        platform: the simulated platform, not started yet (``SimPlatform(..., start=False)``).
        channel: the virtual CAN channel (default: a private one).
        gnss_source: what navigation reads, built on the platform (default: the platform's
            receiver directly; :func:`nmea_loopback` for NMEA bytes; or ``open_gnss(url)``).
        emitter: an NMEA loopback whose bytes go out (``NmeaTcpServer.send``) while navigation
            reads another source; pumped after every period.
        await_echo: navigation reads the emitter's own TCP port: wait (up to
            :data:`ECHO_WAIT_S`) for each period's epoch to come back before sensing.
        row_camera: a camera device of the robot's own (``hw.capture``); default: the live
            server hands it the simulated camera for a camera mission.
        roll_compensation: as :class:`HardwareRobot`.
    """

    def __init__(
        self,
        platform: SimPlatform,
        *,
        channel: str | None = None,
        gnss_source: Callable[[SimPlatform], GnssSource] | None = None,
        emitter: NmeaLoopbackEpochs | None = None,
        await_echo: bool = False,
        row_camera: RowCameraSource | None = None,
        roll_compensation: bool = True,
    ) -> None:
        self.platform = platform
        # The receiver first: a URL that does not open leaves no bus behind.
        gnss = gnss_source(platform) if gnss_source is not None else platform.gnss
        self.channel = channel or private_channel()
        ch = self.channel
        self.hub = SimBusHub(open_bus("virtual", ch))
        self.nodes = SimBusNodes(platform, self.hub.port)
        clock = platform.clock
        super().__init__(
            gnss,
            CanWheelModules(open_bus("virtual", ch), clock=clock),
            CanImplements(open_bus("virtual", ch), clock=clock),
            frame=platform.frame,
            vehicle=platform.vehicle,
            control_dt=platform.control_dt,
            clock=clock,
            imu=CanImu(open_bus("virtual", ch), clock=clock),
            row_camera=row_camera,
            roll_compensation=roll_compensation,
            poll_bus=True,
        )
        self.has_own_camera = row_camera is not None
        self.emitter = emitter
        self.await_echo = await_echo and isinstance(self.gnss, NmeaGnssSource)
        self.echo_timeouts = 0
        platform.device_step = self.nodes.step
        platform.start()

    @property
    def speed_mps(self) -> float:
        """The robot middle's true speed (the simulator's truth, as for SimRobot)."""
        return self.platform.speed_mps

    @property
    def hitch(self) -> HitchSim:
        """The simulated hitch."""
        return self.platform.hitch

    def truth(self) -> Pose:
        """The true pose."""
        return self.platform.pose

    def advance_period(self) -> None:
        """Step the platform's dynamics and controllers one period on; emit its NMEA."""
        self.platform.advance_period()
        if self.emitter is None:
            return
        before = self.gnss.last_epoch if isinstance(self.gnss, NmeaGnssSource) else None
        sent = len(self.emitter.poll_epochs(self.platform.clock.now()))
        if self.await_echo and sent and isinstance(self.gnss, NmeaGnssSource):
            deadline = time.perf_counter() + ECHO_WAIT_S
            while self.gnss.last_epoch is before:
                if time.perf_counter() > deadline:
                    self.echo_timeouts += 1
                    break
                time.sleep(0.0002)

    def place(self, pose: Pose) -> bool:
        """Teleport the simulated robot; the estimate waits for the next reading."""
        self.platform.place(pose)
        self.localisation.pose = None
        return True

    def close(self) -> None:
        """Close the navigation side and the simulated controllers."""
        super().close()
        if self.emitter is not None and self.emitter.source is not None:
            self.emitter.source.close()
        self.nodes.close()
        self.hub.close()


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
