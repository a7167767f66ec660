"""The 3D view (viser): the field, the passes, the headland paths, and the robot — chassis,
wheels at their angles, hitch and hoe, camera frustum — updated with every telemetry frame.

viser serves its own self-contained web client (it works offline), on a port of its own; the
server's root page links to it.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from rowpilot.field.model import Field, polygon_xy
from rowpilot.planning import plan_passes
from rowpilot.sensors.camera import CameraParams
from rowpilot.vehicle.params import VehicleParams

FIELD_COLOUR = (40, 140, 40)
HEADLAND_COLOUR = (170, 140, 60)
PASS_COLOUR = (60, 90, 200)
PATH_COLOUR = (220, 60, 40)


def _yaw(angle: float) -> tuple[float, float, float, float]:
    """The wxyz quaternion of a rotation about z."""
    return (math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0))


def _ring_segments(xy: np.ndarray, z: float) -> np.ndarray:
    """Closed-ring line segments, shape (N, 2, 3)."""
    a = np.column_stack([xy, np.full(len(xy), z)])
    return np.stack([a, np.roll(a, -1, axis=0)], axis=1).astype(np.float32)


class Viewer3D:
    """A viser scene of the field and the robot."""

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
        scene = self.server.scene
        self.robot = scene.add_frame("/robot", show_axes=False)
        length = v.front_x_m - v.rear_x_m
        scene.add_box(
            "/robot/chassis",
            color=(230, 230, 230),
            dimensions=(length, 2 * v.half_width_m, 0.08),
            position=((v.front_x_m + v.rear_x_m) / 2.0, 0.0, 0.55),
            opacity=0.6,
        )
        self.wheels = []
        for i, (x, y) in enumerate(v.wheel_positions):
            self.wheels.append(
                scene.add_box(
                    f"/robot/wheel{i}",
                    color=(30, 30, 30),
                    dimensions=(2 * v.wheel_radius_m, v.wheel_width_m, 2 * v.wheel_radius_m),
                    position=(x, y, v.wheel_radius_m),
                )
            )
        scene.add_box(
            "/robot/hitch",
            color=(120, 120, 120),
            dimensions=(0.12, 1.5, 0.12),
            position=(v.hoe_x_m, 0.0, v.hitch_max_m),
        )
        self.hoe = scene.add_box(
            "/robot/hoe",
            color=(200, 40, 40),
            dimensions=(0.06, 0.06, 0.3),
            position=(v.hoe_x_m, v.hoe_y_m, 0.15),
        )
        cam = self.camera
        apex = np.array([cam.x_m, cam.y_m, cam.height_m], dtype=np.float32)
        corners = [np.array([x, y, 0.0], dtype=np.float32) for x, y in cam.footprint()]
        frustum = [(apex, c) for c in corners] + [
            (corners[i], corners[(i + 1) % 4]) for i in range(4)
        ]
        scene.add_line_segments(
            "/robot/camera", np.array(frustum, dtype=np.float32), (250, 200, 0), thickness=0.02
        )
        self.set_field(field)

    def set_field(self, field: Field) -> None:
        """Draw a field: its main area, headlands, surveyed rows and passes."""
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

    def update(self, frame: dict[str, Any]) -> None:
        """Follow a telemetry frame (robot pose and wheel angles) or an event frame (headland
        paths)."""
        if frame.get("type") == "event":
            if frame.get("kind") == "headland_path":
                self._draw_headland_path(frame.get("data") or {})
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

    def stop(self) -> None:
        """Shut the viser server down."""
        self.server.stop()
