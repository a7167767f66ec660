"""FollowRow (paper §3.5) on its own, step by step, with hand-made poses and detections: ξ at
t − Δt, the 2 cm moving check, C cleared on RowsInViewOfCam 0 → 1 and on release, C_reg within
r = 1.5 m, the line m and the signs of εδ and εθ, and the control as FollowPath's."""

from __future__ import annotations

import math

import pytest

from rowpilot.behaviours.follow_path import FollowPathParams
from rowpilot.behaviours.follow_row import (
    FollowRow,
    FollowRowParams,
    ImageGeometry,
    _LoggedPose,
    interpolate_pose,
)
from rowpilot.behaviours.tracking import track
from rowpilot.control.pid import PIController
from rowpilot.geometry import Pose
from rowpilot.geometry.projection import Projection
from rowpilot.robot import RemoteControl, Sensed
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.row_camera import RowImage

from .conftest import LIVE_WHEEL, VEHICLE

CAMERA = CameraParams(x_m=VEHICLE.camera_x_m, y_m=VEHICLE.camera_y_m)
GEOM = ImageGeometry.of(CAMERA, VEHICLE)
HOE_X = VEHICLE.hoe_x_m  # −1.40: the hoe behind the robot middle
DT = 0.1


def _sensed(
    middle: Pose,
    t_s: float,
    images: tuple[RowImage, ...] = (),
    *,
    quality: FixQuality = FixQuality.RTK_FIXED,
    age_s: float = 0.0,
) -> Sensed:
    return Sensed(
        t_s=t_s,
        pose=middle,
        gnss_quality=quality,
        gnss_age_s=age_s,
        wheels=(LIVE_WHEEL,) * 4,
        wheel_silence_s=(0.0,) * 4,
        remote=RemoteControl(autonomous=True),
        row_images=images,
    )


def _middle_for_hoe(hx: float, hy: float, heading: float = 0.0) -> Pose:
    """The robot-middle pose that puts the hoe at (hx, hy)."""
    c, s = math.cos(heading), math.sin(heading)
    return Pose(hx - c * HOE_X, hy - s * HOE_X, heading)


def _image(seq: int, t_s: float, dt_s: float, offset: float, heading: float = 0.0) -> RowImage:
    return RowImage(seq, t_s, dt_s, True, offset, heading, 1.0)


def _row_y0_detection(middle: Pose) -> tuple[float, float]:
    """εδ_img and εθ_img of a straight row along the field's x axis (y = 0) seen from a pose."""
    c, s = math.cos(middle.heading), math.sin(middle.heading)
    # the near border: middle + near·forward + λ·left; y = 0 there
    lam = -(middle.y + GEOM.near_x_m * s) / c
    return CAMERA.y_m - lam, -middle.heading


def _released() -> FollowRow:
    b = FollowRow(VEHICLE, CAMERA, DT, 0.3)
    b.set_state(True, True)
    return b


def test_the_image_geometry_is_the_camera_footprint():
    fp = CAMERA.footprint()
    assert GEOM.near_x_m == pytest.approx(fp[0][0])
    assert GEOM.far_x_m == pytest.approx(fp[1][0])
    assert GEOM.length_m == pytest.approx(2.4, abs=0.05)  # §2.2: 2.4 m along the row


def test_pose_interpolation_is_linear_and_takes_the_heading_the_short_way_round():
    log = [
        _LoggedPose(0.0, 0.0, 0.0, math.pi - 0.1, True),
        _LoggedPose(0.1, 0.03, 0.01, -math.pi + 0.1, True),
        _LoggedPose(0.2, 0.06, 0.02, -math.pi + 0.3, True),
    ]
    p = interpolate_pose(log, 0.05)
    assert (p.x, p.y) == pytest.approx((0.015, 0.005))
    assert abs(abs(p.heading) - math.pi) < 1e-9  # through ±π, not through 0
    q = interpolate_pose(log, 0.175)
    assert q.heading == pytest.approx(-math.pi + 0.25)
    assert interpolate_pose(log, 0.1).x == pytest.approx(0.03)  # on a logged pose
    assert interpolate_pose(log, -0.01) is None and interpolate_pose(log, 0.21) is None
    log[1].good = False
    assert interpolate_pose(log, 0.05) is None  # next to a pose without good GPS


