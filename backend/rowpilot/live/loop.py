"""ControlLoop: the navigation system on a robot at the control rate, in its own thread, with a
thread-safe command interface for the server (see the package's docstring)."""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from rowpilot import step
from rowpilot.behaviours.stop_on_emergency import EmergencyParams
from rowpilot.behaviours.tracking import SteerOn, steering_pose
from rowpilot.clock import Clock, WallClock
from rowpilot.events import Event
from rowpilot.field.model import Field
from rowpilot.geometry import Pose
from rowpilot.gnss_policy import policy_from
from rowpilot.live import telemetry
from rowpilot.live.commands import Commands, ControlError
from rowpilot.live.frame import TelemetryFrame
from rowpilot.live.recorder import Recorder
from rowpilot.live.run import FIX_FRESH_S, LiveRun
from rowpilot.navigator import Navigator, NavigatorParams
from rowpilot.planning.mission import Mission
from rowpilot.planning.passes import plan_passes
from rowpilot.robot import Actuation, RemoteControl, Robot, RobotFactory, Sensed
from rowpilot.runs.resume import ResumeError
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssReading
from rowpilot.sensors.row_camera import (
    RowCameraParams,
    RowCameraSource,
    ThreadedRowCamera,
    Vision,
    camera_rng,
)
from rowpilot.supervisor import MissionKind
from rowpilot.survey.survey import SurveyPoint, average_samples
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vision.detectors import make_detector, vision_available

if TYPE_CHECKING:
    from rowpilot.vision.mounting import OnlineMounting

#: In manual mode a joystick command older than this is taken back to zero (a deadman).
JOYSTICK_TIMEOUT_S = 0.5


