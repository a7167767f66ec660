"""The live loop's command interface: the run's lifecycle (start, pause, resume, stop, the
pauses the loop makes by itself, the run's end) and the operator's commands (heartbeat,
joystick, emergency stop, placing the simulator).

A mixin of ``ControlLoop``, whose state it works on: every command takes the loop's lock around
plain state changes, and what waits (building a navigator or a camera, flushing the store,
storing a run's end) waits outside it.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from rowpilot.clock import Clock
from rowpilot.events import Event, EventKind
from rowpilot.field.model import Field, TurnDirection
from rowpilot.geometry import Pose
from rowpilot.live import telemetry
from rowpilot.live.recorder import Recorder
from rowpilot.live.run import FIX_FRESH_S, LiveRun, join_plan
from rowpilot.navigator import Navigator
from rowpilot.planning.mission import Mission
from rowpilot.robot import RemoteControl, Robot, Sensed
from rowpilot.runs.lifecycle import PauseCause, RunAction, TransitionError, next_status
from rowpilot.runs.resume import ResumeError, ResumePoint, point_on_pass
from rowpilot.sensors.row_camera import RowCameraSource, ThreadedRowCamera, Vision
from rowpilot.supervisor import MISSIONS, MissionKind
from rowpilot.vehicle.kinematics import SteeringMode
from rowpilot.vehicle.params import VehicleParams


class ControlError(RuntimeError):
    """A command the robot cannot carry out now, with the reason."""


class Commands:
    """The run's lifecycle and the operator's commands, on ``ControlLoop``'s state."""

    if TYPE_CHECKING:
        # ControlLoop's state and set-up, which the commands work on.
        lock: threading.RLock
        clock: Clock
        vehicle: VehicleParams
        remote: RemoteControl
        robot: Robot
        navigator: Navigator
        run: LiveRun | None
        recorder: Recorder
        vision: Vision
        row_camera: RowCameraSource | None
        publish: Callable[[dict[str, Any]], None]
        last_frame: dict[str, Any] | None
        _heartbeat_wall: float
        _joystick_wall: float
        _last_sensed: Sensed | None
        _sensed_here: bool
        _outbox: list[Event]

        def _navigator(
            self, field_: Field, mission: Mission | None, kind: MissionKind
        ) -> Navigator: ...

        def _place(
            self,
            field_: Field,
            mission: Mission | None,
            kind: MissionKind = ...,
            camera: tuple[ThreadedRowCamera, Any] | None = ...,
            navigator: Navigator | None = ...,
            at: Pose | None = ...,
            stay: bool = ...,
        ) -> None: ...

        def _new_camera(self, field_: Field) -> tuple[ThreadedRowCamera, Any]: ...

        def _set_camera(self, camera: tuple[ThreadedRowCamera, Any] | None) -> None: ...

        def _take_events(self) -> list[Event]: ...

    # --- the run's end and what may start (under the lock) ------------------------------

    def _finish(self, status: str, outcome: str) -> None:
        """End the run in progress: its end stored, the robot in manual mode, no mission."""
        run = self.run
        if run is None:
            return
        run.status = next_status(run.id, run.status, RunAction.FINISH, status)
        summary = telemetry.run_summary(run, self.navigator, self.vision)
        self._run_event(run, f"run {status}: {outcome}", {"status": status})
        self.recorder.end_run(run, status, outcome, summary)
        self.remote.autonomous = False
        self.navigator.set_mission(None)
        self._set_camera(None)
        self.run = None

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
        problem = self.recorder.problem()
        return self._emergency_refusal() or (
            f"the run store cannot write: {problem}" if problem else None
        )

    # --- the run's lifecycle (under the lock) ------------------------------------------

    def _pause(self, run: LiveRun, cause: PauseCause, reason: str) -> None:
        """Hold the robot, keeping the mission; the reason is shown and stored."""
        run.status = next_status(run.id, run.status, RunAction.PAUSE)
        run.pause_cause, run.pause_reason = cause, reason
        self.navigator.paused = True
        self._run_event(run, f"run paused: {reason}", {"status": "paused", "cause": cause.value})
        self.recorder.update_run(run.id, "paused")

    def _run_event(self, run: LiveRun, text: str, data: dict[str, Any]) -> None:
        """A lifecycle event: stored now, published with the next frame."""
        event = Event(self.robot.now(), EventKind.MODE, text, None, data)
        self._outbox.append(event)
        self.recorder.add_event(run.id, event)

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
        problem = self.recorder.problem()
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
                if run is not None:
                    self.recorder.add_event(run.id, event)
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
            if self.run is not None:
                for e in events:
                    self.recorder.add_event(self.run.id, e)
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
            if run is not None:
                self.recorder.add_event(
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
        first_pass: int = 0,
        from_m: float = 0.0,
    ) -> LiveRun:
        """Put the robot at the first pass of a field (or pass ``first_pass``: a run that
        finishes a field begins at the first pass not worked, and takes it up ``from_m`` along
        it where it is worked that far from its start) and start driving it autonomously on a
        mission (``gps``, ``map-rows`` or ``follow-rows``)."""
        with self._run_camera(field_, mission) as camera:
            # The plan and the navigator (seconds on a large field) outside the lock: the loop
            # ticks and the e-stop engages meanwhile.
            plan = Mission.for_run(field_, first_turn, passes)
            if first_pass or from_m:
                plan.resume_at(first_pass, first_pass, from_m > 0.0)
            navigator = self._navigator(field_, plan, mission)
            # Driven along the pass, the hoe raised, to where its work from its start ends.
            hoe = (self.vehicle.hoe_x_m, self.vehicle.hoe_y_m)
            join = point_on_pass(first_pass, plan.line(first_pass), hoe, from_m) if from_m else None
            return self._start_run(
                run_id, field_id, field_, plan, speed_mps, mission, camera, navigator, join
            )

    @contextmanager
    def _run_camera(
        self, field_: Field, kind: MissionKind
    ) -> Iterator[tuple[ThreadedRowCamera, Any] | None]:
        """The row camera a run's mission needs (a simulated one, built outside the lock: the
        loop runs on meanwhile), closed again if the run does not start."""
        if kind not in MISSIONS:
            raise ControlError(f"unknown mission {kind!r}")
        camera = None
        robot = self.robot
        if MISSIONS[kind].camera and robot.simulated and not robot.has_own_camera:
            camera = self._new_camera(field_)
        try:
            yield camera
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
        join: ResumePoint | None,
    ) -> LiveRun:
        with self.lock:
            turn, count = plan.first_turn, plan.pass_count
            settings = {
                "first_turn": turn,
                "speed_mps": speed_mps,
                "passes": count,
                "mission": mission,
            }
            at = plan.start_pose(self.vehicle, k=plan.current) if plan.current else None
            self._begin(
                run_id, field_id, field_, plan, mission, camera, navigator, at, speed_mps, settings
            )
            assert self.run is not None
            self.run.resume_from = join
            self._run_event(
                self.run,
                f"run started: {mission}, {count} passes at {speed_mps:g} m/s, first turn {turn}",
                {"status": "running", **settings},
            )
            return self.run

    def _begin(
        self,
        run_id: int,
        field_id: int,
        field_: Field,
        plan: Mission,
        kind: MissionKind,
        camera: tuple[ThreadedRowCamera, Any] | None,
        navigator: Navigator,
        at: Pose | None,
        speed_mps: float,
        settings: dict[str, Any],
        stay: bool = False,
    ) -> None:
        """A run begins (or a stored one goes on), under the lock: unless refused, the robot
        placed (at its mission's start, or ``at``; ``stay``: where it is), the navigator at the
        run's speed and holding until the hoe is down, and the run going autonomous once the
        robot has a position where it was put (the loop's tick switches it)."""
        refusal = self.start_refusal()
        if refusal:
            raise ControlError(refusal)
        self._place(field_, plan, kind, camera, navigator, at=at, stay=stay)
        nav = self.navigator
        nav.hold_for_hoe = True
        nav.follow_path.speed_mps = speed_mps
        nav.follow_headland.speed_mps = speed_mps
        nav.follow_row.speed_mps = speed_mps
        self.run = LiveRun(
            run_id, field_id, field_, plan, settings, self.robot.now(), mission_kind=kind
        )
        self.run.awaiting_fix = True
        self.remote.autonomous = False
        self.remote.speed_mps = 0.0
        self._heartbeat_wall = self.clock.now()

    def resume_stored(
        self,
        run_id: int,
        field_id: int,
        field_: Field,
        settings: dict[str, Any],
        point: ResumePoint,
        gap_s: float = 1.0,
    ) -> LiveRun:
        """Take up an interrupted run (the server stopped or was killed while it ran) where its
        last stored sample left it: its mission at that cursor, the simulator put back where the
        robot was (a real robot is where it is), a turn generated again. The robot holds until
        the hitch is down, so the hoe works on from where it stopped. Its samples go on
        ``gap_s`` after the last stored.

        Raises:
            ControlError: a run in progress, an emergency stop, a store that cannot write, or a
                cursor this run's mission cannot have.
        """
        kind: MissionKind = settings.get("mission") or "gps"
        with self._run_camera(field_, kind) as camera:
            plan = Mission.for_run(field_, settings.get("first_turn"), settings.get("passes"))
            try:
                plan.resume_at(point.pass_index, point.passes_done, point.entered)
            except ValueError as exc:
                raise ControlError(f"run {run_id} cannot resume: {exc}") from None
            navigator = self._navigator(field_, plan, kind)
            return self._resume_stored(
                run_id, field_id, field_, settings, plan, kind, point, gap_s, camera, navigator
            )

    def _resume_stored(
        self,
        run_id: int,
        field_id: int,
        field_: Field,
        settings: dict[str, Any],
        plan: Mission,
        kind: MissionKind,
        point: ResumePoint,
        gap_s: float,
        camera: tuple[ThreadedRowCamera, Any] | None,
        navigator: Navigator,
    ) -> LiveRun:
        with self.lock:
            # Where the run's record says the robot was (its measured pose, which lags the truth
            # by the receiver's latency while it drives): the hoe goes on from the last point
            # the record shows worked, working a few centimetres twice rather than missing them.
            where = point.pose or point.true_pose
            at = Pose(*where) if where is not None and self.robot.simulated else None
            last = self._last_sensed if self._sensed_here else None
            if last is not None and last.pose is not None and last.gnss_age_s < FIX_FRESH_S:
                hoe = (self.vehicle.hoe_x_m, self.vehicle.hoe_y_m)
                try:  # the robot where it is now: refused at once if it cannot join from there
                    join_plan(run_id, point, plan, last.pose, hoe)
                except ResumeError as exc:
                    raise ControlError(str(exc)) from None
            speed = float(settings.get("speed_mps") or field_.settings.speed_mps)
            self._begin(
                run_id,
                field_id,
                field_,
                plan,
                kind,
                camera,
                navigator,
                at,
                speed,
                dict(settings),
                stay=True,
            )
            assert self.run is not None
            self.run.resume_from = point
            if point.turning and point.turn_a is not None and point.turn_heading is not None:
                heading = where[2] if where is not None else point.turn_heading
                self.navigator.follow_headland.resume_turn(
                    self.robot.now(), point.turn_a, point.turn_heading, point.turn_leg, heading
                )
            self.recorder.t_offset[run_id] = point.t + gap_s - self.run.started_t
            turning = (
                f"in the turn after pass {point.pass_index + 1}"
                if point.turning
                else (f"on pass {point.pass_index + 1}")
            )
            self._run_event(
                self.run,
                f"run resumed {turning} where it stopped ({point.passes_done} of "
                f"{plan.pass_count} passes done)",
                {
                    "status": "running",
                    "resumed": True,
                    "pass": point.pass_index,
                    "passes_done": point.passes_done,
                    "from_t": point.t,
                },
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
        return {"status": "paused", "reason": reason, "stored": self.recorder.flush()}

    def resume(self, run_id: int | None = None) -> dict[str, Any]:
        """Go on after a pause: the only way a paused run drives again.

        Raises:
            ControlError: no such run in progress, it is not paused, an emergency stop is
                still active, or the run store cannot write.
        """
        with self.lock:
            run = self._current(run_id)
            if run.status == "paused":
                problem = self.recorder.problem()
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
            self.recorder.update_run(run.id, "running")
        return {"status": "running", "reason": None, "stored": self.recorder.flush()}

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
            ending = self.recorder.ending
        if ending is not None:
            ending.join(timeout=30.0)
        return {"status": "stopped", "reason": reason, "stored": self.recorder.flush(5.0)}

    def place_robot(self, pose: Pose) -> None:
        """Put the simulated robot at a pose (the simulator's teleport, for demos and tests).

        Raises:
            ControlError: the robot is not the simulator, a run is in progress, or the robot
                is in autonomous mode.
        """
        with self.lock:
            if not self.robot.simulated:
                raise ControlError("the robot is not simulated")
            if self.run is not None:
                raise ControlError(f"run {self.run.id} is in progress: stop it first")
            if self.remote.autonomous:
                raise ControlError("the robot is in autonomous mode: stop the run first")
            self.robot.place(pose)
            # A joystick command from before must not drive it off from its new place, and
            # the position sensed before tells of where it was.
            self.remote.speed_mps = 0.0
            self._sensed_here = False

    def _current(self, run_id: int | None = None) -> LiveRun:
        run = self.run
        if run is None or (run_id is not None and run.id != run_id):
            raise ControlError(
                "no run in progress" if run_id is None else f"run {run_id} is not in progress"
            )
        return run