def test_c1_and_c2_come_from_the_pose_at_t_minus_dt_and_the_camera_geometry():
    b = _released()
    # The hoe moves 3 cm per tick along x; each reading is 40 ms old when the tick runs.
    for k in range(4):
        t = 0.04 + k * DT
        b.perceive(_sensed(_middle_for_hoe(0.03 * k, 0.0), t, age_s=0.04), True)
    # An image taken at t = 0.25 (half-way between the readings of 0.2 and 0.3), processed
    # in 0.09 s: ξ_image is the hoe at x = 0.075, not where it is when the result arrives.
    img = _image(0, 0.34, 0.09, offset=0.10, heading=0.05)
    b.perceive(_sensed(_middle_for_hoe(0.12, 0.0), 0.44, (img,), age_s=0.04), True)
    c1, c2 = b.C
    xi_x = 0.075
    assert c2 == pytest.approx((xi_x + GEOM.near_x_m - HOE_X, -0.10))
    along = GEOM.length_m
    assert c1 == pytest.approx((xi_x + GEOM.far_x_m - HOE_X, -0.10 + along * math.tan(0.05)))
    p1, p2 = b.points
    assert p1.front and not p2.front and p1.t_s == pytest.approx(0.25) and p1.image == 0


def test_the_camera_to_hoe_transform_uses_the_vehicle_heading():
    """Turned by 90°, the same detection lands 90° round the hoe: no constant offset from
    mixing up the hoe's and the camera's positions."""
    b = _released()
    heading = math.pi / 2
    for k in range(3):
        b.perceive(_sensed(_middle_for_hoe(5.0, 0.03 * k, heading), k * DT), True)
    b.perceive(_sensed(_middle_for_hoe(5.0, 0.09, heading), 0.3, (_image(0, 0.3, 0.1, 0.2),)), True)
    _, c2 = b.C
    # ξ_image: the hoe at (5, 0.06); the row 0.2 m to the right of the camera's line = +x.
    assert c2 == pytest.approx((5.0 + 0.2, 0.06 + GEOM.near_x_m - HOE_X))


def test_an_image_taken_after_the_latest_reading_waits_for_the_next_one():
    b = _released()
    b.perceive(_sensed(_middle_for_hoe(0.0, 0.0), 0.0), True)
    b.perceive(_sensed(_middle_for_hoe(0.03, 0.0), 0.1, age_s=0.04), True)  # reading of 0.06
    b.perceive(
        _sensed(_middle_for_hoe(0.03, 0.0), 0.12, (_image(0, 0.12, 0.04, 0.0),), age_s=0.06), True
    )
    assert b.C == []  # taken at 0.08: no pose after it yet (no extrapolation)
    b.perceive(_sensed(_middle_for_hoe(0.06, 0.0), 0.2, age_s=0.04), True)  # reading of 0.16
    _, c2 = b.C
    assert c2[0] == pytest.approx(0.03 + 0.03 * 0.2 + GEOM.near_x_m - HOE_X)


def _drive(b: FollowRow, xs: list[float], rows=True, quality=FixQuality.RTK_FIXED, t0=0.0):
    """Ticks at the hoe positions ``xs``, one image per tick taken at the tick before."""
    for k, x in enumerate(xs):
        t = t0 + k * DT
        images = (_image(b.images_seen, t, DT, 0.0),) if k else ()
        b.perceive(_sensed(_middle_for_hoe(x, 0.0), t, images, quality=quality), rows)


def test_images_are_added_only_while_the_hoe_moves_more_than_2_cm():
    b = _released()
    _drive(b, [0.0, 0.0, 0.0, 0.03, 0.045, 0.06, 0.09])
    # ξ_image of the six images: 0, 0, 0, 0.03, 0.045, 0.06: the first is added; the
    # next two did not move; 0.03 moved 3 cm; 0.045 only 1.5 cm; 0.06 3 cm from 0.03.
    assert b.images_seen == 6 and b.images_added == 3
    assert [round(p.x - (GEOM.near_x_m - HOE_X), 6) for p in b.points if not p.front] == [
        0.0,
        0.03,
        0.06,
    ]


