"""The dicts a tick of the live loop publishes and stores, built from plain data: the telemetry
frame (the WebSocket's ``telemetry`` message), the stored sample, the mapped-rows event and the
summary stored with a run's end. No I/O, no clock, no lock: the loop calls them under its lock.
"""

from __future__ import annotations

from typing import Any

from rowpilot.events import Event, EventKind
from rowpilot.live.run import LiveRun
from rowpilot.navigator import MappedRowPoint, Navigator
from rowpilot.robot import Actuation, Robot, Sensed
from rowpilot.runs.store import WHEEL_ANGLE_COLUMNS
from rowpilot.sensors.row_camera import Vision
from rowpilot.supervisor import encode_state


def telemetry_frame(
    sensed: Sensed,
    act: Actuation,
    nav: Navigator,
    robot: Robot,
    run: LiveRun | None,
    *,
    autonomous: bool,
    store: dict[str, Any],
) -> dict[str, Any]:
    """The telemetry frame of a tick.

    Args:
        sensed: the tick's perception.
        act: the tick's actuation.
        nav: the navigator that computed it.
        robot: the robot (its frame, true pose, speed and hitch).
        run: the run in progress, or None.
        autonomous: whether the robot is in autonomous mode.
        store: the run store's health (``{"ok": ..., "reason": ...}``).
    """
    pose = sensed.pose
    if pose is not None:
        geo = robot.frame.point_to_wgs84(pose.x, pose.y)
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
    truth = robot.truth()
    auto, act_mid, rows = nav.supervisor.perception
    wheels = sensed.wheels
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
        "mode": "autonomous" if autonomous else "manual",
        "estop": nav.stop_emergency.engaged,
        "emergency_sources": dict(nav.stop_emergency.active),
        "paused": nav.paused,
        "run_id": run.id if run else None,
        "run_status": run.status if run else None,
        "pause_reason": run.pause_reason if run else None,
        "store": store,
        "pass": (run.mission.current + 1) if run else None,
        "field_id": run.field_id if run else None,
        "pose": pose_json,
        "true_pose": ({"x": truth.x, "y": truth.y, "heading": truth.heading} if truth else None),
        "speed_setpoint_mps": _speed_setpoint(act),
        "speed_mps": robot.speed_mps,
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
        "hitch": {"height_m": robot.hitch_height_m, "target_m": nav.hitch.target_m},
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


def stored_sample(
    sensed: Sensed, act: Actuation, nav: Navigator, run: LiveRun, frame: dict[str, Any]
) -> dict[str, Any]:
    """The sample a tick stores with the run, from its telemetry frame (``telemetry_frame``)."""
    m = act.motion
    p = frame["pose"] or {}
    return {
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


def _speed_setpoint(act: Actuation) -> float:
    """The transmitted speed setpoint of the robot middle."""
    return act.command.speed_mps