class ControlLoop(Commands):
    """Runs the navigation system at the GNSS rate on a robot (by default the embedded
    simulator; the composition root passes its factory)."""

    def __init__(
        self,
        field_: Field,
        *,
        robot_factory: RobotFactory,
        vehicle: VehicleParams | None = None,
        camera: CameraParams | None = None,
        publish: Callable[[dict[str, Any]], None] = lambda frame: None,
        store: Any = None,
        writer: Any = None,
        seed: int = 0,
        link_timeout_s: float = 1.0,
        clock: Clock | None = None,
        vision: Vision | None = None,
        row_camera: RowCameraParams | None = None,
        emergency: EmergencyParams | None = None,
        steer_on: SteerOn = "fused",
    ) -> None:
        self.vehicle = v = vehicle or VehicleParams()
        #: What path following steers on (``behaviours/tracking.py``).
        self.steer_on: SteerOn = steer_on
        self.camera = camera or CameraParams(x_m=v.camera_x_m, y_m=v.camera_y_m)
        self.publish = publish
        # The storage side: samples, events, mapped rows and run status to the one writer.
        self.recorder = Recorder(store, writer)
        self.seed = seed
        # The robot is the composition root's choice (api/system.py): the loop only builds it.
        self.robot_factory = robot_factory
        self.link_timeout_s = link_timeout_s
        # StopOnEmergency's timeouts; the operator link's is ``link_timeout_s``.
        self.emergency = replace(emergency or EmergencyParams(), link_timeout_s=link_timeout_s)
        # The operator's clock: heartbeats and joystick commands age on it (tests inject one).
        self.clock: Clock = clock or WallClock()
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.remote = RemoteControl(autonomous=False)
        self.run: LiveRun | None = None
        self.last_frame: dict[str, Any] | None = None
        self.jitter_s: deque[float] = deque(maxlen=10_000)
        self.tick_s: deque[float] = deque(maxlen=10_000)
        # Time between the starts of successive ticks (s): a stall shows here, not in jitter.
        self.period_s: deque[float] = deque(maxlen=10_000)
        self._heartbeat_wall = -math.inf
        self._joystick_wall = -math.inf
        self._readings: deque[GnssReading] = deque(maxlen=200)
        self._reading_cond = threading.Condition(self.lock)
        self._field = field_
        self._last_sensed: Sensed | None = None
        #: The last sensed is of where the robot is: sensed since it was last placed (a
        #: resumed run plans its way back from it, a run goes autonomous on it).
        self._sensed_here = False
        # Events stored already, to publish with the next frame (the run's lifecycle).
        self._outbox: list[Event] = []
        # The simulated row camera: the real pipeline when it is installed (default).
        self.vision: Vision = vision or ("real" if vision_available() else "geometric")
        self.row_camera_params = row_camera or RowCameraParams()
        self.row_camera: RowCameraSource | None = None
        self.crop: Any = None
        #: The camera mounting's online refinement (the embedded simulator's real detector).
        self.mounting: OnlineMounting | None = None
        self._place(field_, None)

    @property
    def store(self) -> Any:
        """The run store (the recorder's), or None."""
        return self.recorder.store

    @property
    def writer(self) -> Any:
        """The run store's one writer (the recorder's), or None."""
        return self.recorder.writer

    # --- set-up --------------------------------------------------------------------------

    def _navigator(self, field_: Field, mission: Mission | None, kind: MissionKind) -> Navigator:
        """A navigator for a mission (or none) of a kind on a field. Slow on a large field (its
        rings): a run's is built outside the loop's lock."""
        s = field_.settings
        params = NavigatorParams(
            speed_mps=s.speed_mps,
            mission=kind,
            emergency=self.emergency,
            gnss=policy_from(s.gnss_degraded, s.gnss_slow_mps, s.gnss_fixed_s),
            steer_on=self.steer_on,
        )
        return Navigator(mission, self.vehicle, self.camera, self.control_dt, params)

    def _place(
        self,
        field_: Field,
        mission: Mission | None,
        kind: MissionKind = "gps",
        camera: tuple[ThreadedRowCamera, Any] | None = None,
        navigator: Navigator | None = None,
        at: Pose | None = None,
        stay: bool = False,
    ) -> None:
        """The robot at the start of a field's first pass, or ``at`` (placed there if it can
        be, else a new one in the field's frame; ``stay``: a robot in the field's frame stays
        where it is), a navigator for the mission (or none) of that kind (the one given, built
        outside the lock), and the row camera for it (or none)."""
        plan_mission = mission or Mission.create(field_, plan_passes(field_))
        start = at or plan_mission.start_pose(self.vehicle)
        robot: Robot | None = getattr(self, "robot", None)
        # On the same field frame the robot stays (its clock runs on) and the simulator is
        # placed at the start; a field elsewhere on Earth needs a simulator in that frame, while
        # a real robot stays where it is and takes the new frame.
        if robot is None or (robot.frame != field_.frame and robot.simulated):
            if robot is not None:
                robot.close()  # its buses and ports first: the new one may take the same
            self.robot: Robot = self.robot_factory(field_.frame, start)
        else:
            moved = robot.frame != field_.frame
            if moved:
                robot.frame = field_.frame
            if moved or not stay:
                robot.place(start)
                self._sensed_here = False  # what was sensed is of where it was
        self.control_dt = self.robot.control_dt
        old = getattr(self, "navigator", None)
        self.navigator = navigator or self._navigator(field_, mission, kind)
        if old is not None:
            # The emergency state belongs to the robot, not to a run: carry it over.
            self.navigator.stop_emergency.active = old.stop_emergency.active
        self._field = field_
        self._set_camera(camera)

    def _new_camera(self, field_: Field) -> tuple[ThreadedRowCamera, Any]:
        """A row camera on a field's simulated crop, and the crop with the camera mounting's
        online refinement (for the real detector). Slow (the renderer's
        textures take most of a second): built outside the loop's lock."""
        # Imported here: only the camera missions need the crop (and OpenCV).
        from rowpilot.vision.crop import CropField, CropParams
        from rowpilot.vision.mounting import OnlineMounting

        crop = CropField.for_field(
            field_, CropParams(row_spacing_m=field_.settings.row_spacing_m), self.seed
        )
        p = self.row_camera_params
        # The real detector's mounting is refined from its images on a thread of its own.
        mounting = (
            OnlineMounting(self.camera, field_.settings.row_spacing_m, threaded=True)
            if self.vision == "real"
            else None
        )
        detector = make_detector(self.vision, self.camera, crop, p, self.seed, mounting)
        return ThreadedRowCamera(detector, p, camera_rng(self.seed)), (crop, mounting)

    def _set_camera(self, camera: tuple[ThreadedRowCamera, Any] | None) -> None:
        """Give the embedded simulator a row camera (or take it away); a hardware robot brings
        its own camera."""
        old = self.row_camera
        if isinstance(old, ThreadedRowCamera):
            old.close()
        self.row_camera = None
        self.crop = None
        self.mounting = None
        robot = self.robot
        if not robot.simulated or robot.has_own_camera:
            if camera is not None:
                camera[0].close()
            return
        if camera is not None:
            self.row_camera, (self.crop, self.mounting) = camera
        robot.row_camera = self.row_camera

    def _take_events(self) -> list[Event]:
        """The navigator's events since the last call (so the list does not grow for ever)."""
        events, self.navigator.events = self.navigator.events, []
        return events

    def start(self) -> None:
        """Start the loop thread."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="control-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop thread (a run in progress is interrupted: it resumes later)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self.lock:
            if self.run is not None:
                self._finish("interrupted", "interrupted: the server stopped")
            ending = self.recorder.ending
        if ending is not None:
            ending.join(timeout=30.0)  # the run's end is stored before the store closes
        with self.lock:
            self._set_camera(None)
            self.robot.close()

    # --- the loop ------------------------------------------------------------------------

    def _loop(self) -> None:
        period = self.control_dt
        next_t = time.perf_counter()
        last_start: float | None = None
        while not self._stop.is_set():
            now = time.perf_counter()
            self.jitter_s.append(now - next_t)
            if last_start is not None:
                self.period_s.append(now - last_start)
            last_start = now
            t0 = now
            self.tick()
            self.tick_s.append(time.perf_counter() - t0)
            next_t += period
            delay = next_t - time.perf_counter()
            if delay < -period:  # fell behind by more than a period: do not try to catch up
                next_t = time.perf_counter()
            elif delay > 0:
                self._stop.wait(delay)

    def tick(self) -> dict[str, Any]:
        """One control period: the control step (``step.control_step``: sense, the navigation
        system, actuate), telemetry and storage, then the world one period on
        (``step.advance``) — the order the headless simulation runs too."""
        with self.lock:
            wall = self.clock.now()
            self._go_autonomous_with_a_fix(wall)
            if not self.remote.autonomous and wall - self._joystick_wall > JOYSTICK_TIMEOUT_S:
                self.remote.speed_mps = 0.0
            link_age = wall - self._heartbeat_wall if self.remote.autonomous else 0.0
            done = step.control_step(self.robot, self.navigator, self.remote, link_age)
            sensed, act = done.sensed, done.actuation
            self._last_sensed = sensed
            self._sensed_here = True
            reading = self.robot.last_reading
            if reading is not None and (not self._readings or self._readings[-1] is not reading):
                self._readings.append(reading)
                self._reading_cond.notify_all()
            self._safety_pause()
            model = self._telemetry(sensed, act)
            frame = telemetry.frame_json(model)
            events = self._take_events()
            mapped = self._mapped_rows(sensed.t_s)
            self._record(done, model, events)
            self.last_frame = frame
            stored, self._outbox = self._outbox, []
            step.advance(self.robot)
        self.publish(frame)
        for e in (*events, *stored):
            self.publish({"type": "event", **e.to_json()})
        if mapped is not None:
            self.publish({"type": "event", **mapped.to_json()})
        return frame

    def _go_autonomous_with_a_fix(self, wall: float) -> None:
        """A resumed run goes autonomous once the robot has a fresh position."""
        run, last = self.run, self._last_sensed
        if run is None or not run.awaiting_fix or last is None or last.pose is None:
            return
        if self._sensed_here and last.gnss_age_s < FIX_FRESH_S:
            run.awaiting_fix = False
            if run.resume_from is not None:
                v = self.vehicle
                try:
                    pose = steering_pose(last, self.navigator.params.steer_on)
                    assert pose is not None  # there is a fix
                    join = run.join(pose, (v.hoe_x_m, v.hoe_y_m))
                except ResumeError as exc:
                    self._finish("interrupted", f"not resumed: {exc}")
                    return
                run.resume_from = None
                if join.to_m is not None:
                    self.navigator.follow_path.join_at_m = join.to_m
                    where = "ahead of" if join.ahead_m > 0.0 else "behind"
                    self._run_event(
                        run,
                        f"the hoe is {abs(join.ahead_m):.2f} m {where} where the work stopped: "
                        "driving there along the pass, the hoe raised",
                        {"join_ahead_m": join.ahead_m},
                    )
            self.remote.autonomous = True
            self._heartbeat_wall = wall

    def _mapped_rows(self, t_s: float) -> Event | None:
        """Store the row positions mapped this tick with the run, and the event that shows them
        (not stored as an event: the positions are in ``mapped_rows``)."""
        points = self.navigator.take_mapped_rows()
        run = self.run
        if not points or run is None:
            return None
        self.recorder.add_mapped_rows(run.id, self.robot.frame, points)
        run.mapped_points += len(points)
        return telemetry.mapped_rows_event(t_s, points)

    # --- telemetry and storage -----------------------------------------------------------

    def _telemetry(self, sensed: Sensed, act: Actuation) -> TelemetryFrame:
        """The tick's telemetry frame (``telemetry.telemetry_frame``)."""
        return telemetry.telemetry_frame(
            sensed,
            act,
            self.navigator,
            self.robot,
            self.run,
            autonomous=self.remote.autonomous,
            store=self.recorder.health(),
            mounting=self.mounting.state() if self.mounting is not None else None,
        )

    def _record(self, done: step.Step, frame: TelemetryFrame, events: list[Event]) -> None:
        """Record the tick with the run in progress (its samples, the store), and end the run
        when it is over."""
        run = self.run
        if run is None:
            return
        sensed, act = done.sensed, done.actuation
        truth = self.robot.truth() or sensed.pose or Pose(math.nan, math.nan, math.nan)
        nav = self.navigator
        step.record(run.samples, done, nav, truth, self.robot.speed_mps)
        self.recorder.record(run, sensed, act, nav, frame, events)
        # The run ends by itself when the mission is done, or when a stop behaviour has
        # stopped the robot.
        if run.status in ("running", "paused") and self.robot.speed_mps < 1e-3:
            if run.mission.done:
                self._finish("completed", f"all {run.mission.pass_count} passes done")
            elif nav.stop_outside.engaged:
                self._finish("stopped", "StopOutsideField stopped the robot")

    # --- survey capture (any thread) -----------------------------------------------------

    def capture(self, samples: int, timeout_s: float = 5.0) -> SurveyPoint:
        """Average the next ``samples`` GNSS readings of the robot's position antenna, refused
        when none arrives for ``timeout_s`` (a total limit would refuse any count the receiver
        cannot give in it: 600 readings at 10 Hz take 60 s)."""
        got: list[tuple[float, float, FixQuality]] = []
        deadline = time.monotonic() + timeout_s
        with self._reading_cond:
            last = self._readings[-1] if self._readings else None
            while len(got) < samples:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise ControlError(
                        f"only {len(got)} of {samples} GNSS readings arrived (none for "
                        f"{timeout_s:g} s)"
                    )
                self._reading_cond.wait(remaining)
                new = self._readings[-1] if self._readings else None
                if new is not None and new is not last and new.has_position:
                    got.append((new.lat_deg, new.lon_deg, new.quality))
                    deadline = time.monotonic() + timeout_s
                last = new
        return average_samples(got, datetime.now(UTC))