def test_no_rows_in_view_no_good_gps_or_no_rows_found_add_nothing():
    b = _released()
    _drive(b, [0.0, 0.03, 0.06], rows=False)
    assert b.C == []
    b = _released()
    _drive(b, [0.0, 0.03, 0.06], quality=FixQuality.RTK_FLOAT)
    assert b.C == []
    b = _released()
    b.perceive(_sensed(_middle_for_hoe(0.0, 0.0), 0.0), True)
    nothing = RowImage(0, 0.1, 0.1, False, math.nan, math.nan, 0.1)
    b.perceive(_sensed(_middle_for_hoe(0.03, 0.0), 0.1, (nothing,)), True)
    assert b.C == [] and b.images_seen == 1


def test_c_is_cleared_when_rows_come_into_view_and_on_a_release_not_on_unsuppress():
    b = _released()
    _drive(b, [0.0, 0.03, 0.06])
    assert len(b.C) == 4
    _drive(b, [0.09], rows=True, t0=0.3)
    b.perceive(_sensed(_middle_for_hoe(0.12, 0.0), 0.4), False)  # RowsInViewOfCam 1 → 0
    assert len(b.C) == 4  # kept while out of view
    b.perceive(_sensed(_middle_for_hoe(0.15, 0.0), 0.5), True)  # 0 → 1
    assert b.C == []
    # An image taken before the 0 → 1 change is not added after it.
    late = _image(9, 0.6, 0.2, 0.0)  # taken at 0.4
    b.perceive(_sensed(_middle_for_hoe(0.18, 0.0), 0.6, (late,)), True)
    assert b.C == []
    _drive(b, [0.21, 0.24, 0.27], t0=0.7)
    assert b.C
    b.set_state(True, False)  # unsuppressed: no release
    assert b.C
    b.set_state(False, False)
    b.set_state(True, True)  # released again
    assert b.C == [] and b.line is None


def _follow_straight_row(b: FollowRow, hoe_y: float, heading: float, metres: float) -> None:
    """Drive along x with the hoe ``hoe_y`` from a row at y = 0, seeing it in every image."""
    steps = round(metres / 0.03)
    for k in range(steps):
        t = k * DT
        middle = _middle_for_hoe(0.03 * k, hoe_y, heading)
        images = ()
        if k:
            prev = _middle_for_hoe(0.03 * (k - 1), hoe_y, heading)
            off, head = _row_y0_detection(prev)
            images = (_image(k, t, DT, off, head),)
        b.perceive(_sensed(middle, t, images), True)


def test_c_reg_is_the_positions_within_r_of_the_hoe_and_the_line_fits_the_row():
    b = _released()
    _follow_straight_row(b, hoe_y=0.05, heading=0.02, metres=6.0)
    hoe = _middle_for_hoe(0.03 * 199, 0.05, 0.02).transform(HOE_X, 0.0)
    expected = [c for c in b.C if math.dist(c, hoe) <= 1.5]
    assert b.C_reg == expected and 6 <= len(expected) < len(b.C)
    assert all(abs(y) < 1e-9 for _, y in b.C)  # every position on the row: geometry exact
    line = b.line
    assert line is not None and line.points == len(expected)
    # The hoe is 5 cm LEFT of the row and heads 0.02 rad left of it: both errors positive.
    assert line.lateral_error_m == pytest.approx(0.05 * math.cos(0.0), abs=1e-9)
    assert line.heading_error_rad == pytest.approx(0.02, abs=1e-9)
    assert line.heading_rad == pytest.approx(0.0, abs=1e-9)
    assert (line.x, line.y) == pytest.approx((hoe[0], 0.0), abs=1e-9)
    assert line.rms_m == pytest.approx(0.0, abs=1e-9)


