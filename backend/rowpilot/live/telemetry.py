"""What a tick of the live loop publishes and stores, built from plain data: the telemetry frame
(``live/frame.py``'s model; its JSON is the WebSocket's ``telemetry`` message), the sample stored
from it, the mapped-rows event and the summary stored with a run's end. No I/O, no clock, no
lock: the loop calls them under its lock.
"""

from __future__ import annotations

from typing import Any, Literal, cast

from rowpilot.behaviours.tracking import steering_pose
from rowpilot.events import Event, EventKind
from rowpilot.live.frame import (
    BehaviourState,
    CameraMounting,
    Hitch,
    Lamps,
    Perception,
    RowLine,
    StoreHealth,
    TelemetryFrame,
    TelemetryPose,
    TruePose,
    VisionTelemetry,
    WheelTelemetry,
)
from rowpilot.live.run import LiveRun
from rowpilot.navigator import MappedRowPoint, Navigator
from rowpilot.robot import Actuation, Robot, Sensed
from rowpilot.runs.store import WHEEL_ANGLE_COLUMNS
from rowpilot.sensors.row_camera import Vision
from rowpilot.supervisor import encode_state

#: A run in progress, as telemetry shows it.
RunStatus = Literal["running", "paused"]


def telemetry_frame(
    sensed: Sensed,
    act: Actuation,
    nav: Navigator,
    robot: Robot,
    run: LiveRun | None,
    *,
    autonomous: bool,
    store: dict[str, Any],
    mounting: dict[str, Any] | None = None,
) -> TelemetryFrame:
    """The telemetry frame of a tick, as the one model that defines it (``live/frame.py``).

    Args:
        sensed: the tick's perception.
        act: the tick's actuation.
        nav: the navigator that computed it.
        robot: the robot (its frame, true pose, speed and hitch).
        run: the run in progress, or None.
        autonomous: whether the robot is in autonomous mode.
        store: the run store's health (``{"ok": ..., "reason": ...}``).
        mounting: the camera mounting's online estimate (``OnlineMounting.state``), if any.
    """
    pose = steering_pose(sensed, nav.params.steer_on)
    pose_model: TelemetryPose | None = None
    if pose is not None:
        geo = robot.frame.point_to_wgs84(pose.x, pose.y)
        pose_model = TelemetryPose(
            x=pose.x, y=pose.y, heading=pose.heading, lat=geo.lat, lon=geo.lon
        )
    m = act.motion
    truth = robot.truth()
    auto, act_mid, rows = nav.supervisor.perception
    fr = nav.follow_row
    line = fr.line
    vision: VisionTelemetry | None = None
    if nav.mission_spec.camera and run is not None:
        vision = VisionTelemetry(
            images=fr.images_seen,
            images_added=fr.images_added,
            points=len(fr.points),
            reg_points=line.points if line else 0,
            row_fitted=line is not None,
            line=RowLine(x=line.x, y=line.y, heading=line.heading_rad) if line else None,
            row_lateral_error_m=line.lateral_error_m if line else None,
            row_heading_error_rad=line.heading_error_rad if line else None,
            mounting=CameraMounting.model_validate(mounting) if mounting else None,
        )
    return TelemetryFrame(
        type="telemetry",
        t=sensed.t_s,
        mission=run.mission_kind if run else None,
        vision=vision,
        mode="autonomous" if autonomous else "manual",
        estop=nav.stop_emergency.engaged,
        emergency_sources=dict(nav.stop_emergency.active),
        paused=nav.paused,
        run_id=run.id if run else None,
        run_status=cast(RunStatus, run.status) if run else None,
        pause_reason=run.pause_reason if run else None,
        store=StoreHealth(**store),
        field_id=run.field_id if run else None,
        pose=pose_model,
        true_pose=TruePose(x=truth.x, y=truth.y, heading=truth.heading) if truth else None,
        speed_setpoint_mps=act.command.speed_mps,
        speed_mps=robot.speed_mps,
        lateral_error_m=m.lateral_error_m if m else 0.0,
        heading_error_rad=m.heading_error_rad if m else 0.0,
        gps_quality=sensed.gnss_quality,
        transmitted=act.transmitted,
        behaviours={
            name: BehaviourState(**state) for name, state in nav.supervisor.state().items()
        },
        perception=Perception(
            Autonomous=bool(auto), ActInMidField=bool(act_mid), RowsInViewOfCam=bool(rows)
        ),
        lamps=Lamps(**act.lamps),
        hitch=Hitch(height_m=robot.hitch_height_m, target_m=nav.hitch.target_m),
        wheels=[
            WheelTelemetry(
                angle_rad=w.angle_rad if w else None,
                speed_mps=w.speed_mps if w else None,
                angle_setpoint_rad=act.setpoints.angles_rad[i],
                speed_setpoint_mps=act.setpoints.speeds_mps[i],
            )
            for i, w in enumerate(sensed.wheels)
        ],
        # ``pass`` is a Python keyword: given by its name on the wire.
        **{"pass": (run.mission.current + 1) if run else None},
    )


