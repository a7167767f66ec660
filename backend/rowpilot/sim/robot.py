"""The embedded simulator as a robot: the platform's truth and devices behind the same two calls
hardware answers — ``sense`` (what the sensors report) and ``actuate`` (valve commands).

:class:`SimPlatform` is the simulated world: the truth (pose, terrain tilt), four hydraulic wheel
modules, the hitch, the GNSS receiver, the IMU and the row camera's captures, stepped on its own
clock. Two robots drive it:

* :class:`SimRobot` (here) calls the platform's devices directly — the headless simulation's
  fast path;
* ``sim.protocol_robot.ProtocolSimRobot`` is the hardware robot (``hw.robot.HardwareRobot``:
  NMEA 0183 and CAN) with the platform on the other side of the protocols — python-can's
  virtual bus, NMEA bytes — the live server's default.

The platform keeps its own clock: ``advance_period`` moves the dynamics one control period on
(the live server calls it once per wall-clock period, the headless simulation as fast as it
can). GNSS epochs fall on the clock's steps; a reading arrives ``latency`` after its epoch, and
the control tick runs when it arrives.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

from rowpilot.clock import SimClock
from rowpilot.devices import DeviceRobot
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.sensors.gnss import GnssPose, GnssSim, GnssSimParams, GnssSource
from rowpilot.sensors.imu import ImuParams, ImuSim
from rowpilot.sensors.odometry import WheelOdometry
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.sim.terrain import Terrain
from rowpilot.vehicle.hitch import HitchSim
from rowpilot.vehicle.hydraulics import WheelMeasurement, WheelModuleFaults, WheelModuleSim
from rowpilot.vehicle.kinematics import BodyFromWheels
from rowpilot.vehicle.params import VehicleParams

#: Put within this of where it stands (and of its heading), the robot has not moved.
_SAME_PLACE_M = 0.01
_SAME_HEADING_RAD = 1e-3


class SimPlatform:
    """The simulated platform: truth, four hydraulic wheel modules, the hitch, the GNSS
    receiver, the IMU, the terrain's tilt and, if given one, the row camera (it takes its images
    from the true pose on the dynamics steps).

    The wheel modules and the hitch are driven either by the held valve openings
    (``steer``, ``drive``, ``hitch_valve``: :class:`SimRobot`) or, when ``device_step`` is set,
    by that hook, called at the start of every dynamics step with the time (the CAN nodes take
    their commands off the bus and step the modules and the hitch themselves).

    Args:
        vehicle, frame, gnss, pose: the platform, the field frame, the receiver, the start pose.
        seed: seeds every random source.
        dynamics_dt_s: the longest dynamics step.
        terrain: the field's tilt (default flat; ``roll_deg`` adds a constant roll).
        roll_deg: constant roll of the robot, positive = left side up.
        wheel_faults: faults per wheel module (index → faults), from the start.
        row_camera: the simulated row camera.
        imu: the simulated IMU.
        start: take the first GNSS epoch and step to its arrival now; False: the caller sets
            ``device_step`` first and calls :meth:`start`.
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        frame: FieldFrame,
        gnss: GnssSimParams,
        pose: Pose,
        *,
        seed: int = 0,
        dynamics_dt_s: float = 0.02,
        terrain: Terrain | None = None,
        roll_deg: float = 0.0,
        wheel_faults: Mapping[int, WheelModuleFaults] | None = None,
        row_camera: RowCameraSource | None = None,
        imu: ImuParams | None = None,
        start: bool = True,
    ) -> None:
        self.vehicle = vehicle
        self.row_camera = row_camera
        self.frame = frame
        period = 1.0 / gnss.rate_hz
        # The largest step no longer than dynamics_dt_s that divides the GNSS period, so
        # control ticks and GNSS epochs fall on dynamics steps.
        self.substeps = max(1, math.ceil(period / dynamics_dt_s - 1e-9))
        dt = period / self.substeps
        self.latency_steps = round(gnss.latency_s / dt)
        if not 0 <= self.latency_steps < self.substeps:
            raise ValueError("GNSS latency must be shorter than one GNSS period")
        self.control_dt = period
        self.clock = SimClock(dt)
        rng = random.Random(seed)
        seeds = [rng.randrange(2**32) for _ in range(6)]
        self.gnss_params = params = replace(gnss, latency_s=self.latency_steps * dt)
        self.gnss = GnssSim(params, vehicle, frame, random.Random(seeds[0]))
        self.modules = [WheelModuleSim(vehicle, dt, random.Random(seeds[1 + i])) for i in range(4)]
        for i, faults in (wheel_faults or {}).items():
            self.modules[i].faults = faults
        self.hitch = HitchSim(vehicle)
        self.body = BodyFromWheels(vehicle)
        base = terrain or Terrain()
        self.terrain = replace(base, roll_rad=base.roll_rad + math.radians(roll_deg))
        # The last seed of the six drawn: the streams above are those of runs without an IMU.
        self.imu = ImuSim(imu or ImuParams(), random.Random(seeds[5]))
        self.pose = pose
        self.speed_mps = 0.0
        self.steer = [0.0] * 4
        self.drive = [0.0] * 4
        self.hitch_valve = 0
        self.device_step: Callable[[float], None] | None = None
        self.roll_rad, self.pitch_rad = self.terrain.attitude(pose.heading)
        if start:
            self.start()

    def start(self) -> None:
        """The first epoch, and the dynamics up to its arrival: the first tick has a reading."""
        self.gnss.sample(0.0, self.pose, self.roll_rad, self.pitch_rad)
        self.imu.sample(0.0, self.roll_rad, self.pitch_rad)
        self.advance(self.latency_steps)

    def advance(self, steps: int) -> None:
        """Move the dynamics ``steps`` steps on."""
        clock = self.clock
        dt = clock.dt_s
        mods = self.modules
        terrain = self.terrain
        imu = self.imu
        for _ in range(steps):
            hook = self.device_step
            if hook is None:
                for m, sv, dv in zip(mods, self.steer, self.drive, strict=True):
                    m.step(sv, dv)
            else:
                hook(clock.now())
            bv = self.body([m.angle_rad for m in mods], [m.ground_speed_mps for m in mods])
            p = self.pose
            th = p.heading + 0.5 * bv.yaw_rate_rad_s * dt
            c, s = math.cos(th), math.sin(th)
            self.pose = Pose(
                p.x + (c * bv.vx_mps - s * bv.vy_mps) * dt,
                p.y + (s * bv.vx_mps + c * bv.vy_mps) * dt,
                p.heading + bv.yaw_rate_rad_s * dt,
            )
            self.speed_mps = math.hypot(bv.vx_mps, bv.vy_mps)
            if hook is None:
                self.hitch.step(self.hitch_valve, dt)
            t = clock.advance()
            if not terrain.flat:
                self.roll_rad, self.pitch_rad = terrain.attitude(self.pose.heading)
            if t >= self.gnss.next_epoch_s - 1e-9:
                self.gnss.sample(self.gnss.next_epoch_s, self.pose, self.roll_rad, self.pitch_rad)
            if t >= imu.next_sample_s - 1e-9:
                imu.sample(t, self.roll_rad, self.pitch_rad)
            cam = self.row_camera
            if cam is not None and t >= cam.next_capture_s - 1e-9:
                cam.capture(t, self.pose)

    def advance_period(self) -> None:
        """Move the dynamics on by one control period."""
        self.advance(self.substeps)

    def place(self, pose: Pose) -> None:
        """Put the robot somewhere (the simulator's stand-in for driving it there). Put
        elsewhere, the GNSS readings measured before and still on their way are dropped: they
        tell of where it was (put where it stands, they are its own)."""
        old = self.pose
        moved = (
            math.hypot(pose.x - old.x, pose.y - old.y) > _SAME_PLACE_M
            or abs(math.remainder(pose.heading - old.heading, 2.0 * math.pi)) > _SAME_HEADING_RAD
        )
        self.pose = pose
        if moved:
            self.gnss.discard_queued()


