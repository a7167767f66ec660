"""The 3D view (viser): the field, the passes, the headland paths, and the robot — chassis,
wheels at their angles, hitch and hoe, camera frustum — updated with every telemetry frame.

Replay mode adds a stored run's field, its driven track and a second, translucent robot at a
sample of the run (with its stored wheel angles), moved as the console scrubs through the run.

viser serves its own self-contained web client (it works offline), on a port of its own; the
server's root page links to it.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rowpilot.field.model import Field, polygon_xy
from rowpilot.geometry import Pose
from rowpilot.planning import plan_passes
from rowpilot.sensors.camera import CameraParams
from rowpilot.vehicle.params import VehicleParams

FIELD_COLOUR = (40, 140, 40)
HEADLAND_COLOUR = (170, 140, 60)
PASS_COLOUR = (60, 90, 200)
PATH_COLOUR = (220, 60, 40)
REPLAY_COLOUR = (60, 170, 230)
MAPPED_COLOUR = (10, 125, 60)
#: Live mapped-row positions are redrawn every this many new positions (not every image).
MAPPED_REDRAW_EVERY = 20
#: How long the track of a run still in progress is reused before it is read again (s).
ACTIVE_TRACK_TTL_S = 1.0
#: Replayed runs whose tracks are kept.
REPLAY_CACHE_RUNS = 8


def _yaw(angle: float) -> tuple[float, float, float, float]:
    """The wxyz quaternion of a rotation about z."""
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


def _ring_segments(xy: np.ndarray, z: float) -> np.ndarray:
    """Closed-ring line segments, shape (N, 2, 3)."""
    a = np.column_stack([xy, np.full(len(xy), z)])
    return np.stack([a, np.roll(a, -1, axis=0)], axis=1).astype(np.float32)


@dataclass(frozen=True)
class ReplayRun:
    """A stored run as the replay mode draws it.

    Attributes:
        run_id: the run.
        field_id: its field (None if the field was deleted).
        field: the field, checked and projected (None if deleted).
        track: the driven track, decimated: shape (N, 2), field-frame x and y in metres.
        mapped_rows: the row map of a mapping run, one fused line (M, 2) per pass.
        complete: whether the run had ended when it was read (else it is read again after
            :data:`ACTIVE_TRACK_TTL_S`).
        loaded_at: when it was read (``time.monotonic``).
    """

    run_id: int
    field_id: int | None
    field: Field | None
    track: np.ndarray
    complete: bool
    loaded_at: float
    mapped_rows: tuple[np.ndarray, ...] = ()


class Viewer3D:
    """A viser scene of the field and the robot, and in replay mode a stored run's track with a
    second robot."""

    def __init__(
        self,
        field: Field,
        host: str = "127.0.0.1",
        port: int = 8001,
        vehicle: VehicleParams | None = None,
        camera: CameraParams | None = None,
    ) -> None:
        import viser  # heavy: only when the view is wanted

        self.vehicle = v = vehicle or VehicleParams()
        self.camera = camera or CameraParams(x_m=v.camera_x_m, y_m=v.camera_y_m)
        self.port = port
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self._lock = threading.Lock()
        self.updates = 0
        self.field: Field | None = None
        self.headland_path: Any = None
        self.robot, self.wheels, self.hoe = self._add_robot("/robot", None, (230, 230, 230))
        cam = self.camera
        apex = np.array([cam.x_m, cam.y_m, cam.height_m], dtype=np.float32)
        corners = [np.array([x, y, 0.0], dtype=np.float32) for x, y in cam.footprint()]
        frustum = [(apex, c) for c in corners] + [
            (corners[i], corners[(i + 1) % 4]) for i in range(4)
        ]
        self.server.scene.add_line_segments(
            "/robot/camera", np.array(frustum, dtype=np.float32), (250, 200, 0), thickness=0.02
        )
        # Replay mode: hidden until a run is replayed.
        self.live_field: Field | None = None
        self.replay: ReplayRun | None = None
        self.replay_updates = 0
        self._replay_cache: OrderedDict[int, ReplayRun] = OrderedDict()
        self.replay_robot, self.replay_wheels, _ = self._add_robot(
            "/replay/robot", 0.35, REPLAY_COLOUR, visible=False
        )
        self.replay_track: Any = None
        self.replay_rows: Any = None
        # Crop-row positions mapped by the run in progress (FollowRow's c1 and c2).
        self.mapped: list[tuple[float, float]] = []
        self._mapped_drawn = 0
        self.mapped_cloud: Any = None
        self.set_field(field)

    def _add_robot(
        self,
        prefix: str,
        opacity: float | None,
        chassis_colour: tuple[int, int, int],
        visible: bool = True,
    ) -> tuple[Any, list[Any], Any]:
        """Chassis, wheels, hitch and hoe under a frame; returns the frame, the wheels (in the
        vehicle's wheel order) and the hoe."""
        v = self.vehicle
        scene = self.server.scene
        frame = scene.add_frame(prefix, show_axes=False, visible=visible)
        length = v.front_x_m - v.rear_x_m
        scene.add_box(
            f"{prefix}/chassis",
            color=chassis_colour,
            dimensions=(length, 2 * v.half_width_m, 0.08),
            position=((v.front_x_m + v.rear_x_m) / 2.0, 0.0, 0.55),
            opacity=0.6 if opacity is None else opacity,
        )
        wheels = []
        for i, (x, y) in enumerate(v.wheel_positions):
            wheels.append(
                scene.add_box(
                    f"{prefix}/wheel{i}",
                    color=(30, 30, 30),
                    dimensions=(2 * v.wheel_radius_m, v.wheel_width_m, 2 * v.wheel_radius_m),
                    position=(x, y, v.wheel_radius_m),
                    opacity=opacity,
                )
            )
        scene.add_box(
            f"{prefix}/hitch",
            color=(120, 120, 120),
            dimensions=(0.12, 1.5, 0.12),
            position=(v.hoe_x_m, 0.0, v.hitch_max_m),
            opacity=opacity,
        )
        hoe = scene.add_box(
            f"{prefix}/hoe",
            color=(200, 40, 40),
            dimensions=(0.06, 0.06, 0.3),
            position=(v.hoe_x_m, v.hoe_y_m, 0.15),
            opacity=opacity,
        )
        return frame, wheels, hoe

    def set_field(self, field: Field) -> None:
        """Draw a field: its main area, headlands, surveyed rows and passes (the live field,
        which the view returns to when a replay is hidden). A new run starts here, so the
        mapped rows of the last one go."""
        self.live_field = field
        with self._lock:
            self.mapped = []
            self._mapped_drawn = 0
            if self.mapped_cloud is not None:
                self.mapped_cloud.remove()
                self.mapped_cloud = None
        self._draw_field(field)

    def _draw_field(self, field: Field) -> None:
        if field is self.field:
            return
        self.field = field
        scene = self.server.scene
        with self._lock:
            main = polygon_xy(field.main)
            scene.add_line_segments(
                "/field/main", _ring_segments(main, 0.01), FIELD_COLOUR, thickness=0.08
            )
            for k, h in enumerate(field.headlands, start=1):
                scene.add_line_segments(
                    f"/field/headland{k}",
                    _ring_segments(polygon_xy(h), 0.01),
                    HEADLAND_COLOUR,
                    thickness=0.06,
                )
            passes = plan_passes(field).passes
            segs = np.array([[[*p.start, 0.02], [*p.end, 0.02]] for p in passes], dtype=np.float32)
            scene.add_line_segments("/field/passes", segs, PASS_COLOUR, thickness=0.03)
            lo, hi = main.min(axis=0), main.max(axis=0)
            size = float(max(hi - lo) + 60.0)
            centre = (lo + hi) / 2.0
            scene.add_grid(
                "/grid",
                width=size,
                height=size,
                cell_size=1.0,
                section_size=10.0,
                position=(float(centre[0]), float(centre[1]), 0.0),
            )
            # New browsers open looking at the field from its south side, about 30° down.
            span = float(max(hi - lo))
            cam = self.server.initial_camera
            cam.up = (0.0, 0.0, 1.0)
            cam.look_at = (float(centre[0]), float(centre[1]), 0.0)
            cam.position = (float(centre[0]), float(centre[1]) - 0.9 * span, 0.5 * span)

    def update(self, frame: dict[str, Any]) -> None:
        """Follow a telemetry frame (robot pose and wheel angles) or an event frame (headland
        paths)."""
        if frame.get("type") == "event":
            if frame.get("kind") == "headland_path":
                self._draw_headland_path(frame.get("data") or {})
            elif frame.get("kind") == "mapped_rows":
                self._add_mapped((frame.get("data") or {}).get("points") or [])
            return
        pose = frame.get("true_pose") or frame.get("pose")
        if not pose:
            return
        with self._lock, self.server.atomic():
            self.robot.position = (pose["x"], pose["y"], 0.0)
            self.robot.wxyz = _yaw(pose["heading"])
            for handle, w in zip(self.wheels, frame.get("wheels") or [], strict=False):
                angle = w.get("angle_rad")
                if angle is not None:
                    handle.wxyz = _yaw(angle)
            self.updates += 1

    def _draw_headland_path(self, data: dict[str, Any]) -> None:
        path = data.get("path") or []
        if len(path) < 2:
            return
        pts = np.array([[x, y, 0.03] for x, y in path], dtype=np.float32)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        with self._lock:
            self.headland_path = self.server.scene.add_line_segments(
                "/headland_path", segs, PATH_COLOUR, thickness=0.04
            )
            for name, (x, y) in (data.get("points") or {}).items():
                self.server.scene.add_label(f"/headland_points/{name}", name, position=(x, y, 0.3))

    def _add_mapped(self, points: Sequence[Sequence[float]]) -> None:
        """Mapped crop-row positions of the run in progress, as green points on the soil."""
        with self._lock:
            self.mapped.extend((float(p[0]), float(p[1])) for p in points if len(p) >= 2)
            if len(self.mapped) - self._mapped_drawn < MAPPED_REDRAW_EVERY:
                return
            self._mapped_drawn = len(self.mapped)
            xyz = np.column_stack(
                [np.array(self.mapped, dtype=np.float32), np.full(len(self.mapped), 0.02)]
            ).astype(np.float32)
            self.mapped_cloud = self.server.scene.add_point_cloud(
                "/mapped_rows",
                points=xyz,
                colors=MAPPED_COLOUR,
                point_size=0.04,
                precision="float32",
            )

    # --- replay ----------------------------------------------------------------------------

    def cached_replay(self, run_id: int) -> ReplayRun | None:
        """A run's replay data if read before and still fresh (a run in progress is read again
        after :data:`ACTIVE_TRACK_TTL_S`)."""
        with self._lock:
            run = self._replay_cache.get(run_id)
            if run is None:
                return None
            if not run.complete and time.monotonic() - run.loaded_at > ACTIVE_TRACK_TTL_S:
                del self._replay_cache[run_id]
                return None
            self._replay_cache.move_to_end(run_id)
            return run

    def cache_replay(self, run: ReplayRun) -> None:
        """Keep a run's replay data (the last :data:`REPLAY_CACHE_RUNS` runs)."""
        with self._lock:
            self._replay_cache[run.run_id] = run
            self._replay_cache.move_to_end(run.run_id)
            while len(self._replay_cache) > REPLAY_CACHE_RUNS:
                self._replay_cache.popitem(last=False)

    def show_replay(self, run: ReplayRun, pose: Pose, wheel_angles: Sequence[float | None]) -> None:
        """Show a run's field and track, and the replay robot at a pose with its wheel angles
        (None: straight). Only the robot moves when the run is already shown."""
        if run.field is not None and run.field is not self.field:
            self._draw_field(run.field)
        with self._lock, self.server.atomic():
            if self.replay is not run:
                if self.replay_track is not None:
                    self.replay_track.remove()
                    self.replay_track = None
                pts = run.track
                if len(pts) >= 2:
                    xyz = np.column_stack([pts, np.full(len(pts), 0.04)]).astype(np.float32)
                    self.replay_track = self.server.scene.add_line_segments(
                        "/replay/track",
                        np.stack([xyz[:-1], xyz[1:]], axis=1),
                        REPLAY_COLOUR,
                        thickness=0.05,
                    )
                if self.replay_rows is not None:
                    self.replay_rows.remove()
                    self.replay_rows = None
                segs = [
                    np.stack([line[:-1], line[1:]], axis=1)
                    for line in run.mapped_rows
                    if len(line) >= 2
                ]
                if segs:
                    xy = np.concatenate(segs)  # (K, 2, 2)
                    z = np.full((*xy.shape[:2], 1), 0.03)
                    self.replay_rows = self.server.scene.add_line_segments(
                        "/replay/mapped_rows",
                        np.concatenate([xy, z], axis=2).astype(np.float32),
                        MAPPED_COLOUR,
                        thickness=0.05,
                    )
                self.replay = run
            self.replay_robot.position = (pose.x, pose.y, 0.0)
            self.replay_robot.wxyz = _yaw(pose.heading)
            for handle, angle in zip(self.replay_wheels, wheel_angles, strict=False):
                handle.wxyz = _yaw(angle if angle is not None else 0.0)
            self.replay_robot.visible = True
            self.replay_updates += 1

    def hide_replay(self) -> None:
        """Hide the replay robot and track; the live field is drawn again."""
        with self._lock:
            self.replay_robot.visible = False
            if self.replay_track is not None:
                self.replay_track.remove()
                self.replay_track = None
            if self.replay_rows is not None:
                self.replay_rows.remove()
                self.replay_rows = None
            self.replay = None
        if self.live_field is not None:
            self._draw_field(self.live_field)

    def stop(self) -> None:
        """Shut the viser server down."""
        self.server.stop()
