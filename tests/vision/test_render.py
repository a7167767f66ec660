"""The rendered camera: images of the right size, deterministic, with the ground fixed to the
field; the truth of a pose as the detector defines it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely

from rowpilot.geometry import Pose
from rowpilot.sensors.camera import rows_area
from rowpilot.vision.crop import CropField, CropParams
from rowpilot.vision.render import (
    CameraRenderer,
    RenderParams,
    pose_for_view,
    poses_along_first_pass,
    row_truth,
)

from .conftest import CAMERA, example_field

#: No light effects at all: the orthophoto as the camera sees it.
FLAT_LIGHT = RenderParams(
    noise_sigma=0.0,
    exposure=(1.0, 1.0),
    gradient=0.0,
    vignetting=0.0,
    robot_height_m=0.0,
    cloud_cover=0.0,
)


def _mid_pose(crop: CropField, offset=0.0, heading=0.0, row=None, s=15.0) -> Pose:
    return pose_for_view(
        crop, CAMERA, crop.surveyed_row if row is None else row, s, offset, heading
    )


def test_an_image_is_bgr_of_the_camera_size_and_deterministic(renderer, crop):
    pose = _mid_pose(crop)
    img = renderer.render(pose, 1.0)
    assert img.shape == (494, 659, 3) and img.dtype == np.uint8
    assert np.array_equal(img, renderer.render(pose, 1.0))
    again = CameraRenderer(CAMERA, crop, seed=0).render(pose, 1.0)
    assert np.array_equal(img, again)
    # another moment: other noise, light and cloud positions
    assert not np.array_equal(img, renderer.render(pose, 2.0))
    _, info = renderer.render_with_info(pose, 1.0)
    # about 2.4 m × 1.3–3.8 m of ground: some 65 beet plants at 0.5 × 0.18 m, and weeds
    assert 45 <= info.crop_plants <= 90 and info.weeds >= 1


def test_the_ground_is_fixed_to_the_field(crop):
    """Drive 0.4 m forward: a ground point keeps its colour where the camera now sees it."""
    ren = CameraRenderer(CAMERA, crop, seed=3, params=FLAT_LIGHT)
    p1 = _mid_pose(crop, heading=0.05)
    p2 = Pose(p1.x + 0.4 * math.cos(p1.heading), p1.y + 0.4 * math.sin(p1.heading), p1.heading)
    im1, im2 = ren.render(p1).astype(float), ren.render(p2).astype(float)
    rng = np.random.default_rng(0)
    same, shuffled = [], []
    for _ in range(300):
        xv, yv = rng.uniform(1.8, 3.2), rng.uniform(-0.5, 0.5)  # seen from both poses
        u1, v1 = CAMERA.ground_to_pixel(xv, yv)
        u2, v2 = CAMERA.ground_to_pixel(xv - 0.4, yv)
        a = im1[round(v1), round(u1)]
        same.append(np.abs(a - im2[round(v2), round(u2)]).mean())
        shuffled.append(np.abs(a - im2[round(v1), round(u1)]).mean())
    assert np.median(same) < 6.0, "the soil should move with the ground"
    assert np.median(shuffled) > 2.0 * np.median(same)


def test_light_varies_and_shadows_darken(crop):
    sun_behind = RenderParams(sun_elevation_deg=30.0, cloud_cover=0.0)
    pose = _mid_pose(crop)
    ren = CameraRenderer(
        CAMERA, crop, seed=1, params=replace(sun_behind, sun_azimuth_rad=pose.heading + math.pi)
    )
    img, info = ren.render_with_info(pose)
    # the robot's 1 m high body casts 1.7 m of shadow forward: the near part of the image
    assert 0.2 < info.shadow_fraction < 0.9
    near = img[-60:, :, :].mean()
    far = img[:60, :, :].mean()
    assert near < 0.75 * far
    ren_front = CameraRenderer(
        CAMERA, crop, seed=1, params=replace(sun_behind, sun_azimuth_rad=pose.heading)
    )
    img2, info2 = ren_front.render_with_info(pose)
    assert info2.shadow_fraction == 0.0
    assert img2[-60:, :, :].mean() > 1.2 * near
    clouds = CameraRenderer(CAMERA, crop, seed=1, params=replace(FLAT_LIGHT, cloud_cover=0.5))
    fractions = [clouds.render_with_info(pose, t)[1].shadow_fraction for t in range(0, 40, 2)]
    assert 0.1 < np.mean(fractions) < 0.9, "clouds drift over half of the ground"


def test_truth_is_the_view_asked_for_on_straight_rows():
    fld = example_field()
    crop = CropField.for_field(fld, CropParams(wander_amplitude_m=0.0), seed=2)
    for offset, heading, reverse in [(0.0, 0.0, False), (0.12, -0.1, True), (-0.2, 0.15, False)]:
        pose = pose_for_view(crop, CAMERA, 10, 20.0, offset, heading, reverse=reverse)
        true_offset, true_heading = row_truth(crop, CAMERA, pose)
        assert true_offset == pytest.approx(offset, abs=1e-9)
        assert true_heading == pytest.approx(heading, abs=1e-9)


def test_truth_signs_from_the_robot(crop):
    """Robot left of the row → row to the right → positive; robot yawed clockwise → the row runs
    counter-clockwise in the image → positive heading."""
    row = crop.rows[crop.surveyed_row]
    q = row.points(np.array([15.0]))[0]
    h = row.heading_rad
    lx, ly = -math.sin(h), math.cos(h)
    left = Pose(q[0] + 0.1 * lx, q[1] + 0.1 * ly, h)
    offset, heading = row_truth(crop, CAMERA, left)
    assert offset == pytest.approx(0.1, abs=0.01) and abs(heading) < 0.01
    yawed = Pose(q[0], q[1], h - 0.1)  # clockwise
    offset, heading = row_truth(crop, CAMERA, yawed)
    x_near, _ = CAMERA.image_borders()
    assert heading == pytest.approx(0.1, abs=0.01)
    # the camera, ahead of the robot middle, swings right of the row: the row appears left
    assert offset == pytest.approx(-x_near * math.tan(0.1), abs=0.01)


def test_truth_with_wander_stays_near_the_nominal_view(crop):
    for s in (5.0, 15.0, 30.0):
        pose = _mid_pose(crop, 0.05, 0.05, s=s)
        offset, heading = row_truth(crop, CAMERA, pose)
        assert offset == pytest.approx(0.05, abs=0.035)
        assert heading == pytest.approx(0.05, abs=0.02)


def test_no_truth_outside_the_rows(crop):
    first = crop.rows[0]
    h = first.heading_rad
    # far beyond the field's end along the rows
    pose = Pose(first.end[0] + 20 * math.cos(h), first.end[1] + 20 * math.sin(h), h)
    offset, heading = row_truth(crop, CAMERA, pose)
    assert math.isnan(offset) and math.isnan(heading)


def test_poses_along_the_first_pass_see_three_rows_of_the_main_field():
    fld = example_field()
    shots = poses_along_first_pass(fld, CAMERA, 12, seed=4)
    assert len(shots) == 12
    times = [t for t, _ in shots]
    assert times == sorted(times) and times[0] >= 0.0
    for _, pose in shots:
        area = shapely.Polygon(pose.transform_all(rows_area(CAMERA, 0.5)))
        assert area.within(fld.main)
        # The first pass's middle row is 0.75 m from the edge: the rest of the image sees
        # beyond it.
        footprint = shapely.Polygon(pose.transform_all(CAMERA.footprint()))
        assert not footprint.within(fld.main)
        assert footprint.difference(fld.main).area > 0.5
    assert shots != poses_along_first_pass(fld, CAMERA, 12, seed=5)
    assert poses_along_first_pass(fld, CAMERA, 0) == []
