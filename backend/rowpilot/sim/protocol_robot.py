"""The hardware robot with the simulated platform behind its protocols (``ProtocolSimRobot``):
the platform's controllers (:class:`SimBusNodes`) on python-can's virtual bus, stepped with the
dynamics in the caller's thread (deterministic), and its receiver read directly, through NMEA
bytes (:func:`nmea_loopback`, in the same thread), or over a TCP socket (``NmeaTcpServer`` +
``open_gnss``). Only the far side of the protocols differs from the real robot
(``hw.robot.HardwareRobot``); the hardware side never builds on this module.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

import can

from rowpilot.hw.can_nodes import CanImplements, CanImu, CanWheelModules, open_bus
from rowpilot.hw.gnss import NmeaGnssSource
from rowpilot.hw.nmea import NmeaEpoch
from rowpilot.hw.robot import HardwareRobot, private_channel
from rowpilot.sensors.gnss import GnssReading, GnssSource
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.sim.can_nodes import SimHitchNode, SimImuNode, SimLampNode, SimWheelModuleNode
from rowpilot.sim.nmea_receiver import Attitude, NmeaLoopbackSource, SimNmeaReceiver
from rowpilot.sim.robot import SimPlatform, SimulatedRobot

#: How long the embedded simulator waits for its own NMEA to come back over its TCP port
#: before the control tick goes on without it (loopback delivers in well under 1 ms).
ECHO_WAIT_S = 0.05


# --- GNSS through NMEA bytes ------------------------------------------------------------------


class NmeaLoopbackEpochs(NmeaLoopbackSource):
    """:class:`~rowpilot.sim.nmea_receiver.NmeaLoopbackSource` that also hands over the parsed
    epochs (an ``EpochSource``), so the roll and pitch written into ``$PSSN,HRP`` reach
    :class:`~rowpilot.sensors.gnss.GnssPose` as a receiver's would."""

    def poll_epochs(self, now_s: float) -> list[tuple[NmeaEpoch | None, GnssReading]]:
        """The inner source's readings since the last poll, after the NMEA round trip, with
        their epochs."""
        return self.round_trip(now_s).poll_epochs(now_s)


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


class ProtocolSimRobot(SimulatedRobot, HardwareRobot):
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

    def close(self) -> None:
        """Close the navigation side and the simulated controllers."""
        super().close()
        if self.emitter is not None and self.emitter.source is not None:
            self.emitter.source.close()
        self.nodes.close()
        self.hub.close()
