"""A headless run of the navigation system over a field on the simulated platform.

The simulator owns the truth: the robot's pose, four hydraulic wheel modules, the hitch, the
terrain's roll. Dynamics advance on a fine fixed step; the navigation system ticks at the GNSS
rate, when a reading arrives (the epoch plus the receiver's latency), as the paper's control
loop did. Everything random draws from generators seeded from one seed: the same seed gives the
same run.

Missions with the camera (``map-rows``, ``follow-rows``) add the true crop (``vision.crop``,
seeded) and the row camera (``sensors.row_camera``: the real render-and-detect pipeline, or the
geometric stand-in); the truth of the hoe against the true rows is recorded with every tick.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from rowpilot import step
from rowpilot.behaviours.follow_row import FollowRowParams, RowFrame
from rowpilot.behaviours.stop_on_emergency import EmergencyParams
from rowpilot.behaviours.tracking import SteerOn
from rowpilot.compose import RobotChoice, SimWorld, simulated_robot
from rowpilot.events import Event, EventKind
from rowpilot.field.model import Field, TurnDirection
from rowpilot.geometry import Pose
from rowpilot.geometry.angles import normalize_angle
from rowpilot.geometry.projection import PathProjector
from rowpilot.gnss_policy import GnssPolicy, policy_from
from rowpilot.headless.interrupts import DOWN_S, UNFLUSHED_S, Interrupt
from rowpilot.navigator import MappedRowPoint, Navigator, NavigatorParams
from rowpilot.planning.mission import START_INSIDE_M, Mission
from rowpilot.planning.passes import plan_passes
from rowpilot.planning.turn_choice import Generator, HeadlandParams
from rowpilot.robot import Actuation, RemoteControl, Sensed
from rowpilot.runs.coverage import Hoe, Track, coverage_json
from rowpilot.runs.stats import Samples
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssSimParams
from rowpilot.sensors.gnss_sim import Dropout, default_gnss
from rowpilot.sensors.imu import ImuParams
from rowpilot.sensors.row_camera import (
    RowCamera,
    RowCameraParams,
    Vision,
    camera_rng,
)
from rowpilot.sim.robot import SimPlatform, SimRobot
from rowpilot.sim.terrain import Terrain
from rowpilot.supervisor import MISSIONS, MissionKind
from rowpilot.vehicle.hydraulics import WheelModuleFaults
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vision.detectors import make_detector

if TYPE_CHECKING:
    from rowpilot.sim.protocol_robot import ProtocolSimRobot


@dataclass(frozen=True)
class SimConfig:
    """A simulated run.

    Attributes:
        seed: seeds every random source.
        speed_mps: speed setpoint.
        first_turn: the operator's first turning direction (default: the field's).
        passes: passes to drive (default: all passes of the field's plan).
        gnss: the receiver (rate, noise, latency, dropouts). The latency is rounded to whole
            dynamics steps.
        dynamics_dt_s: dynamics step.
        generator: headland turn type: ``auto`` (per turn, the quickest that fits), ``paper``
            or ``smooth``.
        roll_deg: constant roll of the robot at every heading, positive = left side up.
        slope_deg: the field's tilt: a plane sloping this steeply (a side slope across the
            passes unless ``slope_downhill_deg`` says otherwise).
        slope_downhill_deg: the direction the field falls towards, degrees counter-clockwise
            from the field frame's x axis (east); default: to the right of the first pass.
        roll_compensation: correct the antenna positions with the IMU's roll and pitch.
        imu: the simulated IMU.
        gnss_nmea: navigation reads the receiver through NMEA 0183 bytes (encoded and parsed
            back in the same thread: deterministic).
        can: the wheel modules, hitch, lamps and IMU on python-can's virtual bus, navigation
            on the hardware robot's CAN adapters (stepped with the dynamics: deterministic).
        gnss_timeout_s: a fix below RTK fixed this long stops the robot (StopOnEmergency).
        gnss_position_timeout_s: no GNSS position this long stops the robot.
        gnss_policy: the graded GNSS policy (None: the field's settings').
        interrupts: interruptions and the operator's resumption after each
            (``headless/interrupts.py``).
        start_inside_m: the hoe starts this far into the main field on the first pass
            (negative: before its edge).
        max_time_s: give up after this long (default: from the plan's length).
        wheel_faults: faults per wheel module (index → faults), from the start.
        mission: ``gps`` (the default: Table 1 without the camera), ``map-rows`` or
            ``follow-rows``.
        vision: with the camera, ``real`` (render and detect) or ``geometric`` (truth + noise).
        row_camera: the simulated row camera.
        crop_seed: seeds the true crop (default: ``seed``).
        row_frame: where FollowRow places the rows and the hoe (``field`` by the GNSS,
            ``robot`` by the wheels' odometry; default: the mission's, ``robot`` for
            follow-rows).
        steer_on: what path following steers on: ``fused`` (the fixes fused with the wheels'
            odometry) or ``gnss`` (each fix, the paper's); ``behaviours/tracking.py``.
    """

    seed: int = 0
    speed_mps: float = 0.3
    first_turn: TurnDirection | None = None
    passes: int | None = None
    gnss: GnssSimParams = field(default_factory=lambda: default_gnss())
    dynamics_dt_s: float = 0.02
    generator: Generator = "auto"
    roll_deg: float = 0.0
    slope_deg: float = 0.0
    slope_downhill_deg: float | None = None
    roll_compensation: bool = True
    imu: ImuParams = field(default_factory=ImuParams)
    gnss_nmea: bool = False
    can: bool = False
    gnss_timeout_s: float = 5.0
    gnss_position_timeout_s: float = 1.0
    gnss_policy: GnssPolicy | None = None
    start_inside_m: float = START_INSIDE_M
    max_time_s: float | None = None
    wheel_faults: dict[int, WheelModuleFaults] = field(default_factory=dict)
    mission: MissionKind = "gps"
    vision: Vision = "real"
    row_camera: RowCameraParams = field(default_factory=RowCameraParams)
    crop_seed: int | None = None
    row_frame: RowFrame | None = None
    interrupts: tuple[Interrupt, ...] = ()
    steer_on: SteerOn = "fused"


@dataclass
class SimResult:
    """What a run produced."""

    config: SimConfig
    samples: Samples
    events: list[Event]
    passes_completed: int
    pass_count: int
    stopped_outside_field: bool
    emergency: dict[str, str]
    mission_complete: bool
    sim_time_s: float
    wall_time_s: float
    headland_paths: list[dict[str, object]]
    mapped_rows: list[MappedRowPoint] = field(default_factory=list)
    vision: VisionRecord | None = None
    coverage: dict[str, object] = field(default_factory=dict)
    #: Each interruption: ``kind``, ``t_s``, ``resumed_t_s``, ``join_m`` (how far the hoe's first
    #: worked point after the resumption lies from its last before, by the simulator's truth;
    #: None: no work on one side).
    interruptions: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class VisionRecord:
    """What the camera missions leave for the report.

    Attributes:
        mission, vision: the mission and the detector (``real`` or ``geometric``).
        crop: the true crop (``vision.crop.CropField``).
        camera: the row camera (its captures and the detector's measured ms).
        images_added: images FollowRow added to C.
        beyond_field: row positions of those images beyond the main field, not mapped.
        geometry: FollowRow's image geometry (to map the images again from the true pose).
        pass_headings: the driving direction of each pass (rad).
    """

    mission: str
    vision: str
    crop: Any
    camera: RowCamera
    images_added: int
    geometry: Any
    pass_headings: list[float]
    beyond_field: int = 0


def _with_outages(gnss: GnssSimParams, interrupts: tuple[Interrupt, ...]) -> GnssSimParams:
    """The receiver with the fix outages the interruptions script."""
    quality = {"rtk-float": FixQuality.RTK_FLOAT, "rtk-loss": FixQuality.NONE}
    extra = tuple(
        Dropout(i.t_s, i.t_s + DOWN_S, quality[i.kind]) for i in interrupts if i.kind in quality
    )
    return dataclasses.replace(gnss, dropouts=(*gnss.dropouts, *extra)) if extra else gnss


class Simulation:
    """The platform, its sensors and the navigation system on one field."""

    def __init__(
        self,
        field_: Field,
        config: SimConfig | None = None,
        vehicle: VehicleParams | None = None,
        camera: CameraParams | None = None,
    ) -> None:
        self.config = c = config or SimConfig()
        self.field = field_
        self.vehicle = v = vehicle or VehicleParams()
        self.camera = cam = camera or CameraParams(x_m=v.camera_x_m, y_m=v.camera_y_m)
        turn = c.first_turn or field_.first_turn
        count = c.passes if c.passes is not None else len(plan_passes(field_).passes)
        self.mission = Mission.create(field_, plan_passes(field_, turn), turn, count)
        nav_params = NavigatorParams(
            speed_mps=c.speed_mps,
            mission=c.mission,
            headland=HeadlandParams(generator=c.generator),
            follow_row=FollowRowParams(frame=c.row_frame),
            emergency=EmergencyParams(
                link_timeout_s=None,
                gnss_timeout_s=c.gnss_position_timeout_s,
                gnss_degraded_stop_s=c.gnss_timeout_s,
            ),
            gnss=c.gnss_policy
            or policy_from(
                field_.settings.gnss_degraded,
                field_.settings.gnss_slow_mps,
                field_.settings.gnss_fixed_s,
            ),
            steer_on=c.steer_on,
        )
        self.crop: Any = None
        self.row_camera: RowCamera | None = None
        if MISSIONS[c.mission].camera:
            # Imported here: the gps mission needs no crop.
            from rowpilot.vision.crop import CropField, CropParams

            seed = c.seed if c.crop_seed is None else c.crop_seed
            crop_params = CropParams(row_spacing_m=field_.settings.row_spacing_m)
            self.crop = CropField.for_field(field_, crop_params, seed)
            detector = make_detector(c.vision, cam, self.crop, c.row_camera, c.seed)
            self.row_camera = RowCamera(detector, c.row_camera, camera_rng(c.seed), record=True)

        start = self.mission.start_pose(v, c.start_inside_m)
        if c.slope_downhill_deg is None:
            terrain = Terrain.side_slope(c.slope_deg, self.mission.line(0).heading_rad)
        else:
            terrain = Terrain(math.radians(c.slope_deg), math.radians(c.slope_downhill_deg))
        self.robot: SimRobot | ProtocolSimRobot = self._robot(start, terrain)
        self.platform: SimPlatform = self.robot.platform
        self.control_dt = self.robot.control_dt
        self._nav_params = nav_params
        self.navigator = Navigator(self.mission, v, cam, self.control_dt, nav_params)
        rows_by_wheels = MISSIONS[c.mission].camera and self.navigator.follow_row.frame == "robot"
        if not (rows_by_wheels or c.steer_on == "fused"):
            # Nothing reads the wheels' odometry in this run: its filter is left out (a few per
            # cent of a simulation's time; the served robot keeps it: its missions change).
            self.robot.odometry = None
        # The run begins as the served one does: standing until the hoe is down.
        self.navigator.hold_for_hoe = True
        self.remote = RemoteControl(autonomous=True)
        self.samples = Samples()
        self._pending = sorted(c.interrupts, key=lambda i: i.t_s)
        self._active: list[tuple[Interrupt, dict[str, Any]]] = []
        self.interruptions: list[dict[str, Any]] = []
        self._last_sensed: Sensed | None = None
        self._await_fix = False
        self._true_projectors: dict[object, PathProjector] = {}
        self.mapped_rows: list[MappedRowPoint] = []

    def _robot(self, start: Pose, terrain: Terrain) -> SimRobot | ProtocolSimRobot:
        """The simulated robot, chosen where the server chooses its own (``compose``): the
        direct calls, or the hardware robot's protocols."""
        c = self.config
        choice = RobotChoice(
            can="sim" if c.can else "direct",
            gnss_nmea=c.gnss_nmea,
            roll_compensation=c.roll_compensation,
        )
        world = SimWorld(
            gnss=_with_outages(c.gnss, c.interrupts),
            seed=c.seed,
            dynamics_dt_s=c.dynamics_dt_s,
            terrain=terrain,
            roll_deg=c.roll_deg,
            wheel_faults=c.wheel_faults,
            imu=c.imu,
        )
        robot = simulated_robot(choice, world, self.vehicle, self.camera, self.field.frame, start)
        robot.row_camera = self.row_camera
        return robot

    def close(self) -> None:
        """Release the simulated robot's buses (``run`` does it at its end)."""
        self.robot.close()

    @property
    def pose(self) -> Pose:
        """The robot's true pose."""
        return self.platform.pose

    @property
    def speed_mps(self) -> float:
        """The robot's true speed."""
        return self.platform.speed_mps

    def _true_errors(self, act: Actuation) -> tuple[float, float]:
        nav = self.navigator
        if act.transmitted == "FollowPath":
            key: object = ("pass", self.mission.current)
            path = self.mission.line(self.mission.current).waypoints
            x, y = self.pose.transform(self.vehicle.hoe_x_m, self.vehicle.hoe_y_m)
        elif act.transmitted == "FollowHeadlandPath" and nav.follow_headland.path is not None:
            legs = nav.follow_headland.leg_errors(self.pose.x, self.pose.y, self.pose.heading)
            if legs is not None:
                return legs
            key = ("turn", nav.follow_headland.generation)
            path = nav.follow_headland.path
            x, y = self.pose.x, self.pose.y
        else:
            return (math.nan, math.nan)
        proj = self._true_projectors.get(key)
        if proj is None:
            proj = self._true_projectors[key] = PathProjector(path)
        p = proj.project(x, y, self.pose.heading)
        return p.lateral_error_m, p.heading_error_rad

    def _true_row_errors(self) -> tuple[float, float]:
        """The hoe's true errors to the nearest true crop row: lateral positive when the hoe is
        left of the row looking along the robot's heading, heading positive to the left."""
        crop = self.crop
        if crop is None:
            return (math.nan, math.nan)
        pose = self.pose
        hx, hy = pose.transform(self.vehicle.hoe_x_m, self.vehicle.hoe_y_m)
        _, lateral, row_heading = crop.nearest_row(hx, hy)
        if math.cos(pose.heading - row_heading) >= 0.0:
            return (-lateral, normalize_angle(pose.heading - row_heading))
        return (lateral, normalize_angle(pose.heading - row_heading - math.pi))

    def tick(self) -> Actuation:
        """One control step (``step.control_step``: sense, the navigation system, actuate) and
        its sample recorded; :meth:`run` then moves the world one period on (``step.advance``),
        as the served robot's loop does."""
        done = step.control_step(self.robot, self.navigator, self.remote)
        self._last_sensed = done.sensed
        act = done.actuation
        step.record(
            self.samples,
            done,
            self.navigator,
            self.pose,
            self.speed_mps,
            self._true_errors(act),
            self._true_row_errors(),
        )
        if self.crop is not None:
            self.mapped_rows.extend(self.navigator.take_mapped_rows())
        return act

    # --- interruptions (headless/interrupts.py) -------------------------------------------

    def _interrupt(self, now: float) -> None:
        """Begin the interruptions due, end those over (the operator resets and resumes), and
        put a restarted navigation system into autonomous mode once it has a position."""
        nav = self.navigator
        if self._await_fix:
            last = self._last_sensed
            if last is not None and last.pose is not None and last.gnss_age_s < 0.5:
                self._await_fix = False
                self.remote.autonomous = True
        while self._pending and self._pending[0].t_s <= now + 1e-9:
            it = self._pending.pop(0)
            record: dict[str, Any] = {"kind": it.kind, "t_s": now}
            self.interruptions.append(record)
            if it.kind == "estop":
                nav.stop_emergency.engage(now, "console", "interrupted: emergency stop")
            elif it.kind == "link":
                nav.stop_emergency.engage(now, "link", "interrupted: operator link lost")
            elif it.kind == "crash":
                self._lose_unflushed(now)
            self._active.append((it, record))
        for it, record in list(self._active):
            if now < it.t_s + DOWN_S - 1e-9:
                continue
            if it.kind == "crash":
                self._restart(now)
            nav = self.navigator
            if nav.stop_emergency.engaged and self._last_sensed is not None:
                # The operator resets the stop once its cause is gone (trying again each tick
                # until it is: a fix back only just now), and resumes.
                if nav.stop_emergency.reset(self._last_sensed):
                    continue
                nav.hold_for_hoe = True
            self._active.remove((it, record))
            record["resumed_t_s"] = now

    @property
    def down(self) -> bool:
        """The process is dead (a ``crash`` interruption): no control step runs."""
        return any(it.kind == "crash" for it, _ in self._active)

    def _lose_unflushed(self, now: float) -> None:
        """The process dies: the samples the writer had not committed are lost; the robot's
        controllers stop it (the valves neutral) while no control step runs."""
        s, keep_t = self.samples, now - UNFLUSHED_S
        n = sum(1 for t in s.t if t <= keep_t)
        for name in s.__dataclass_fields__:
            column = getattr(s, name)
            if isinstance(column, list) and len(column) == len(s.t) and name != "t":
                del column[n:]
        del s.t[n:]
        self.robot.neutral()

    def _restart(self, now: float) -> None:
        """A new navigation system takes the run up, the simulator putting the robot back at the
        last stored sample's measured pose. Unlike the served resume (``runs.resume``), the
        mission's cursor is the one the dead process held (the headless samples carry no
        cursor: the same unless a pass began in the lost half second), and a turn planned in
        legs starts again at its first leg."""
        s, m = self.samples, self.mission
        cursor = (m.current, m.completed, m.entered_current)
        old = self.navigator
        turn = next(
            (
                e.data
                for e in reversed(old.events)
                if e.kind is EventKind.HEADLAND_PATH and e.data.get("pass") == m.current
            ),
            None,
        )
        self.mission = Mission.create(self.field, m.plan, m.first_turn, m.pass_count)
        self.mission.resume_at(*cursor)
        nav = Navigator(self.mission, self.vehicle, self.camera, self.control_dt, self._nav_params)
        nav.events = old.events  # the run's record so far (the store's)
        nav.follow_path.speed_mps = old.follow_path.speed_mps
        if self.mission.turning and turn is not None:
            a = turn["points"]["a"]
            nav.follow_headland.resume_turn(
                now, (float(a[0]), float(a[1])), float(turn["heading_rad"]), None, s.est_heading[-1]
            )
        nav.hold_for_hoe = True
        self.navigator = nav
        if s.t and math.isfinite(s.est_x[-1]):
            self.robot.place(Pose(s.est_x[-1], s.est_y[-1], s.est_heading[-1]))
        self.remote.autonomous = False
        self._await_fix = True

    def _joins(self) -> list[dict[str, Any]]:
        """The interruptions with the join of the worked strip across each."""
        s, hoe = self.samples, Hoe.of(self.vehicle, self.mission.plan.working_width_m)
        worked = [
            (t, hoe.at(x, y, h))
            for t, x, y, h, hitch in zip(s.t, s.x, s.y, s.heading, s.hitch_height, strict=True)
            if math.isfinite(hitch) and hitch <= hoe.down_below_m
        ]
        out = []
        for r in self.interruptions:
            resumed = r.get("resumed_t_s", math.inf)
            before = [p for t, p in worked if t <= resumed]
            after = [p for t, p in worked if t > resumed]
            join = math.dist(before[-1], after[0]) if before and after else None
            out.append({**r, "join_m": join})
        return out

    def coverage(self) -> dict[str, object]:
        """What the hoe worked of the passes driven (``runs.coverage``), from the GNSS-measured
        poses (what a real robot records), with the figures from the true ones (what was
        really weeded) under ``true``."""
        m, s = self.mission, self.samples
        paths = [m.plan.passes[k].points for k in range(min(m.pass_count, len(m.plan.passes)))]
        return coverage_json(
            paths,
            self.field.main,
            self.field.frame,
            Hoe.of(self.vehicle, m.plan.working_width_m),
            Track(
                s.t,
                s.est_x,
                s.est_y,
                s.est_heading,
                s.hitch_height,
                fixed=[q == "rtk_fixed" for q in s.gnss_quality],
            ),
            Track(s.t, s.x, s.y, s.heading, s.hitch_height),
        )

    def run(self) -> SimResult:
        """Run until the mission is complete or the robot has been stopped, then report."""
        c = self.config
        wall0 = time.perf_counter()
        plan_len = sum(
            math.dist(self.mission.line(k).start, self.mission.line(k).end)
            for k in range(self.mission.pass_count)
        )
        limit = (
            c.max_time_s
            or (plan_len / max(c.speed_mps, 0.05)) * 1.5 + 120.0 * self.mission.pass_count
        )
        nav = self.navigator
        still_s = 0.0
        try:
            while self.robot.now() < limit:
                self._interrupt(self.robot.now())
                if self.down:
                    self.robot.neutral()
                    step.advance(self.robot)
                    continue
                self.tick()
                step.advance(self.robot)
                nav = self.navigator  # a crash makes a new one
                stopped = (
                    nav.stop_outside.engaged or nav.stop_emergency.engaged or self.mission.done
                ) and not self._active  # an interruption is waited out
                still_s = still_s + self.control_dt if (stopped and self.speed_mps < 1e-3) else 0.0
                if still_s >= 1.0:
                    break
        finally:
            self.close()
        events = nav.events
        return SimResult(
            coverage=self.coverage(),
            config=c,
            samples=self.samples,
            events=list(events),
            passes_completed=self.mission.completed,
            pass_count=self.mission.pass_count,
            stopped_outside_field=any(e.kind is EventKind.STOP_OUTSIDE_FIELD for e in events),
            emergency=dict(nav.stop_emergency.active),
            mission_complete=self.mission.done,
            sim_time_s=self.robot.now(),
            wall_time_s=time.perf_counter() - wall0,
            headland_paths=[e.data for e in events if e.kind is EventKind.HEADLAND_PATH],
            mapped_rows=list(self.mapped_rows),
            interruptions=self._joins(),
            vision=(
                VisionRecord(
                    c.mission,
                    c.vision,
                    self.crop,
                    self.row_camera,
                    nav.follow_row.images_added,
                    nav.follow_row.geometry,
                    [self.mission.line(k).heading_rad for k in range(self.mission.pass_count)],
                    nav.mapped_beyond_field,
                )
                if self.row_camera is not None
                else None
            ),
        )
