"""FollowRow (paper §3.5): the hoe follows the crop row the camera sees ahead of the robot,
found by combining RTK-GPS with the row detection.

Perception, for every new image (a row detection with its capture time and Δt_image_proc):

* ξ_image = ξ(t − Δt_image_proc), linearly interpolated in the log of the hoe's poses ξ (the
  heading on the circle); the log is kept with each GNSS reading's time of validity;
* only while RowsInViewOfCam and the GPS is good (RTK fixed), and only if the hoe has moved more
  than 2 cm since the last image added (the robot is moving): c2, where the row crosses the
  image border nearest the robot, at εδ_img to the right of the camera's centre line, and c1,
  where it crosses the far border, l_image further along x_v and turned by εθ_img — both in the
  vehicle frame of the pose ξ_image belongs to, then in field coordinates — are appended to C;
* C is cleared when RowsInViewOfCam goes 0 → 1 and on a release;
* C_reg is the part of C within r = 1.5 m of the current ξ; a line m is fitted through it by
  least squares, in a frame aligned with the current heading (no trouble with vertical lines);
  εδ and εθ are the hoe's errors to m (signs as the path projection's: positive when the hoe is
  left of the row, heading left of it).

With fewer than ``min_points`` positions in C_reg, or spread over less than ``min_span_m`` along
the heading, there is no line m and FollowRow gives no output (``row_fitted`` is False; in the
``follow-rows`` mission the supervisor then lets FollowPath drive on GPS).

Action: the errors are controlled exactly as FollowPath controls its errors (§3.3: the same two
PI controllers, Kc = −2, Ki = 0.5, through ``tracking.track``; zero errors without RTK fixed).

The navigator calls :meth:`FollowRow.perceive` right after the Check behaviours, before the
supervisor decides (RowFitted is one of its perceptions), and :meth:`FollowRow.step` with the
other behaviours.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from rowpilot.behaviours.base import Mover
from rowpilot.behaviours.follow_path import FollowPathParams
from rowpilot.behaviours.row_placing import OdometryPlacing
from rowpilot.behaviours.tracking import track
from rowpilot.control.pid import PIController
from rowpilot.geometry import Pose
from rowpilot.geometry.angles import normalize_angle
from rowpilot.geometry.projection import Projection
from rowpilot.robot import Motion, Sensed
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.row_camera import RowImage
from rowpilot.vehicle.params import VehicleParams

#: Where FollowRow places its row positions and its hoe (``FollowRowParams.frame``).
RowFrame = Literal["field", "robot"]


@dataclass(frozen=True, slots=True)
class FollowRowParams:
    """FollowRow settings (§3.5).

    Attributes:
        radius_m: r, the radius around the hoe of the positions used for the line m (1.5 m).
        min_move_m: an image is added only if the hoe moved more than this since the last image
            added (2 cm: "so the robot is moving").
        min_points: the fewest positions in C_reg for a line m (assumption).
        min_span_m: the least spread of C_reg along the heading for a line m (assumption: a
            line through a short cluster would turn with every centimetre of scatter).
        pose_log_s: how much of the hoe's pose history is kept for ξ(t − Δt).
        frame: where C and the hoe are placed: ``field`` by the GNSS (the paper's), ``robot``
            by the wheels' odometry (``Sensed.odometry``), so the GNSS's scatter does not reach
            the hoe; None: as the mission says (``supervisor.MissionSpec.row_frame``).
        control: the controller settings, FollowPath's (§3.5: "used in the same way for
            control as in the method described in Section 3.3").
    """

    radius_m: float = 1.5
    min_move_m: float = 0.02
    min_points: int = 6
    min_span_m: float = 1.0
    pose_log_s: float = 10.0
    frame: RowFrame | None = None
    control: FollowPathParams = field(default_factory=FollowPathParams)


@dataclass(frozen=True, slots=True)
class RowPoint:
    """A row position added to C.

    Attributes:
        t_s: when its image was taken.
        x, y: field frame (m).
        front: True for c1 (the far image border), False for c2 (the near border).
        image: the image's number.
    """

    t_s: float
    x: float
    y: float
    front: bool
    image: int


@dataclass(frozen=True, slots=True)
class RowLine:
    """The line m through C_reg and the hoe's errors to it.

    Attributes:
        x, y: the foot of the hoe on m (field frame).
        heading_rad: m's direction (the one within ±90° of the hoe's heading).
        points: positions in C_reg.
        span_m: their spread along the hoe's heading.
        rms_m: RMS of their distances to m.
        lateral_error_m: εδ, positive when the hoe is left of m.
        heading_error_rad: εθ, the hoe's heading minus m's, positive when it points left of m.
    """

    x: float
    y: float
    heading_rad: float
    points: int
    span_m: float
    rms_m: float
    lateral_error_m: float
    heading_error_rad: float


@dataclass(frozen=True, slots=True)
class ImageGeometry:
    """Where the image lies on the robot (vehicle frame).

    Attributes:
        near_x_m, far_x_m: x of the image borders nearest to and farthest from the robot;
            l_image = far − near.
        camera_y_m: y of the camera's centre line.
        hoe_x_m, hoe_y_m: the hoe, whose pose ξ is.
    """

    near_x_m: float
    far_x_m: float
    camera_y_m: float
    hoe_x_m: float
    hoe_y_m: float

    @classmethod
    def of(cls, camera: CameraParams, vehicle: VehicleParams) -> ImageGeometry:
        """From the camera model and the vehicle."""
        near, far = camera.image_borders()
        return cls(near, far, camera.y_m, vehicle.hoe_x_m, vehicle.hoe_y_m)

    @property
    def length_m(self) -> float:
        """l_image, the image's length along x_v."""
        return self.far_x_m - self.near_x_m

    def row_points(
        self, xi: Pose, offset_m: float, heading_rad: float
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """c1 and c2 in field coordinates from ξ_image and one detection.

        The vehicle frame is the one the hoe pose ξ belongs to (the hoe sits at
        (hoe_x, hoe_y) in it, with the vehicle's heading). c2 lies on the near border εδ_img to
        the right of the camera's centre line; c1 on the far border, l_image further along x_v
        and l_image·tan εθ_img further left.
        """
        y2 = self.camera_y_m - offset_m
        y1 = y2 + self.length_m * math.tan(heading_rad)
        c, s = math.cos(xi.heading), math.sin(xi.heading)

        def to_field(xv: float, yv: float) -> tuple[float, float]:
            dx, dy = xv - self.hoe_x_m, yv - self.hoe_y_m
            return (xi.x + c * dx - s * dy, xi.y + s * dx + c * dy)

        return to_field(self.far_x_m, y1), to_field(self.near_x_m, y2)


@dataclass(slots=True)
class _LoggedPose:
    t_s: float
    x: float
    y: float
    heading: float
    good: bool


def interpolate_pose(log: deque[_LoggedPose] | list[_LoggedPose], t_s: float) -> Pose | None:
    """ξ(t) by linear interpolation between the logged poses around ``t_s`` (the heading along
    the shorter way round the circle); None outside the log or next to a pose logged without
    good GPS."""
    if not log or t_s < log[0].t_s - 1e-9 or t_s > log[-1].t_s + 1e-9:
        return None
    hi = len(log) - 1
    while hi > 0 and log[hi - 1].t_s >= t_s:
        hi -= 1
    b = log[hi]
    if hi == 0 or b.t_s - t_s <= 1e-9:
        return Pose(b.x, b.y, b.heading) if b.good else None
    a = log[hi - 1]
    if not (a.good and b.good):
        return None
    f = (t_s - a.t_s) / (b.t_s - a.t_s)
    return Pose(
        a.x + f * (b.x - a.x),
        a.y + f * (b.y - a.y),
        normalize_angle(a.heading + f * normalize_angle(b.heading - a.heading)),
    )


class FollowRow(Mover):
    """Row following from vision and RTK-GPS (§3.5)."""

    name = "FollowRow"

    def __init__(
        self,
        vehicle: VehicleParams | None = None,
        camera: CameraParams | None = None,
        dt_s: float = 0.1,
        speed_mps: float = 0.3,
        params: FollowRowParams | None = None,
        frame: RowFrame = "field",
    ) -> None:
        super().__init__()
        v = vehicle or VehicleParams()
        self.params = p = params or FollowRowParams()
        #: Where C and the hoe are placed (``FollowRowParams.frame``, else the mission's).
        self.frame: RowFrame = p.frame or frame
        self.geometry = ImageGeometry.of(
            camera or CameraParams(x_m=v.camera_x_m, y_m=v.camera_y_m), v
        )
        self.speed_mps = speed_mps
        self._dt = dt_s
        self._hoe = (v.hoe_x_m, v.hoe_y_m)
        c = p.control
        self._lat = PIController(c.kc, c.ki, c.max_crab_rad, c.integrate_lateral_within_m)
        self._head = PIController(c.kc, c.ki, c.max_turn_rad, c.integrate_heading_within_rad)
        self._log: deque[_LoggedPose] = deque()
        self._pending: deque[RowImage] = deque()
        self._xy = np.empty((256, 2))
        self._n = 0
        self._points: list[RowPoint] = []
        self._new_points: list[RowPoint] = []
        self._last_added: Pose | None = None
        self._rows_prev = False
        self._accept_from_s = -math.inf
        self._reg = np.zeros(0, dtype=bool)
        #: The line m of the latest perception, or None (no output then).
        self.line: RowLine | None = None
        #: Images received, and added to C.
        self.images_seen = 0
        self.images_added = 0
        #: In the robot's frame: where the rows and the hoe are placed (``row_placing.py``).
        self.placing = OdometryPlacing()

    # --- lifecycle ---------------------------------------------------------------------------

    def clear(self) -> None:
        """Empty C (and the line m)."""
        self._n = 0
        self._points.clear()
        self._last_added = None
        self._reg = np.zeros(0, dtype=bool)
        self.line = None

    def on_release(self) -> None:
        self.clear()  # §3.5: C is cleared on a release of FollowRow
        self._log.clear()
        self._pending.clear()
        self._rows_prev = False
        self._restart()

    def on_unrelease(self) -> None:
        self.line = None

    def on_unsuppress(self) -> None:
        self._restart()

    def _restart(self) -> None:
        self._lat.reset()
        self._head.reset()

    # --- what it holds -------------------------------------------------------------------------

    @property
    def C(self) -> list[tuple[float, float]]:
        """The array C of row positions, oldest first (field frame)."""
        return [(float(x), float(y)) for x, y in self._xy[: self._n]]

    @property
    def C_reg(self) -> list[tuple[float, float]]:
        """The positions of C within r of the hoe at the latest perception."""
        n = min(len(self._reg), self._n)
        return [(float(x), float(y)) for x, y in self._xy[:n][self._reg[:n]]]

    @property
    def points(self) -> list[RowPoint]:
        """C with each position's time, border and image."""
        return list(self._points)

    @property
    def row_fitted(self) -> bool:
        """RowFitted: there is a line m."""
        return self.line is not None

    def take_new_points(self) -> list[RowPoint]:
        """The positions added to C since the last call (the mapped rows)."""
        out, self._new_points = self._new_points, []
        return out

    # --- perception ------------------------------------------------------------------------------

    @property
    def crab_rad(self) -> float:
        """In the robot's frame: the odometry's crab left over (rad per metre driven, positive
        left) that the rows seen twice measure and the placing takes out."""
        return self.placing.crab_rad

    @property
    def seen_twice(self) -> int:
        """In the robot's frame: the row positions seen at the far border and again at the
        near one."""
        return self.placing.seen_twice

    def _placing(self, sensed: Sensed) -> Pose | None:
        """The robot's pose C and the hoe are placed by: the GNSS's, or the odometry's (moved
        aside by the crab left over)."""
        if self.frame != "robot":
            return sensed.pose
        return self.placing.placed if sensed.odometry is not None else None

    def _to_field(self, sensed: Sensed) -> Callable[[float, float], tuple[float, float]]:
        """Points of the placing frame in the field frame (the odometry's tied to the field by
        the GNSS pose now: for the map and the console, never for steering)."""
        odo, gnss = self._placing(sensed), sensed.pose
        if self.frame != "robot" or odo is None or gnss is None:
            return lambda x, y: (x, y)
        dh = gnss.heading - odo.heading
        c, s = math.cos(dh), math.sin(dh)

        def to_field(x: float, y: float) -> tuple[float, float]:
            dx, dy = x - odo.x, y - odo.y
            return (gnss.x + c * dx - s * dy, gnss.y + s * dx + c * dy)

        return to_field

    def _log_pose(self, sensed: Sensed) -> None:
        if self.frame == "robot":
            self._log_odometry(sensed)
            return
        if sensed.pose is None or not math.isfinite(sensed.gnss_age_s):
            return
        t = sensed.t_s - sensed.gnss_age_s  # the reading's time of validity
        if self._log and t <= self._log[-1].t_s + 1e-9:
            return
        hoe = sensed.pose.offset(*self._hoe)
        good = sensed.gnss_quality is FixQuality.RTK_FIXED
        self._log.append(_LoggedPose(t, hoe.x, hoe.y, hoe.heading, good))
        while len(self._log) > 2 and self._log[1].t_s < t - self.params.pose_log_s:
            self._log.popleft()

    def _log_odometry(self, sensed: Sensed) -> None:
        """The hoe's odometry pose, at the tick (the wheels are read with it); a new odometry
        frame empties C and the log."""
        odo = sensed.odometry
        if odo is not None and self._log and sensed.t_s <= self._log[-1].t_s + 1e-9:
            return
        if self.placing.move(odo):
            self.clear()
            self._log.clear()
        placed = self.placing.placed
        if placed is None:
            return
        hoe = placed.offset(*self._hoe)
        self._log.append(_LoggedPose(sensed.t_s, hoe.x, hoe.y, hoe.heading, True))
        while len(self._log) > 2 and self._log[1].t_s < sensed.t_s - self.params.pose_log_s:
            self._log.popleft()

    def _add(
        self, image: RowImage, xi: Pose, to_field: Callable[[float, float], tuple[float, float]]
    ) -> None:
        c1, c2 = self.geometry.row_points(xi, image.offset_m, image.heading_rad)
        placed = self.placing.placed
        if self.frame == "robot" and placed is not None:
            self.placing.seen_at(c1, c2, xi, placed.offset(*self._hoe), image.heading_rad)
        if self._n + 2 > len(self._xy):
            grown = np.empty((2 * len(self._xy), 2))
            grown[: self._n] = self._xy[: self._n]
            self._xy = grown
        t = image.capture_t_s
        for (x, y), front in ((c1, True), (c2, False)):
            self._xy[self._n] = (x, y)
            self._n += 1
            point = RowPoint(t, *to_field(x, y), front, image.seq)
            self._points.append(point)
            self._new_points.append(point)
        self._last_added = xi
        self.images_added += 1

    def _process(
        self,
        image: RowImage,
        rows_in_view: bool,
        gps_good: bool,
        to_field: Callable[[float, float], tuple[float, float]],
    ) -> None:
        if not (rows_in_view and gps_good and image.rows_found):
            return
        if image.capture_t_s < self._accept_from_s:
            return  # taken before RowsInViewOfCam went 0 → 1
        if not (math.isfinite(image.offset_m) and math.isfinite(image.heading_rad)):
            return
        xi = interpolate_pose(self._log, image.capture_t_s)
        if xi is None:
            return
        last = self._last_added
        if last is not None and math.hypot(xi.x - last.x, xi.y - last.y) <= self.params.min_move_m:
            return  # not moving
        self._add(image, xi, to_field)

    def _fit(self, xi: Pose) -> RowLine | None:
        p = self.params
        pts = self._xy[: self._n]
        d = pts - (xi.x, xi.y)
        self._reg = np.einsum("ij,ij->i", d, d) <= p.radius_m**2
        reg = d[self._reg]
        if len(reg) < p.min_points:
            return None
        c, s = math.cos(xi.heading), math.sin(xi.heading)
        a = reg[:, 0] * c + reg[:, 1] * s  # along the hoe's heading
        b = -reg[:, 0] * s + reg[:, 1] * c  # to its left
        span = float(a.max() - a.min())
        if span < p.min_span_m:
            return None
        am, bm = float(a.mean()), float(b.mean())
        da = a - am
        slope = float(np.dot(da, b - bm) / np.dot(da, da))
        b0 = bm - slope * am  # m: b = b0 + slope·a; the hoe is at the origin
        norm = math.hypot(1.0, slope)
        lateral = -b0 / norm
        resid = (b - (b0 + slope * a)) / norm
        fa, fb = -b0 * slope / norm**2, b0 / norm**2  # the hoe's foot on m
        return RowLine(
            x=xi.x + c * fa - s * fb,
            y=xi.y + s * fa + c * fb,
            heading_rad=normalize_angle(xi.heading + math.atan(slope)),
            points=len(reg),
            span_m=span,
            rms_m=float(np.sqrt(np.mean(resid**2))),
            lateral_error_m=lateral,
            heading_error_rad=-math.atan(slope),
        )

    def _flicker(self) -> bool:
        """In the robot's frame: RowsInViewOfCam went 0 → 1 again within a metre of travel,
        the GNSS's scatter near the field's edge, not another stretch of rows: C, placed by the
        wheels, still fits, and stays."""
        return self.frame == "robot" and self.placing.flicker()

    def perceive(self, sensed: Sensed, rows_in_view: bool) -> bool:
        """Take in this tick's images, update C, C_reg and the line m; return RowFitted."""
        self._log_pose(sensed)
        if rows_in_view and not self._rows_prev and not self._flicker():
            self.clear()  # §3.5: C is cleared when RowsInViewOfCam changes from 0 to 1
            self._accept_from_s = sensed.t_s
        if self._rows_prev and not rows_in_view:
            self.placing.left_view()
        self._rows_prev = rows_in_view
        self._pending.extend(sensed.row_images)
        self.images_seen += len(sensed.row_images)
        placing = self._placing(sensed)
        if self.frame == "robot":
            good = placing is not None  # the rows are seen from the robot: no GNSS needed
        else:
            good = sensed.gnss_quality is FixQuality.RTK_FIXED and sensed.pose is not None
        to_field = self._to_field(sensed)
        latest = self._log[-1].t_s if self._log else -math.inf
        while self._pending and self._pending[0].capture_t_s <= latest + 1e-9:
            self._process(self._pending.popleft(), rows_in_view, good, to_field)
        # An image taken after the latest GNSS reading waits for the next one (ξ is
        # interpolated, never extrapolated); one that cannot be placed within a second goes.
        while self._pending and self._pending[0].capture_t_s < sensed.t_s - 1.0:
            self._pending.popleft()
        line = self._fit(placing.offset(*self._hoe)) if placing is not None else None
        if line is not None and self.frame == "robot" and sensed.pose is not None:
            assert placing is not None
            x, y = to_field(line.x, line.y)
            turn = sensed.pose.heading - placing.heading
            line = replace(line, x=x, y=y, heading_rad=normalize_angle(line.heading_rad + turn))
        self.line = line
        return self.line is not None

    # --- action ----------------------------------------------------------------------------------

    def step(self, sensed: Sensed) -> Motion | None:
        """The setpoints from the hoe's errors to m; none without m or while suppressed."""
        line = self.line
        if self.suppressed or line is None or self._placing(sensed) is None:
            return None
        proj = Projection(
            line.lateral_error_m, line.heading_error_rad, 0, 0.0, False, line.heading_rad
        )
        # §3.3 zeroes the errors without RTK fixed: they would carry the GNSS's error. In the
        # robot's frame they carry none (whether the robot may drive on a float fix at all is
        # the GNSS policy's to say), so the rows are followed whatever the fix.
        quality = FixQuality.RTK_FIXED if self.frame == "robot" else sensed.gnss_quality
        return track(proj, quality, self._lat, self._head, self._dt, self.speed_mps)