class SimulatedRobot:
    """What the robots driving a :class:`SimPlatform` share: the truth, placing, and the
    simulated row camera the live server hands them for a camera mission (a robot that has a
    camera device of its own keeps that one: ``has_own_camera``)."""

    platform: SimPlatform
    simulated: bool = True
    has_own_camera: bool = False
    _camera: RowCameraSource | None = None
    localisation: GnssPose  # the device robot's
    odometry: WheelOdometry | None  # the device robot's

    @property
    def hitch(self) -> HitchSim:
        """The simulated hitch."""
        return self.platform.hitch

    def place(self, pose: Pose) -> bool:
        """Put the robot somewhere (the simulator's stand-in for driving it there). The clock
        runs on; the position estimate waits for the next reading from the new place, and the
        odometry filter starts again there."""
        self.platform.place(pose)
        self.localisation.pose = None
        if self.odometry is not None:
            self.odometry.clear()
        return True

    @property
    def pose(self) -> Pose:
        """The true pose."""
        return self.platform.pose

    @property
    def modules(self) -> list[WheelModuleSim]:
        """The simulated wheel modules (fault knobs)."""
        return self.platform.modules

    @property
    def clock(self) -> SimClock:
        """The simulated clock."""
        return self.platform.clock

    @property
    def row_camera(self) -> RowCameraSource | None:
        """The row camera navigation polls."""
        return self._camera

    @row_camera.setter
    def row_camera(self, camera: RowCameraSource | None) -> None:
        # The platform takes the images from the true pose; the robot hands the detections on.
        self._camera = camera
        self.platform.row_camera = camera

    @property
    def speed_mps(self) -> float:
        """The robot middle's true speed."""
        return self.platform.speed_mps

    def now(self) -> float:
        """Simulated time."""
        return self.platform.clock.now()

    def truth(self) -> Pose:
        """The true pose."""
        return self.platform.pose


