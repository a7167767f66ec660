"""Row detection on rendered images: accuracy across offsets and angles, the sign conventions,
weeds, gaps and shadows, no rows where there are none, and the acceptance figures of issue 6."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
import pytest

from rowpilot.geometry import Pose
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropField, CropParams
from rowpilot.vision.detect import DetectorParams, RowDetection, RowDetector, detect_rows
from rowpilot.vision.evaluate import accuracy, evaluate, random_views
from rowpilot.vision.render import CameraRenderer, RenderParams, pose_for_view

from .conftest import CAMERA, detector, example_crop, example_field, example_renderer


def _check(det: RowDetection, truth: tuple[float, float], offset_tol=0.02, heading_tol=0.01):
    assert det.rows_found, f"no rows found (confidence {det.confidence:.2f})"
    assert det.offset_m == pytest.approx(truth[0], abs=offset_tol), "offset"
    assert det.heading_rad == pytest.approx(truth[1], abs=heading_tol), "heading"
    assert 0.0 <= det.confidence <= 1.0 and det.ms > 0.0


@pytest.mark.parametrize("offset", [-0.2, -0.1, 0.0, 0.1, 0.2])
@pytest.mark.parametrize("heading", [-0.15, -0.05, 0.0, 0.05, 0.15])
def test_offsets_and_angles(offset, heading):
    crop, ren = example_crop(), example_renderer()
    k = 5 + int(10 * (offset + 0.2)) % 12
    pose = pose_for_view(crop, CAMERA, k, 12.0 + 40 * heading, offset, heading, reverse=k % 2 == 0)
    truth = ren.render_truth(pose)
    _check(detector()(ren.render(pose, t_s=offset + heading)), truth, 0.015, 0.01)


def test_robot_left_of_the_row_sees_it_to_the_right():
    crop, ren = example_crop(), example_renderer()
    row = crop.rows[crop.surveyed_row]
    q = row.points(np.array([20.0]))[0]
    h = row.heading_rad
    for shift in (0.05, 0.15):
        pose = Pose(q[0] - shift * math.sin(h), q[1] + shift * math.cos(h), h)  # left
        det = detector()(ren.render(pose))
        assert det.rows_found and det.offset_m == pytest.approx(shift, abs=0.02)
        right = Pose(q[0] + shift * math.sin(h), q[1] - shift * math.cos(h), h)
        assert detector()(ren.render(right)).offset_m == pytest.approx(-shift, abs=0.02)


def test_robot_yawed_clockwise_sees_the_row_counter_clockwise():
    crop, ren = example_crop(), example_renderer()
    row = crop.rows[crop.surveyed_row]
    q = row.points(np.array([20.0]))[0]
    for yaw in (0.05, 0.12):
        clockwise = detector()(ren.render(Pose(q[0], q[1], row.heading_rad - yaw)))
        assert clockwise.rows_found and clockwise.heading_rad == pytest.approx(yaw, abs=0.01)
        ccw = detector()(ren.render(Pose(q[0], q[1], row.heading_rad + yaw)))
        assert ccw.heading_rad == pytest.approx(-yaw, abs=0.01)


@functools.cache
def _views(kind: str, n: int = 12):
    fld = example_field()
    crops = {
        "weeds": CropParams(weeds_per_m2=25.0, weed_row_clearance_m=0.03),
        "gaps": CropParams(missing_fraction=0.4),
        "bare": CropParams(missing_fraction=1.0, weeds_per_m2=0.0),
        "weeds only": CropParams(missing_fraction=1.0, weeds_per_m2=10.0),
        "shadows": CropParams(),
    }
    render = {"shadows": RenderParams(cloud_cover=0.5, sun_elevation_deg=25.0, shadow_light=0.35)}
    crop = CropField.for_field(fld, crops[kind], seed=11)
    ren = CameraRenderer(CAMERA, crop, seed=11, params=render.get(kind))
    poses = random_views(crop, CAMERA, n, np.random.default_rng(3))
    return [(ren.render_with_info(p, float(i)), ren.render_truth(p)) for i, p in enumerate(poses)]


@pytest.mark.parametrize("kind", ["weeds", "gaps", "shadows"])
def test_weeds_gaps_and_shadows(kind):
    views = _views(kind)
    for (image, _), truth in views:
        _check(detector()(image), truth, 0.03, 0.015)
    if kind == "shadows":
        shaded = [info.shadow_fraction for (_, info), _ in views]
        assert np.mean(np.array(shaded) > 0.1) >= 0.5, "the set should hold shadows"
    if kind == "weeds":
        assert min(info.weeds for (_, info), _ in views) >= 50


@pytest.mark.parametrize("kind", ["bare", "weeds only"])
def test_no_rows_where_there_are_none(kind):
    for (image, _), _ in _views(kind, 20):
        det = detector()(image)
        assert not det.rows_found, f"rows reported on {kind} (confidence {det.confidence:.2f})"
        assert math.isnan(det.offset_m) and math.isnan(det.heading_rad)
        assert det.confidence < DetectorParams().min_confidence


@pytest.mark.parametrize("value", [0, 90, 255])
def test_uniform_images_have_no_rows(value):
    image = np.full((494, 659, 3), value, dtype=np.uint8)
    det = detector()(image)
    assert not det.rows_found and det.confidence == 0.0
    noise = np.random.default_rng(value).integers(0, 256, (494, 659, 3), dtype=np.uint8)
    assert not detector()(noise).rows_found


def test_why_no_rows_is_explained():
    bare = np.full((494, 659, 3), (60, 90, 120), dtype=np.uint8)
    assert detector().fit(bare).reason == "no green against the soil (bare soil)"
    (image, _), _ = _views("weeds only", 20)[0]
    fit = detector().fit(image)
    assert not fit.rows_found and fit.reason


def test_the_fit_finds_three_rows_half_a_metre_apart():
    crop, ren = example_crop(), example_renderer()
    pose = pose_for_view(crop, CAMERA, 8, 25.0, 0.07, 0.03)
    fit = detector().fit(ren.render(pose))
    assert fit.rows_found and len(fit.laterals_m) == 3
    assert np.allclose(np.diff(fit.laterals_m), 0.5 / math.cos(0.03), atol=0.02)
    assert min(fit.coverage) > 0.8 and fit.share > 0.7 and fit.peakedness > 0.85
    assert fit.offset_m == pytest.approx(-fit.laterals_m[1], abs=1e-12)


def test_wrong_images_are_refused():
    with pytest.raises(ValueError, match="expected a 659×494 BGR image"):
        detector()(np.zeros((480, 640, 3), dtype=np.uint8))
    with pytest.raises(ValueError):
        detector()(np.zeros((494, 659), dtype=np.uint8))
    with pytest.raises(ValueError):
        detector()(np.zeros((494, 659, 3), dtype=np.float32))


def test_detect_rows_is_the_detector():
    ren, crop = example_renderer(), example_crop()
    image = ren.render(pose_for_view(crop, CAMERA, 3, 10.0, -0.1, 0.02))
    a, b = detect_rows(image, CAMERA), detector()(image)
    assert (a.rows_found, a.offset_m, a.heading_rad, a.confidence) == (
        b.rows_found,
        b.offset_m,
        b.heading_rad,
        b.confidence,
    )


def test_another_camera_and_row_spacing():
    """The detector needs only the image and the camera: here mounted higher, steeper, off the
    centre line, over 0.75 m rows."""
    camera = CameraParams(height_m=1.2, tilt_deg=45.0, fx_px=420.0, fy_px=420.0, y_m=0.3)
    crop = CropField.for_field(example_field(), CropParams(row_spacing_m=0.75), seed=4)
    ren = CameraRenderer(camera, crop, seed=4)
    det = RowDetector(camera, DetectorParams(row_spacing_m=0.75))
    for offset, heading in [(-0.3, 0.1), (0.0, 0.0), (0.25, -0.12)]:
        pose = pose_for_view(crop, camera, 6, 20.0, offset, heading)
        _check(det(ren.render(pose)), ren.render_truth(pose), 0.02, 0.01)


def test_acceptance_on_two_hundred_rendered_images():
    """Issue 6: median |offset error| ≤ 1 cm, 95th percentile ≤ 3 cm, median |heading error| ≤
    0.01 rad on rendered images with weeds, gaps and shadows."""
    samples = evaluate(example_field(), CAMERA, count=200)
    acc = accuracy(samples)
    assert acc.images == 200 and acc.found >= 198
    assert acc.offset_median_m <= 0.01
    assert acc.offset_p95_m <= 0.03
    assert acc.heading_median_rad <= 0.01
    assert acc.shadowed >= 0.3, "the set should hold shadows"
    weeds = replace(CropParams(), weeds_per_m2=12.0)
    hard = accuracy(evaluate(example_field(), CAMERA, count=40, seeds=(7, 8), crop_params=weeds))
    assert hard.found >= 39 and hard.offset_p95_m <= 0.03


def test_rows_ending_in_the_headland_are_not_guessed():
    """Towards the headland the rows end in the image; once most of it is bare headland the
    detector says so, and while they fill the image it still measures them."""
    crop, ren = example_crop(), example_renderer()
    row = crop.rows[10]
    inside = pose_for_view(crop, CAMERA, 10, row.length_m - 3.0, 0.05, 0.0)
    _check(detector()(ren.render(inside)), ren.render_truth(inside))
    for past_near_border in (-0.5, 0.0, 1.0):
        pose = pose_for_view(crop, CAMERA, 10, row.length_m + past_near_border, 0.05, 0.0)
        assert not detector()(ren.render(pose)).rows_found
