"""The one place that chooses the robot: what ``rowpilot serve``'s and ``rowpilot simulate``'s
flags name (:class:`RobotChoice`), and how the embedded simulator's world is set up
(:class:`SimWorld`), made into the robot the control step drives.

* ``can="direct"``: the embedded simulator's devices called directly (``sim.robot.SimRobot``);
* ``can="sim"`` or ``"virtual:NAME"``: the hardware robot's adapters, with the embedded
  simulator's controllers on python-can's virtual bus (``sim.protocol_robot.ProtocolSimRobot``);
* any other bus (``socketcan:can0``): the real robot (``hw.robot.HardwareRobot``), with its
  receiver at ``gnss_url``.

The simulator's receiver is read as it is, as NMEA 0183 bytes parsed back (``gnss_nmea``, with
every epoch's bytes handed to ``nmea_out``: the server's NMEA port), or from ``gnss_url``. The
server (``api.system.build_system``) and the headless simulation (``headless.Simulation``) both
ask here, so ``simulate`` measures the robots that ``serve`` drives.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rowpilot.geometry import FieldFrame, Pose
from rowpilot.robot import Robot, RobotFactory
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.gnss import GnssSimParams, GnssSource
from rowpilot.sensors.gnss_sim import default_gnss
from rowpilot.sensors.imu import ImuParams
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.sim.robot import SimPlatform, SimRobot
from rowpilot.sim.terrain import Terrain
from rowpilot.vehicle.hydraulics import WheelModuleFaults
from rowpilot.vehicle.params import VehicleParams

if TYPE_CHECKING:
    from rowpilot.clock import Clock
    from rowpilot.sim.protocol_robot import ProtocolSimRobot


def is_embedded(can: str) -> bool:
    """Whether a bus names the embedded simulator (``direct``, ``sim``, ``virtual:NAME``)."""
    return can in ("sim", "direct") or can.startswith("virtual:")


@dataclass(frozen=True)
class RobotChoice:
    """Which robot, through which protocols.

    Attributes:
        can: ``direct``, ``sim``, ``virtual:NAME`` (the embedded simulator) or a real bus.
        gnss_url: the receiver's NMEA stream (``tcp://``, ``serial://``, ``file://``); the real
            robot needs one; with the simulator, it replaces the simulator's own receiver.
        gnss_nmea: the simulator's receiver through NMEA 0183 bytes, encoded and parsed back in
            the same thread (deterministic).
        nmea_out: sees every epoch's NMEA bytes from the simulator's receiver (the server's
            NMEA port); implies ``gnss_nmea`` unless ``gnss_url`` reads them back.
        echo: ``gnss_url`` is the simulator's own NMEA port: wait for each epoch to come back.
        camera_device: a camera device or file for the row camera (``hw.capture``).
        roll_compensation: correct the antenna positions with the IMU's roll and pitch.
    """

    can: str = "direct"
    gnss_url: str | None = None
    gnss_nmea: bool = False
    nmea_out: Callable[[bytes], object] | None = None
    echo: bool = False
    camera_device: str | None = None
    roll_compensation: bool = True

    @property
    def embedded(self) -> bool:
        """Whether the robot is the embedded simulator."""
        return is_embedded(self.can)

    @property
    def channel(self) -> str | None:
        """The named virtual CAN channel (None: a private one, or not on a virtual bus)."""
        return self.can.partition(":")[2] if self.can.startswith("virtual:") else None

    def describe(self, serving: str | None = None) -> str:
        """A line saying what the robot is (``serving``: where its NMEA is served)."""
        cam = f", row camera {self.camera_device}" if self.camera_device else ""
        served = f", serving its NMEA on {serving}" if serving else ""
        if not self.embedded:
            return f"the real robot: CAN {self.can}, GNSS {self.gnss_url}{cam}"
        if self.can == "direct":
            return f"the embedded simulator, called directly (no bus){served}{cam}"
        ch = self.channel
        bus = f"virtual CAN channel {ch!r}" if ch else "a private virtual CAN bus"
        if self.echo:
            source = "its own NMEA over TCP"
        elif self.gnss_url:
            source = f"GNSS from {self.gnss_url}"
        else:
            source = "its receiver through NMEA" if self.gnss_nmea else "its receiver directly"
        return f"the embedded simulator on {bus}, {source}{served}{cam}"


@dataclass(frozen=True)
class SimWorld:
    """How the embedded simulator's platform is set up (``SimPlatform``'s settings).

    Attributes:
        gnss: the simulated receiver.
        seed: seeds every random source.
        dynamics_dt_s: the longest dynamics step.
        terrain: the field's tilt (default flat).
        roll_deg: a constant roll of the robot, positive = left side up.
        wheel_faults: faults per wheel module (index → faults), from the start.
        imu: the simulated IMU (default: ``ImuParams()``).
    """

    gnss: GnssSimParams = field(default_factory=default_gnss)
    seed: int = 0
    dynamics_dt_s: float = 0.02
    terrain: Terrain | None = None
    roll_deg: float = 0.0
    wheel_faults: Mapping[int, WheelModuleFaults] | None = None
    imu: ImuParams | None = None

    def platform(
        self, vehicle: VehicleParams, frame: FieldFrame, pose: Pose, start: bool = True
    ) -> SimPlatform:
        """The simulated platform at a pose in a field's frame."""
        return SimPlatform(
            vehicle,
            frame,
            self.gnss,
            pose,
            seed=self.seed,
            dynamics_dt_s=self.dynamics_dt_s,
            terrain=self.terrain,
            roll_deg=self.roll_deg,
            wheel_faults=self.wheel_faults,
            imu=self.imu,
            start=start,
        )


