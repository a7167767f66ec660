"""The live control loop: the navigation system on a robot at the control rate, in its own
thread, with a thread-safe command interface for the server.

Requests never wait for the loop and the loop never waits for requests: commands take a short
lock around plain state changes; the tick (a fraction of a millisecond) holds the same lock. The
emergency stop does not wait for the next tick: it engages StopOnEmergency, puts every valve in
neutral and publishes a telemetry frame at once.

A run's mission (``gps``, ``map-rows``, ``follow-rows``) chooses the supervisor's table; with the
camera the embedded simulator gets a row camera on the run's field (the same ``RowCamera``
path as ``rowpilot simulate``), its detections computed on a worker thread so the control tick
stays short. The rows FollowRow maps are stored with the run (``mapped_rows``) and published
as ``mapped_rows`` event frames.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from dataclasses import field as dc_field
from datetime import UTC, datetime
from typing import Any

from rowpilot import step
from rowpilot.behaviours.stop_on_emergency import EmergencyParams
from rowpilot.clock import Clock, WallClock
from rowpilot.events import Event, EventKind
from rowpilot.field.model import Field, TurnDirection
from rowpilot.geometry import FieldFrame, Pose
from rowpilot.navigator import Navigator, NavigatorParams
from rowpilot.planning.mission import Mission
from rowpilot.planning.passes import plan_passes
from rowpilot.robot import Actuation, RemoteControl, Robot, RobotFactory, Sensed
from rowpilot.runs.lifecycle import PauseCause, RunAction, TransitionError, next_status
from rowpilot.runs.store import WHEEL_ANGLE_COLUMNS, StoreError
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssReading
from rowpilot.sensors.row_camera import (
    RowCameraParams,
    RowCameraSource,
    ThreadedRowCamera,
    Vision,
    camera_rng,
    make_detector,
    vision_available,
)
from rowpilot.sim.report import pass_and_turn_stats
from rowpilot.sim.robot import SimRobot, SimulatedRobot
from rowpilot.sim.simulation import Samples, default_gnss
from rowpilot.supervisor import MISSIONS, MissionKind, encode_state
from rowpilot.survey.survey import SurveyPoint, average_samples
from rowpilot.vehicle.kinematics import SteeringMode
from rowpilot.vehicle.params import VehicleParams

log = logging.getLogger("rowpilot")

#: In manual mode a joystick command older than this is taken back to zero (a deadman).
JOYSTICK_TIMEOUT_S = 0.5


class ControlError(RuntimeError):
    """A command the robot cannot carry out now, with the reason."""


@dataclass
class LiveRun:
    """The run in progress."""

    id: int
    field_id: int
    field: Field
    mission: Mission
    settings: dict[str, Any]
    started_t: float
    samples: Samples = dc_field(default_factory=Samples)
    status: str = "running"
    mission_kind: MissionKind = "gps"
    mapped_points: int = 0
    pause_reason: str | None = None
    pause_cause: PauseCause | None = None


class ControlLoop:
    """Runs the navigation system at the GNSS rate on a robot (by default the embedded
    simulator; the composition root passes its factory)."""

    def __init__(
        self,
        field_: Field,
        *,
        vehicle: VehicleParams | None = None,
        camera: CameraParams | None = None,
        robot_factory: RobotFactory | None = None,
        publish: Callable[[dict[str, Any]], None] = lambda frame: None,
        store: Any = None,
        writer: Any = None,
        seed: int = 0,
        link_timeout_s: float = 1.0,
        clock: Clock | None = None,
        vision: Vision | None = None,
        row_camera: RowCameraParams | None = None,
        emergency: EmergencyParams | None = None,
    ) -> None:
        self.vehicle = v = vehicle or VehicleParams()
        self.camera = camera or CameraParams(x_m=v.camera_x_m, y_m=v.camera_y_m)
        self.publish = publish
        self.store = store
        self.writer = writer
        self.seed = seed
        self.robot_factory = robot_factory or self._sim_robot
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
        self._ending: threading.Thread | None = None
        # Events stored already, to publish with the next frame (the run's lifecycle).
        self._outbox: list[Event] = []
        # The simulated row camera: the real pipeline when it is installed (default).
        self.vision: Vision = vision or ("real" if vision_available() else "geometric")
        self.row_camera_params = row_camera or RowCameraParams()
        self.row_camera: RowCameraSource | None = None
        self.crop: Any = None
        self._place(field_, None)

    # --- set-up --------------------------------------------------------------------------

    def _navigator(self, field_: Field, mission: Mission | None, kind: MissionKind) -> Navigator:
        """A navigator for a mission (or none) of a kind on a field. Slow on a large field (its
        rings): a run's is built outside the loop's lock."""
        params = NavigatorParams(
            speed_mps=field_.settings.speed_mps, mission=kind, emergency=self.emergency
        )
        return Navigator(mission, self.vehicle, self.camera, self.control_dt, params)

    def _place(
        self,
        field_: Field,
        mission: Mission | None,
        kind: MissionKind = "gps",
        camera: tuple[ThreadedRowCamera, Any] | None = None,
        navigator: Navigator | None = None,
    ) -> None:
        """The robot at the start of a field's first pass (placed there if it can be, else a
        new one in the field's frame), a navigator for the mission (or none) of that kind (the
        one given, built outside the lock), and the row camera for it (or none)."""
        plan_mission = mission or Mission.create(field_, plan_passes(field_))
        start = plan_mission.start_pose(self.vehicle)
        robot: Robot | None = getattr(self, "robot", None)
        # On the same field frame the robot stays (its clock runs on) and the simulator is
        # placed at the start; a field elsewhere on Earth needs a simulator in that frame, while
        # a real robot stays where it is and takes the new frame.
        if robot is None or (robot.frame != field_.frame and isinstance(robot, SimulatedRobot)):
            if robot is not None:
                robot.close()  # its buses and ports first: the new one may take the same
            self.robot: Robot = self.robot_factory(field_.frame, start)
        else:
            if robot.frame != field_.frame:
                robot.frame = field_.frame
            robot.place(start)
        self.control_dt = self.robot.control_dt
        old = getattr(self, "navigator", None)
        self.navigator = navigator or self._navigator(field_, mission, kind)
        if old is not None:
            # The emergency state belongs to the robot, not to a run: carry it over.
            self.navigator.stop_emergency.active = old.stop_emergency.active
        self._field = field_
        self._set_camera(camera)

    def _new_camera(self, field_: Field) -> tuple[ThreadedRowCamera, Any]:
        """A row camera on a field's simulated crop, and the crop. Slow (the renderer's
        textures take most of a second): built outside the loop's lock."""
        # Imported here: only the camera missions need the crop.
        from rowpilot.vision.crop import CropField, CropParams

        crop = CropField.for_field(
            field_, CropParams(row_spacing_m=field_.settings.row_spacing_m), self.seed
        )
        p = self.row_camera_params
        detector = make_detector(self.vision, self.camera, crop, p, self.seed)
        return ThreadedRowCamera(detector, p, camera_rng(self.seed)), crop

    def _set_camera(self, camera: tuple[ThreadedRowCamera, Any] | None) -> None:
        """Give the embedded simulator a row camera (or take it away); a hardware robot brings
        its own camera."""
        old = self.row_camera
        if isinstance(old, ThreadedRowCamera):
            old.close()
        self.row_camera = None
        self.crop = None
        robot = self.robot
        if not isinstance(robot, SimulatedRobot) or robot.has_own_camera:
            if camera is not None:
                camera[0].close()
            return
        if camera is not None:
            self.row_camera, self.crop = camera
        robot.row_camera = self.row_camera

    def _take_events(self) -> list[Event]:
        """The navigator's events since the last call (so the list does not grow for ever)."""
        events, self.navigator.events = self.navigator.events, []
        return events

    def _sim_robot(self, frame: FieldFrame, pose: Pose) -> Robot:
        """The embedded simulator, standing at ``pose`` (the default robot)."""
        return SimRobot(self.vehicle, frame, default_gnss(), pose, seed=self.seed)

    def start(self) -> None:
        """Start the loop thread."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="control-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop thread (ending a run in progress as aborted)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self.lock:
            if self.run is not None:
                self._finish("aborted", "server stopped")
            ending = self._ending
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
            if not self.remote.autonomous and wall - self._joystick_wall > JOYSTICK_TIMEOUT_S:
                self.remote.speed_mps = 0.0
            link_age = wall - self._heartbeat_wall if self.remote.autonomous else 0.0
            done = step.control_step(self.robot, self.navigator, self.remote, link_age)
            sensed, act = done.sensed, done.actuation
            self._last_sensed = sensed
            reading = self.robot.last_reading
            if reading is not None and (not self._readings or self._readings[-1] is not reading):
                self._readings.append(reading)
                self._reading_cond.notify_all()
            self._safety_pause()
            frame = self._telemetry(sensed, act)
            events = self._take_events()
            mapped = self._mapped_rows(sensed.t_s)
            self._record(sensed, act, frame, events)
            self.last_frame = frame
            stored, self._outbox = self._outbox, []
            step.advance(self.robot)
        self.publish(frame)
        for e in (*events, *stored):
            self.publish({"type": "event", **e.to_json()})
        if mapped is not None:
            self.publish({"type": "event", **mapped.to_json()})
        return frame

    def _mapped_rows(self, t_s: float) -> Event | None:
        """Store the row positions mapped this tick with the run, and the event that shows them
        (not stored as an event: the positions are in ``mapped_rows``)."""
        points = self.navigator.take_mapped_rows()
        run = self.run
        if not points or run is None:
            return None
        frame = self.robot.frame
        if self.writer is not None:
            for m in points:
                geo = frame.point_to_wgs84(m.point.x, m.point.y)
                self.writer.add_mapped_row(
                    run.id, m.point.t_s, m.point.x, m.point.y, float(geo.lat), float(geo.lon)
                )
        run.mapped_points += len(points)
        k = points[0].pass_index
        return Event(
            t_s,
            EventKind.MAPPED_ROWS,
            f"{len(points)} crop row positions mapped on pass {k + 1}",
            "FollowRow",
            {
                "pass": k + 1,
                "points": [[m.point.x, m.point.y] for m in points],
                "front": [m.point.front for m in points],
                "t": [m.point.t_s for m in points],
            },
        )

    # --- telemetry and storage -----------------------------------------------------------

    def _telemetry(self, sensed: Sensed, act: Actuation) -> dict[str, Any]:
        nav = self.navigator
        pose = sensed.pose
        if pose is not None:
            geo = self.robot.frame.point_to_wgs84(pose.x, pose.y)
            pose_json: dict[str, Any] | None = {
                "x": pose.x,
                "y": pose.y,
                "heading": pose.heading,
                "lat": geo.lat,
                "lon": geo.lon,
            }
        else:
            pose_json = None
        m = act.motion
        truth = self.robot.truth()
        auto, act_mid, rows = nav.supervisor.perception
        wheels = sensed.wheels
        run = self.run
        fr = nav.follow_row
        line = fr.line
        vision: dict[str, Any] | None = None
        if nav.mission_spec.camera and run is not None:
            vision = {
                "images": fr.images_seen,
                "images_added": fr.images_added,
                "points": len(fr.points),
                "reg_points": line.points if line else 0,
                "row_fitted": line is not None,
                "line": ({"x": line.x, "y": line.y, "heading": line.heading_rad} if line else None),
                "row_lateral_error_m": line.lateral_error_m if line else None,
                "row_heading_error_rad": line.heading_error_rad if line else None,
            }
        return {
            "type": "telemetry",
            "t": sensed.t_s,
            "mission": run.mission_kind if run else None,
            "vision": vision,
            "mode": "autonomous" if self.remote.autonomous else "manual",
            "estop": nav.stop_emergency.engaged,
            "emergency_sources": dict(nav.stop_emergency.active),
            "paused": nav.paused,
            "run_id": run.id if run else None,
            "run_status": run.status if run else None,
            "pause_reason": run.pause_reason if run else None,
            "store": self._store_health(),
            "pass": (run.mission.current + 1) if run else None,
            "field_id": run.field_id if run else None,
            "pose": pose_json,
            "true_pose": (
                {"x": truth.x, "y": truth.y, "heading": truth.heading} if truth else None
            ),
            "speed_setpoint_mps": _speed_setpoint(act),
            "speed_mps": self.robot.speed_mps,
            "lateral_error_m": m.lateral_error_m if m else 0.0,
            "heading_error_rad": m.heading_error_rad if m else 0.0,
            "gps_quality": sensed.gnss_quality.value,
            "transmitted": act.transmitted,
            "behaviours": nav.supervisor.state(),
            "perception": {
                "Autonomous": bool(auto),
                "ActInMidField": bool(act_mid),
                "RowsInViewOfCam": bool(rows),
            },
            "lamps": act.lamps,
            "hitch": {"height_m": self.robot.hitch_height_m, "target_m": nav.hitch.target_m},
            "wheels": [
                {
                    "angle_rad": w.angle_rad if w else None,
                    "speed_mps": w.speed_mps if w else None,
                    "angle_setpoint_rad": act.setpoints.angles_rad[i],
                    "speed_setpoint_mps": act.setpoints.speeds_mps[i],
                }
                for i, w in enumerate(wheels)
            ],
        }

    def _record(
        self, sensed: Sensed, act: Actuation, frame: dict[str, Any], events: list[Event]
    ) -> None:
        run = self.run
        if run is None:
            return
        truth = self.robot.truth() or sensed.pose or Pose(math.nan, math.nan, math.nan)
        run.samples.record(sensed, act, self.navigator, truth, self.robot.speed_mps)
        m = act.motion
        nav = self.navigator
        if self.writer is not None:
            p = frame["pose"] or {}
            self.writer.add_sample(
                run.id,
                {
                    "t": sensed.t_s,
                    "x": p.get("x"),
                    "y": p.get("y"),
                    "heading": p.get("heading"),
                    "lat": p.get("lat"),
                    "lon": p.get("lon"),
                    "speed_mps": frame["speed_mps"],
                    "speed_setpoint_mps": frame["speed_setpoint_mps"],
                    "lateral_error_m": m.lateral_error_m if m else None,
                    "heading_error_rad": m.heading_error_rad if m else None,
                    "gps_quality": frame["gps_quality"],
                    "behaviour": act.transmitted,
                    "pass_index": run.mission.current,
                    "act_in_mid_field": nav.check_actuator.act_in_mid_field,
                    "rows_in_view": nav.check_rows.rows_in_view,
                    "mode": frame["mode"],
                    "estop": frame["estop"],
                    "behaviours": encode_state(frame["behaviours"]),
                    **{
                        column: w["angle_rad"]
                        for column, w in zip(WHEEL_ANGLE_COLUMNS, frame["wheels"], strict=True)
                    },
                },
            )
            for e in events:
                self.writer.add_event(run.id, e)
        # The run ends by itself when the mission is done, or when a stop behaviour has
        # stopped the robot.
        if run.status in ("running", "paused") and self.robot.speed_mps < 1e-3:
            if run.mission.done:
                self._finish("completed", f"all {run.mission.pass_count} passes done")
            elif nav.stop_outside.engaged:
                self._finish("stopped", "StopOutsideField stopped the robot")

    def _finish(self, status: str, outcome: str) -> None:
        run = self.run
        if run is None:
            return
        run.status = next_status(run.id, run.status, RunAction.FINISH, status)
        summary: dict[str, Any] = {
            "passes_completed": run.mission.completed,
            "pass_count": run.mission.pass_count,
            "stopped_outside_field": self.navigator.stop_outside.engaged,
            "emergency": dict(self.navigator.stop_emergency.active),
        }
        if self.navigator.mission_spec.camera:
            fr = self.navigator.follow_row
            summary["vision"] = {
                "mission": run.mission_kind,
                "detector": self.vision,
                "images": fr.images_seen,
                "images_added": fr.images_added,
                "mapped_points": run.mapped_points,
            }
        self._run_event(run, f"run {status}: {outcome}", {"status": status})
        ended_at = time.time()
        self._store_run_status(run.id, status, outcome=outcome, ended_at=ended_at)
        if self.store is not None:
            # The statistics are computed off the loop: over an hour-long run they take a
            # noticeable time. The status is queued already, in the order of the transitions.
            self._ending = threading.Thread(
                target=self._store_stats,
                args=(run, status, summary),
                name=f"run-{run.id}-end",
                daemon=True,
            )
            self._ending.start()
        self.remote.autonomous = False
        self.navigator.set_mission(None)
        self._set_camera(None)
        self.run = None

    def _store_stats(self, run: LiveRun, status: str, summary: dict[str, Any]) -> None:
        try:
            passes, turns = pass_and_turn_stats(
                run.samples, run.mission.pass_count, run.settings["speed_mps"]
            )
            stats = {"passes": passes, "turns": turns, **summary}
            self._store_run_status(run.id, status, stats=stats)
        except Exception:
            log.exception("could not store the end of run %s", run.id)

    def _store_run_status(
        self,
        run_id: int,
        status: str,
        *,
        outcome: str | None = None,
        stats: dict[str, Any] | None = None,
        ended_at: float | None = None,
    ) -> None:
        """Queue a run's status for the one writer, behind everything queued before it: the
        store sees the transitions in the order the loop made them, and gets them once it can
        write again if it cannot now."""
        if self.writer is not None:
            self.writer.update_run(run_id, status, outcome=outcome, stats=stats, ended_at=ended_at)
        elif self.store is not None:
            self.store.set_status(run_id, status, outcome=outcome, stats=stats, ended_at=ended_at)

    def _store_health(self) -> dict[str, Any]:
        """The run store's health as telemetry shows it."""
        problem = self._store_problem()
        return {"ok": problem is None, "reason": problem}

    def _store_problem(self) -> str | None:
        """Why the run store cannot write now, or None."""
        health = self.writer.health if self.writer is not None else None
        return None if health is None or health.ok else health.reason or "unknown"

    def _emergency_refusal(self) -> str | None:
        """Why nothing may start driving now because of an emergency stop, or None."""
        active = self.navigator.stop_emergency.active
        return (
            f"emergency stop active ({', '.join(sorted(active))}): reset it first"
            if active
            else None
        )

    def start_refusal(self) -> str | None:
        """Why a run cannot start now (a run in progress, an emergency stop, a store that cannot
        write), or None. Call under the lock."""
        if self.run is not None:
            return f"run {self.run.id} is in progress: stop it first"
        problem = self._store_problem()
        return self._emergency_refusal() or (
            f"the run store cannot write: {problem}" if problem else None
        )

    def _flush(self, timeout_s: float = 2.0) -> bool:
        """Wait (outside the lock) until the writer has stored what is queued; False when the
        store cannot write now (it keeps the rows and retries)."""
        if self.writer is None:
            return True
        if not self.writer.health.ok:
            return False  # it keeps what is queued and retries; no use waiting here
        try:
            self.writer.flush(timeout_s=timeout_s)
        except (StoreError, TimeoutError) as exc:
            log.warning("run store: %s", exc)
            return False
        return True

    # --- the run's lifecycle (under the lock) ------------------------------------------

    def _pause(self, run: LiveRun, cause: PauseCause, reason: str) -> None:
        """Hold the robot, keeping the mission; the reason is shown and stored."""
        run.status = next_status(run.id, run.status, RunAction.PAUSE)
        run.pause_cause, run.pause_reason = cause, reason
        self.navigator.paused = True
        self._run_event(run, f"run paused: {reason}", {"status": "paused", "cause": cause.value})
        self._store_run_status(run.id, "paused")

    def _run_event(self, run: LiveRun, text: str, data: dict[str, Any]) -> None:
        """A lifecycle event: stored now, published with the next frame."""
        event = Event(self.robot.now(), EventKind.MODE, text, None, data)
        self._outbox.append(event)
        if self.writer is not None:
            self.writer.add_event(run.id, event)

    def _safety_pause(self) -> None:
        """A stop the operator did not ask for pauses the run: once its cause is gone and the
        stop reset, the robot stays where it is until the operator resumes."""
        run = self.run
        if run is None or run.status != "running":
            return
        emergency = self.navigator.stop_emergency.active
        if emergency:
            source, cause = next(iter(emergency.items()))
            self._pause(run, PauseCause.EMERGENCY, f"emergency stop ({source}): {cause}")
            return
        problem = self._store_problem()
        if problem is not None:
            self._pause(run, PauseCause.STORE, f"the run store cannot write: {problem}")

    # --- commands (any thread) -----------------------------------------------------------

    def heartbeat(self) -> None:
        """An operator is there."""
        with self.lock:
            self._heartbeat_wall = self.clock.now()

    def estop(self, source: str, reason: str) -> dict[str, Any]:
        """Engage the emergency stop now, not at the next tick."""
        with self.lock:
            self.navigator.stop_emergency.engage(self.robot.now(), source, reason)
            self.robot.neutral()
            # The joystick's last command is void: after a reset only a new one drives.
            self.remote.speed_mps = self.remote.steer_rad = 0.0
            self._joystick_wall = -math.inf
            run = self.run
            paused = run.id if run is not None and run.status == "running" else None
            # The stop's own event first, stored now: the pause it causes comes after it.
            for event in (*self._take_events(), *self.navigator.stop_emergency.take_events()):
                self._outbox.append(event)
                if run is not None and self.writer is not None:
                    self.writer.add_event(run.id, event)
            self._safety_pause()
            frame = dict(self.last_frame or {})
            frame.update(
                type="telemetry",
                estop=True,
                emergency_sources=dict(self.navigator.stop_emergency.active),
                speed_setpoint_mps=0.0,
            )
            if run is not None:
                frame.update(
                    paused=self.navigator.paused,
                    run_status=run.status,
                    pause_reason=run.pause_reason,
                )
            self.last_frame = frame
            events = self._take_events()
            if self.run is not None and self.writer is not None:
                for e in events:
                    self.writer.add_event(self.run.id, e)
        self.publish(frame)
        for e in events:
            self.publish({"type": "event", **e.to_json()})
        return {
            "estop": True,
            "sources": sorted(frame["emergency_sources"]),
            "run_paused": paused,
        }

    def note_estop(self, text: str) -> None:
        """Log who pressed an e-stop and why (the request's metadata) with the run."""
        with self.lock:
            run = self.run
            if run is not None and self.writer is not None:
                self.writer.add_event(
                    run.id,
                    Event(self.robot.now(), EventKind.EMERGENCY, text, "StopOnEmergency", {}),
                )

    def estop_reset(self) -> dict[str, Any]:
        """Release every emergency source whose cause is gone (judged on the last tick's
        perception, with the operator link as it is now)."""
        with self.lock:
            last = self._last_sensed
            if last is None:
                still = sorted(self.navigator.stop_emergency.active)
            else:
                link_age = (
                    self.clock.now() - self._heartbeat_wall if self.remote.autonomous else 0.0
                )
                still = self.navigator.stop_emergency.reset(replace(last, link_age_s=link_age))
        return {"estop": bool(still), "sources": still}

    def drive(self, speed_mps: float, steer_rad: float, mode: SteeringMode) -> None:
        """Joystick input (manual mode only)."""
        with self.lock:
            if self.remote.autonomous:
                raise ControlError("the robot is in autonomous mode: stop the run to drive it")
            refusal = self._emergency_refusal()
            if refusal:
                raise ControlError(refusal)
            self.remote.speed_mps = speed_mps
            self.remote.steer_rad = steer_rad
            self.remote.mode = mode
            self._joystick_wall = self.clock.now()
            self._heartbeat_wall = self._joystick_wall

    def start_run(
        self,
        run_id: int,
        field_id: int,
        field_: Field,
        first_turn: TurnDirection | None,
        speed_mps: float,
        passes: int | None = None,
        mission: MissionKind = "gps",
    ) -> LiveRun:
        """Put the robot at the first pass of a field and start driving it autonomously on a
        mission (``gps``, ``map-rows`` or ``follow-rows``)."""
        if mission not in MISSIONS:
            raise ControlError(f"unknown mission {mission!r}")
        camera = None
        robot = self.robot
        if (
            MISSIONS[mission].camera
            and isinstance(robot, SimulatedRobot)
            and not robot.has_own_camera
        ):
            camera = self._new_camera(field_)  # outside the lock: the loop runs on meanwhile
        try:
            # The plan and the navigator (seconds on a large field) outside the lock: the loop
            # ticks and the e-stop engages meanwhile.
            plan = Mission.for_run(field_, first_turn, passes)
            navigator = self._navigator(field_, plan, mission)
            return self._start_run(
                run_id, field_id, field_, plan, speed_mps, mission, camera, navigator
            )
        except BaseException:
            if camera is not None and camera[0] is not self.row_camera:
                camera[0].close()
            raise

    def _start_run(
        self,
        run_id: int,
        field_id: int,
        field_: Field,
        plan: Mission,
        speed_mps: float,
        mission: MissionKind,
        camera: tuple[ThreadedRowCamera, Any] | None,
        navigator: Navigator,
    ) -> LiveRun:
        with self.lock:
            refusal = self.start_refusal()
            if refusal:
                raise ControlError(refusal)
            turn, count = plan.first_turn, plan.pass_count
            self._place(field_, plan, mission, camera, navigator)
            self.navigator.follow_path.speed_mps = speed_mps
            self.navigator.follow_headland.speed_mps = speed_mps
            self.navigator.follow_row.speed_mps = speed_mps
            settings = {
                "first_turn": turn,
                "speed_mps": speed_mps,
                "passes": count,
                "mission": mission,
            }
            self.run = LiveRun(
                run_id, field_id, field_, plan, settings, self.robot.now(), mission_kind=mission
            )
            self.remote.autonomous = True
            self.remote.speed_mps = 0.0
            self._heartbeat_wall = self.clock.now()
            self._run_event(
                self.run,
                f"run started: {mission}, {count} passes at {speed_mps:g} m/s, first turn {turn}",
                {"status": "running", **settings},
            )
            return self.run

    def pause(self, run_id: int | None = None) -> dict[str, Any]:
        """Hold the robot, keeping the mission (the operator's pause).

        Raises:
            ControlError: no such run in progress, or it is not running.
        """
        with self.lock:
            run = self._current(run_id)
            try:
                self._pause(run, PauseCause.OPERATOR, "paused by the operator")
            except TransitionError as exc:
                raise ControlError(str(exc)) from None
            reason = run.pause_reason
        return {"status": "paused", "reason": reason, "stored": self._flush()}

    def resume(self, run_id: int | None = None) -> dict[str, Any]:
        """Go on after a pause: the only way a paused run drives again.

        Raises:
            ControlError: no such run in progress, it is not paused, an emergency stop is
                still active, or the run store cannot write.
        """
        with self.lock:
            run = self._current(run_id)
            if run.status == "paused":
                problem = self._store_problem()
                refusal = self._emergency_refusal() or (
                    f"the run store cannot write: {problem}" if problem else None
                )
                if refusal:
                    raise ControlError(refusal)
            try:
                run.status = next_status(run.id, run.status, RunAction.RESUME)
            except TransitionError as exc:
                raise ControlError(str(exc)) from None
            run.pause_cause = run.pause_reason = None
            self.navigator.paused = False
            # The operator's presence counts from the resume, not from before the pause.
            self._heartbeat_wall = self.clock.now()
            self._run_event(run, "run resumed by the operator", {"status": "running"})
            self._store_run_status(run.id, "running")
        return {"status": "running", "reason": None, "stored": self._flush()}

    def stop_run(
        self, reason: str = "stopped by the operator", run_id: int | None = None
    ) -> dict[str, Any]:
        """End the run; the robot stands still in manual mode. Returns once the run's end
        (status, statistics) is stored, or the store said it cannot write now (then they are
        stored once it can).

        Raises:
            ControlError: no such run in progress.
        """
        with self.lock:
            self._current(run_id)
            self._finish("stopped", reason)
            ending = self._ending
        if ending is not None:
            ending.join(timeout=30.0)
        return {"status": "stopped", "reason": reason, "stored": self._flush(5.0)}

    def place_robot(self, pose: Pose) -> None:
        """Put the simulated robot at a pose (the simulator's teleport, for demos and tests).

        Raises:
            ControlError: the robot is not the simulator, a run is in progress, or the robot
                is in autonomous mode.
        """
        with self.lock:
            if not isinstance(self.robot, SimulatedRobot):
                raise ControlError("the robot is not simulated")
            if self.run is not None:
                raise ControlError(f"run {self.run.id} is in progress: stop it first")
            if self.remote.autonomous:
                raise ControlError("the robot is in autonomous mode: stop the run first")
            self.robot.place(pose)
            # A joystick command from before must not drive it off from its new place.
            self.remote.speed_mps = 0.0

    def _current(self, run_id: int | None = None) -> LiveRun:
        run = self.run
        if run is None or (run_id is not None and run.id != run_id):
            raise ControlError(
                "no run in progress" if run_id is None else f"run {run_id} is not in progress"
            )
        return run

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


def _speed_setpoint(act: Actuation) -> float:
    """The transmitted speed setpoint of the robot middle."""
    return act.command.speed_mps