def test_a_line_across_the_field_frame_axes_fits_as_well():
    """Rows running north (a vertical line in x, y) fit in the heading-aligned frame."""
    b = _released()
    for k in range(120):
        t = k * DT
        middle = _middle_for_hoe(0.02, 0.03 * k, math.pi / 2)
        images = ()
        if k:
            # the row at x = 0; heading north, west is left: the row is 2 cm to the left
            images = (_image(k, t, DT, -0.02, 0.0),)
        b.perceive(_sensed(middle, t, images), True)
    line = b.line
    assert line is not None
    assert all(abs(x) < 1e-9 for x, _ in b.C)
    assert line.lateral_error_m == pytest.approx(-0.02, abs=1e-9)  # hoe right of the row
    assert line.heading_rad == pytest.approx(math.pi / 2, abs=1e-9)


def test_too_few_or_too_short_c_reg_gives_no_line_and_no_output():
    b = FollowRow(VEHICLE, CAMERA, DT, 0.3, FollowRowParams(min_points=6, min_span_m=1.0))
    b.set_state(True, False)
    # The first positions lie ≥ 2.66 m ahead of the hoe: nothing within r yet.
    _follow_straight_row(b, 0.0, 0.0, 0.3)
    assert b.C and b.C_reg == [] and b.line is None and not b.row_fitted
    assert b.step(_sensed(_middle_for_hoe(0.3, 0.0), 1.0)) is None
    tight = FollowRow(VEHICLE, CAMERA, DT, 0.3, FollowRowParams(min_span_m=5.0))
    tight.set_state(True, False)
    _follow_straight_row(tight, 0.0, 0.0, 6.0)
    assert len(tight.C_reg) >= 6 and tight.line is None  # spread < 5 m


def test_the_errors_are_controlled_exactly_as_follow_path_controls_them():
    b = _released()
    _follow_straight_row(b, hoe_y=-0.04, heading=-0.01, metres=6.0)
    line = b.line
    assert line is not None and line.lateral_error_m < 0 and line.heading_error_rad < 0
    middle = _middle_for_hoe(0.03 * 199, -0.04, -0.01)
    assert b.step(_sensed(middle, 20.0)) is None  # suppressed: no output
    b.set_state(True, False)
    motion = b.step(_sensed(middle, 20.0))
    p = FollowPathParams()
    lat = PIController(p.kc, p.ki, p.max_crab_rad, p.integrate_lateral_within_m)
    head = PIController(p.kc, p.ki, p.max_turn_rad, p.integrate_heading_within_rad)
    proj = Projection(line.lateral_error_m, line.heading_error_rad, 0, 0.0, False, 0.0)
    ref = track(proj, FixQuality.RTK_FIXED, lat, head, DT, 0.3)
    assert motion == ref
    # Right of the row and heading right of it: it steers left (the paper's negative gains).
    assert motion.command.front_angle_rad > 0
    assert motion.lateral_error_m == pytest.approx(-0.04, abs=1e-9)
    # Without RTK fixed the errors are reported but not controlled.
    float_motion = b.step(_sensed(middle, 20.1, quality=FixQuality.RTK_FLOAT))
    assert float_motion.lateral_error_m == pytest.approx(-0.04, abs=1e-9)


def test_new_positions_are_handed_over_once_for_mapping():
    b = _released()
    _drive(b, [0.0, 0.03, 0.06])
    first = b.take_new_points()
    assert len(first) == 4 and b.take_new_points() == []
    assert [(p.x, p.y) for p in first] == b.C


# --- in the robot's frame (issue 16 §3) -----------------------------------------------------------


def _robot_frame() -> FollowRow:
    b = FollowRow(VEHICLE, CAMERA, DT, 0.3, frame="robot")
    b.set_state(True, True)
    return b