def _capture(choice: RobotChoice, camera: CameraParams, clock: Clock) -> RowCameraSource | None:
    """The camera device's row camera (None without a device)."""
    if choice.camera_device is None:
        return None
    from rowpilot.hw.capture import CaptureRowCamera

    return CaptureRowCamera(choice.camera_device, camera, clock=clock, loop=True)


def simulated_robot(
    choice: RobotChoice,
    world: SimWorld,
    vehicle: VehicleParams,
    camera: CameraParams,
    frame: FieldFrame,
    pose: Pose,
) -> SimRobot | ProtocolSimRobot:
    """The embedded simulator at a pose, its devices reached as the choice says.

    Raises:
        ValueError: the choice names a real bus.
    """
    if not choice.embedded:
        raise ValueError(f"{choice.can} is a real bus, not the embedded simulator")
    # Imported here: the direct path needs no protocol layer.
    from rowpilot.sim.protocol_robot import ProtocolSimRobot, nmea_loopback

    out = choice.nmea_out
    url = choice.gnss_url
    direct = choice.can == "direct"
    platform = world.platform(vehicle, frame, pose, start=direct)
    gnss: Callable[[SimPlatform], GnssSource] | None = None
    emitter = None
    if url is not None:
        if direct:
            raise ValueError("--gnss URL needs the hardware robot's adapters: use --can sim")
        from rowpilot.hw.gnss import open_gnss

        latency = platform.gnss_params.latency_s if choice.echo else 0.0

        def gnss(p: SimPlatform) -> GnssSource:
            return open_gnss(url, clock=p.clock, latency_s=latency)

        if out is not None:
            emitter = nmea_loopback(platform, on_bytes=out)
    elif choice.gnss_nmea or out is not None:

        def gnss(p: SimPlatform) -> GnssSource:
            return nmea_loopback(p, on_bytes=out)

    own_camera = _capture(choice, camera, platform.clock)
    if direct:
        return SimRobot(
            platform,
            gnss_source=gnss,
            row_camera=own_camera,
            roll_compensation=choice.roll_compensation,
        )
    return ProtocolSimRobot(
        platform,
        channel=choice.channel,
        gnss_source=gnss,
        emitter=emitter,
        await_echo=choice.echo,
        row_camera=own_camera,
        roll_compensation=choice.roll_compensation,
    )


def robot_factory(
    choice: RobotChoice,
    vehicle: VehicleParams,
    camera: CameraParams,
    world: SimWorld | None = None,
) -> RobotFactory:
    """What makes the chosen robot in a field's frame at a pose (the live loop calls it at the
    start and whenever a field elsewhere on Earth needs a simulator in another frame).

    Raises:
        ValueError: a real bus without ``gnss_url``.
    """
    if choice.embedded:
        sim_world = world or SimWorld()

        def simulated(frame: FieldFrame, pose: Pose) -> Robot:
            return simulated_robot(choice, sim_world, vehicle, camera, frame, pose)

        return simulated

    url = choice.gnss_url
    if url is None:
        raise ValueError(f"the real robot on {choice.can} needs --gnss URL (its GNSS receiver)")

    def hardware(frame: FieldFrame, pose: Pose) -> Robot:
        from rowpilot.clock import WallClock
        from rowpilot.hw.robot import hardware_robot

        return hardware_robot(
            frame,
            vehicle,
            gnss_url=url,
            can_spec=choice.can,
            row_camera=_capture(choice, camera, WallClock()),
            roll_compensation=choice.roll_compensation,
        )

    return hardware


__all__ = ["RobotChoice", "SimWorld", "is_embedded", "robot_factory", "simulated_robot"]
