"""The embedded simulator as a robot: the platform's truth and devices behind the same two calls
hardware will answer — ``sense`` (what the sensors report) and ``actuate`` (valve commands).

The simulated robot keeps its own clock: ``advance_period`` moves the dynamics one control period
on (the live server calls it once per wall-clock period, the headless simulation as fast as it
can). GNSS epochs fall on the clock's steps; a reading arrives ``latency`` after its epoch, and the
control tick runs when it arrives.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Protocol

from rowpilot.behaviours.base import RemoteControl, Sensed
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.navigator import Actuation
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssReading, GnssSim, GnssSimParams, pose_from_reading
from rowpilot.sensors.row_camera import RowCameraSource
from rowpilot.sim.clock import SimClock
from rowpilot.vehicle.hitch import HitchSim
from rowpilot.vehicle.hydraulics import WheelModuleFaults, WheelModuleSim
from rowpilot.vehicle.kinematics import BodyFromWheels
from rowpilot.vehicle.params import VehicleParams


class Robot(Protocol):
    """What the control loop needs of a robot, simulated or real (a hardware adapter implements
    the same calls over NMEA and CAN)."""

    control_dt: float
    frame: FieldFrame
    last_reading: GnssReading | None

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


#: Builds a robot on a field's frame, standing at a pose (the composition root chooses it).
RobotFactory = Callable[[FieldFrame, Pose], Robot]


class SimRobot:
    """The simulated platform: truth, four hydraulic wheel modules, the hitch, the GNSS and,
    if given one, the row camera (it takes its images from the true pose on the dynamics
    steps; its detections reach navigation with the next ``sense``)."""

    def __init__(
        self,
        vehicle: VehicleParams,
        frame: FieldFrame,
        gnss: GnssSimParams,
        pose: Pose,
        *,
        seed: int = 0,
        dynamics_dt_s: float = 0.02,
        roll_deg: float = 0.0,
        wheel_faults: Mapping[int, WheelModuleFaults] | None = None,
        row_camera: RowCameraSource | None = None,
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
        params = replace(gnss, latency_s=self.latency_steps * dt)
        self.gnss = GnssSim(params, vehicle, frame, random.Random(seeds[0]))
        self.modules = [WheelModuleSim(vehicle, dt, random.Random(seeds[1 + i])) for i in range(4)]
        for i, faults in (wheel_faults or {}).items():
            self.modules[i].faults = faults
        self.hitch = HitchSim(vehicle)
        self.body = BodyFromWheels(vehicle)
        self.roll_rad = math.radians(roll_deg)
        self.pose = pose
        self.speed_mps = 0.0
        self.last_reading: GnssReading | None = None
        self._steer = [0.0] * 4
        self._drive = [0.0] * 4
        self._hitch_valve = 0
        self._last_fix_t = -math.inf
        self._quality = FixQuality.NONE
        self._est: Pose | None = None
        self._last_heard = [0.0] * 4
        # The first epoch, and the dynamics up to its arrival: the first tick has a reading.
        self.gnss.sample(0.0, self.pose, self.roll_rad, 0.0)
        self._advance(self.latency_steps)

    @property
    def hitch_height_m(self) -> float:
        """Hitch height (the hitch sensor reads it exactly)."""
        return self.hitch.height_m

    def now(self) -> float:
        """Simulated time."""
        return self.clock.now()

    def _advance(self, steps: int) -> None:
        dt = self.clock.dt_s
        mods = self.modules
        for _ in range(steps):
            for m, sv, dv in zip(mods, self._steer, self._drive, strict=True):
                m.step(sv, dv)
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
            self.hitch.step(self._hitch_valve, dt)
            t = self.clock.advance()
            if t >= self.gnss.next_epoch_s - 1e-9:
                self.gnss.sample(self.gnss.next_epoch_s, self.pose, self.roll_rad, 0.0)
            cam = self.row_camera
            if cam is not None and t >= cam.next_capture_s - 1e-9:
                cam.capture(t, self.pose)

    def advance_period(self) -> None:
        """Move the dynamics on by one control period with the valves held."""
        self._advance(self.substeps)

    def truth(self) -> Pose:
        """The true pose."""
        return self.pose

    def place(self, pose: Pose) -> bool:
        """Put the robot somewhere (the simulator's stand-in for driving it there). The clock
        runs on; the position estimate waits for the next reading from the new place."""
        self.pose = pose
        self._est = None
        return True

    def sense(
        self, remote: RemoteControl, link_age_s: float = 0.0, console_estop: bool = False
    ) -> Sensed:
        """Poll the GNSS and the wheel modules."""
        t = self.clock.now()
        for r in self.gnss.poll(t):
            self.last_reading = r
            self._quality = r.quality
            est = pose_from_reading(r, self.frame, self.vehicle)
            if est is not None:
                self._est = est
                self._last_fix_t = r.t_s
            elif not r.has_position:
                self._est = None
        wheels = []
        silence = []
        for i, m in enumerate(self.modules):
            meas = m.measurement()
            if meas is not None:
                self._last_heard[i] = t
            wheels.append(meas)
            silence.append(t - self._last_heard[i])
        return Sensed(
            t_s=t,
            pose=self._est,
            gnss_quality=self._quality,
            gnss_age_s=t - self._last_fix_t,
            wheels=tuple(wheels),
            wheel_silence_s=tuple(silence),
            remote=remote,
            link_age_s=link_age_s,
            console_estop=console_estop,
            row_images=self.row_camera.poll(t) if self.row_camera is not None else (),
        )

    def actuate(self, act: Actuation) -> None:
        """Hold the tick's valve commands until the next tick."""
        self._steer = act.steer_valves
        self._drive = act.drive_valves
        self._hitch_valve = act.hitch_valve

    def neutral(self) -> None:
        """Every valve to neutral now."""
        self._steer = [0.0] * 4
        self._drive = [0.0] * 4
        self._hitch_valve = 0