class SimWheelModules:
    """The platform's four wheel modules as a robot's device (``devices.WheelModules``), called
    directly: their measurements as read this tick, how long each has been silent, and the
    valve openings held until the next tick (the simulated modules close no loop of their own:
    the setpoints are WheelAngleControl's and WheelSpeedControl's to follow)."""

    def __init__(self, platform: SimPlatform) -> None:
        self.platform = platform
        self._last_heard = [0.0] * len(platform.modules)

    def measurements(self, now_s: float) -> tuple[WheelMeasurement | None, ...]:
        out = []
        for i, m in enumerate(self.platform.modules):
            meas = m.measurement()
            if meas is not None:
                self._last_heard[i] = now_s
            out.append(meas)
        return tuple(out)

    def silence_s(self, now_s: float) -> tuple[float, ...]:
        return tuple(now_s - t for t in self._last_heard)

    def command(
        self,
        angles_rad: Sequence[float | None],
        speeds_mps: Sequence[float | None],
        steer_valves: Sequence[float | None] | None = None,
        drive_valves: Sequence[float | None] | None = None,
    ) -> None:
        p = self.platform
        if steer_valves is not None:
            p.steer = steer_valves  # type: ignore[assignment]
        if drive_valves is not None:
            p.drive = drive_valves  # type: ignore[assignment]

    def neutral(self) -> None:
        self.platform.steer = [0.0] * 4
        self.platform.drive = [0.0] * 4


class SimImplements:
    """The platform's hitch and lamps as a robot's devices (``devices.Hitch``,
    ``devices.Lamps``): the hitch sensor reads the height exactly; the valve is held until the
    next tick; the lamps are kept as switched (the simulator shows them in telemetry only)."""

    def __init__(self, platform: SimPlatform) -> None:
        self.platform = platform
        self.lamps: dict[str, bool] = {}

    @property
    def hitch_height_m(self) -> float:
        return self.platform.hitch.height_m

    def command_hitch(self, valve: int) -> None:
        self.platform.hitch_valve = valve

    def command_lamps(self, lamps: Mapping[str, bool]) -> None:
        self.lamps = dict(lamps)


class SimRobot(SimulatedRobot, DeviceRobot):
    """The simulated platform with its devices called directly (``SimWheelModules``,
    ``SimImplements``, the receiver and the IMU; no bus, no NMEA unless ``gnss_source`` wraps
    the receiver): the headless simulation's fast path. ``sense`` and ``actuate`` are
    ``devices.DeviceRobot``'s, as the hardware robot's.

    Args:
        platform: the simulated platform.
        gnss_source: wraps the platform's receiver (``rowpilot simulate --gnss-nmea``: the
            NMEA loopback); default: its readings as they are.
        row_camera: a camera device of the robot's own (``hw.capture.CaptureRowCamera``);
            default: none, until the live server hands it the simulated one.
        roll_compensation: correct the antenna positions with the IMU's roll and pitch.
    """

    def __init__(
        self,
        platform: SimPlatform,
        *,
        gnss_source: Callable[[SimPlatform], GnssSource] | None = None,
        row_camera: RowCameraSource | None = None,
        roll_compensation: bool = True,
    ) -> None:
        self.platform = platform
        implements = SimImplements(platform)
        DeviceRobot.__init__(
            self,
            gnss_source(platform) if gnss_source is not None else platform.gnss,
            SimWheelModules(platform),
            implements,
            implements,
            frame=platform.frame,
            vehicle=platform.vehicle,
            control_dt=platform.control_dt,
            clock=platform.clock,
            imu=platform.imu,
            roll_compensation=roll_compensation,
        )
        self.row_camera = row_camera
        self.has_own_camera = row_camera is not None

    @property
    def gnss(self) -> GnssSim:
        """The simulated receiver."""
        return self.platform.gnss

    def advance_period(self) -> None:
        """Move the dynamics on by one control period with the valves held."""
        self.platform.advance_period()

    def close(self) -> None:
        """Nothing to release (the row camera is its owner's to close)."""