def frame_json(frame: TelemetryFrame) -> dict[str, Any]:
    """The frame as the WebSocket sends it (and ``GET /api/state`` answers): its JSON keys,
    ``pass`` by its name on the wire."""
    return frame.model_dump(mode="json", by_alias=True)


def stored_sample(
    sensed: Sensed, act: Actuation, nav: Navigator, run: LiveRun, frame: TelemetryFrame
) -> dict[str, Any]:
    """The sample a tick stores with the run, from its telemetry frame (``telemetry_frame``)."""
    m = act.motion
    p = frame.pose
    truth = frame.true_pose
    wheels = frame.wheels or []
    return {
        "t": sensed.t_s,
        "x": p.x if p else None,
        "y": p.y if p else None,
        "heading": p.heading if p else None,
        "lat": p.lat if p else None,
        "lon": p.lon if p else None,
        "speed_mps": frame.speed_mps,
        "speed_setpoint_mps": frame.speed_setpoint_mps,
        "lateral_error_m": m.lateral_error_m if m else None,
        "heading_error_rad": m.heading_error_rad if m else None,
        "gps_quality": frame.gps_quality.value if frame.gps_quality else None,
        "behaviour": act.transmitted,
        "pass_index": run.mission.current,
        "act_in_mid_field": nav.check_actuator.act_in_mid_field,
        "rows_in_view": nav.check_rows.rows_in_view,
        "mode": frame.mode,
        "estop": frame.estop,
        "behaviours": encode_state(
            {
                name: {"released": b.released, "suppressed": b.suppressed}
                for name, b in (frame.behaviours or {}).items()
            }
        ),
        **{column: w.angle_rad for column, w in zip(WHEEL_ANGLE_COLUMNS, wheels, strict=True)},
        "hitch_m": frame.hitch.height_m if frame.hitch else None,
        "true_x": truth.x if truth else None,
        "true_y": truth.y if truth else None,
        "true_heading": truth.heading if truth else None,
        "passes_done": run.mission.completed,
        "pass_entered": run.mission.entered_current,
        "turn_leg": nav.follow_headland.leg,
    }


def mapped_rows_event(t_s: float, points: list[MappedRowPoint]) -> Event:
    """The event that shows the row positions mapped in a tick (not stored as an event: the
    positions are stored in ``mapped_rows``). ``points`` is not empty."""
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


def run_summary(run: LiveRun, nav: Navigator, detector: Vision) -> dict[str, Any]:
    """What a run's end stores besides the pass and turn statistics."""
    summary: dict[str, Any] = {
        "passes_completed": run.mission.completed,
        "pass_count": run.mission.pass_count,
        "stopped_outside_field": nav.stop_outside.engaged,
        "emergency": dict(nav.stop_emergency.active),
    }
    if nav.mission_spec.camera:
        fr = nav.follow_row
        summary["vision"] = {
            "mission": run.mission_kind,
            "detector": detector,
            "images": fr.images_seen,
            "images_added": fr.images_added,
            "mapped_points": run.mapped_points,
        }
    return summary