def _follow_by_odometry(
    b: FollowRow, metres: float, *, crab: float = 0.0, gnss_scatter: float = 0.0, rows=None
) -> None:
    """Along x with the hoe 5 cm left of a row at y = 0, heading 0.02 rad left of it; the
    odometry crabbing ``crab`` per metre (it puts the robot further left the further it goes),
    the GNSS pose scattered ±``gnss_scatter`` from one tick to the next."""
    steps = round(metres / 0.03)
    for k in range(steps):
        t = k * DT
        middle = _middle_for_hoe(0.03 * k, 0.05, 0.02)
        odo = Pose(middle.x, middle.y + crab * 0.03 * k, middle.heading)
        gnss = Pose(middle.x, middle.y + gnss_scatter * (-1) ** k, middle.heading)
        images = ()
        if k:
            off, head = _row_y0_detection(_middle_for_hoe(0.03 * (k - 1), 0.05, 0.02))
            images = (_image(k, t, DT, off, head),)
        sensed = _sensed(gnss, t, images)
        sensed.odometry = odo
        b.perceive(sensed, True if rows is None else rows(k))


def test_in_the_robots_frame_the_gnss_pose_does_not_reach_the_line():
    b = _robot_frame()
    _follow_by_odometry(b, 6.0, gnss_scatter=0.05)
    line = b.line
    assert line is not None and b.seen_twice > 50
    # Exactly the errors of the GNSS-placed FollowRow on exact GNSS, with 5 cm of scatter.
    assert line.lateral_error_m == pytest.approx(0.05, abs=1e-9)
    assert line.heading_error_rad == pytest.approx(0.02, abs=1e-9)
    assert b.crab_rad == pytest.approx(0.0, abs=1e-9)


def test_in_the_robots_frame_the_odometrys_crab_is_found_by_the_rows_seen_twice():
    crab = math.radians(0.3)
    early = _robot_frame()
    _follow_by_odometry(early, 1.2, crab=crab)  # too soon for a far border to come back
    assert early.seen_twice == 0 and early.crab_rad == 0.0
    b = _robot_frame()
    _follow_by_odometry(b, 12.0, crab=crab)
    assert b.crab_rad == pytest.approx(crab, rel=0.1)
    line = b.line
    assert line is not None
    # Uncorrected, the positions mapped ~3.4 m ahead come to the hoe crab · 3.4 m = 1.8 cm off;
    # with the crab taken out the hoe's error is the true 5 cm within 2 mm.
    assert line.lateral_error_m == pytest.approx(0.05, abs=0.002)


def test_in_the_robots_frame_a_flicker_of_rows_in_view_keeps_c():
    b = _robot_frame()
    # Out of view for 5 ticks (15 cm) at 3 m: the GNSS's scatter at the edge, not a new pass.
    _follow_by_odometry(b, 4.0, rows=lambda k: not 100 <= k < 105)
    assert b.line is not None and len(b.C) > 200
    b = _robot_frame()
    # Out of view for 40 ticks (1.2 m): rows again are another stretch, C starts again.
    _follow_by_odometry(b, 4.0, rows=lambda k: not 60 <= k < 100)
    assert len(b.C) < 2 * (133 - 100)


def test_in_the_robots_frame_the_rows_are_followed_on_a_float_fix():
    """The paper zeroes FollowRow's errors without RTK fixed (they carry the GNSS's error); in
    the robot's frame they carry none, so it steers on: on the same drive the GNSS-placed one
    adds nothing on a float fix."""

    def drive(b: FollowRow) -> Sensed:
        for k in range(200):
            t = k * DT
            middle = _middle_for_hoe(0.03 * k, 0.05, 0.02)
            images = ()
            if k:
                off, head = _row_y0_detection(_middle_for_hoe(0.03 * (k - 1), 0.05, 0.02))
                images = (_image(k, t, DT, off, head),)
            sensed = _sensed(middle, t, images, quality=FixQuality.RTK_FLOAT)
            sensed.odometry = middle
            b.perceive(sensed, True)
        return sensed

    robot = _robot_frame()
    sensed = drive(robot)
    robot.set_state(True, False)  # FollowRow transmitted
    motion = robot.step(sensed)
    assert motion is not None and robot.line is not None
    assert motion.lateral_error_m == pytest.approx(0.05, abs=1e-6)
    assert motion.heading_error_rad == pytest.approx(0.02, abs=1e-6)
    field = _released()
    drive(field)
    assert field.C == [] and field.line is None
