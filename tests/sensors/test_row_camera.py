"""The row camera sensor: when images are taken and delivered, the modelled (seeded) processing
time, the geometric stand-in on the renderer's truth, and the worker-thread camera."""

from __future__ import annotations

import functools
import math
import random
import time
from pathlib import Path

import pytest

from rowpilot.field.io import load_field
from rowpilot.geometry import Pose
from rowpilot.planning.mission import Mission
from rowpilot.planning.passes import plan_passes
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.row_camera import (
    Detection,
    RowCamera,
    RowCameraParams,
    ThreadedRowCamera,
    camera_rng,
)
from rowpilot.vision.detectors import geometric_detector, real_detector
from rowpilot.vision.views import row_truth

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
CAMERA = CameraParams()


@functools.cache
def _crop():
    from rowpilot.vision.crop import CropField, CropParams

    return CropField.for_field(load_field(EXAMPLE), CropParams(), 0)


def _pose_on_pass(k: int, along: float, left: float = 0.0, dheading: float = 0.0) -> Pose:
    line = Mission.create(load_field(EXAMPLE), plan_passes(load_field(EXAMPLE))).line(k)
    h = line.heading_rad
    x = line.start[0] + along * math.cos(h) - left * math.sin(h)
    y = line.start[1] + along * math.sin(h) + left * math.cos(h)
    return Pose(x, y, h + dheading)


def _fixed(pose: Pose, t_s: float) -> Detection:
    return Detection(True, 0.01 * t_s, 0.0, 1.0, 2.5)


def test_images_are_taken_at_the_camera_rate_and_delivered_after_the_modelled_delay():
    params = RowCameraParams(rate_hz=5.0, processing_s=0.08, processing_jitter_s=0.02)
    cam = RowCamera(_fixed, params, random.Random(1))
    delivered = []
    t = 0.0
    for step in range(1, 101):  # 2 s of 20 ms dynamics steps
        t = step * 0.02
        if t >= cam.next_capture_s - 1e-9:
            cam.capture(t, Pose(0.0, 0.0, 0.0))
        delivered.extend(cam.poll(t))
    # 5 Hz: at 0.02 s (the first step), 0.2, 0.4, ... 2.0 s; the last one still processing
    assert len(delivered) == 10 and len(cam.measured_ms) == 11
    for img in delivered:
        assert 0.06 - 1e-9 <= img.processing_s <= 0.10 + 1e-9
        assert img.offset_m == pytest.approx(0.01 * img.capture_t_s)  # taken when captured
        assert img.measured_ms == 2.5  # the detector's wall clock, reported only
    assert [i.seq for i in delivered] == list(range(10))


def test_the_same_seed_gives_the_same_processing_times():
    def times(seed: int) -> list[float]:
        cam = RowCamera(_fixed, RowCameraParams(), camera_rng(seed))
        for k in range(20):
            cam.capture(k * 0.2, Pose(0.0, 0.0, 0.0))
        return [i.processing_s for i in cam.poll(100.0)]

    assert times(3) == times(3) != times(4)


def test_no_rows_give_nan_values():
    cam = RowCamera(
        lambda p, t: Detection(False, 0.3, 0.1, 0.0), RowCameraParams(), random.Random(0)
    )
    cam.capture(0.0, Pose(0.0, 0.0, 0.0))
    (img,) = cam.poll(1.0)
    assert not img.rows_found and math.isnan(img.offset_m) and math.isnan(img.heading_rad)


@pytest.mark.parametrize(
    "k,along,left,dheading",
    [(0, 5.0, 0.0, 0.0), (0, 20.0, 0.07, 0.03), (1, 10.0, -0.05, -0.04), (3, 30.0, 0.12, 0.0)],
)
def test_the_geometric_detector_sees_the_renderers_truth(k, along, left, dheading):
    crop = _crop()
    pose = _pose_on_pass(k, along, left, dheading)
    exact = geometric_detector(
        CAMERA, crop, RowCameraParams(offset_sigma_m=0.0, heading_sigma_rad=0.0), random.Random(1)
    )
    d = exact(pose, 0.0)
    assert d.rows_found
    assert (d.offset_m, d.heading_rad) == pytest.approx(row_truth(crop, CAMERA, pose), abs=1e-12)
    # Signs: a pose left of its row sees the row to the right (positive), turned left it sees
    # the row turned right (negative).
    if abs(left) > 0.05:
        assert math.copysign(1.0, d.offset_m) == math.copysign(1.0, left)
    if abs(dheading) > 0.02:
        assert math.copysign(1.0, d.heading_rad) == -math.copysign(1.0, dheading)


def test_the_geometric_detector_sees_no_rows_past_their_end():
    # As the real detector: where no row crosses the image's near border there is none to see.
    line = Mission.create(load_field(EXAMPLE), plan_passes(load_field(EXAMPLE))).line(0)
    near, _ = CAMERA.image_borders()
    exact = geometric_detector(
        CAMERA,
        _crop(),
        RowCameraParams(offset_sigma_m=0.0, heading_sigma_rad=0.0),
        random.Random(1),
    )
    inside = _pose_on_pass(0, line.length_m - near - 1.0)
    beyond = _pose_on_pass(0, line.length_m - near + 3.0)
    assert exact(inside, 0.0).rows_found
    d = exact(beyond, 0.0)
    assert not d.rows_found and math.isnan(d.offset_m)


def test_the_geometric_detector_adds_seeded_noise_of_the_configured_size():
    crop = _crop()
    params = RowCameraParams(offset_sigma_m=0.003, heading_sigma_rad=0.002)
    detect = geometric_detector(CAMERA, crop, params, random.Random(5))
    pose = _pose_on_pass(0, 15.0, 0.02)
    truth = row_truth(crop, CAMERA, pose)
    offsets = [detect(pose, 0.0).offset_m - truth[0] for _ in range(400)]
    mean = sum(offsets) / len(offsets)
    std = math.sqrt(sum((o - mean) ** 2 for o in offsets) / len(offsets))
    assert abs(mean) < 0.0006 and 0.0025 < std < 0.0035
    again = geometric_detector(CAMERA, crop, params, random.Random(5))
    assert again(pose, 0.0) == geometric_detector(CAMERA, crop, params, random.Random(5))(pose, 0.0)


def test_image_borders_are_those_of_the_footprint():
    near, far = CAMERA.image_borders()
    assert near == pytest.approx(CAMERA.footprint()[0][0])
    assert far - near == pytest.approx(2.4, abs=0.05)


def test_the_worker_camera_delivers_with_the_capture_time_and_drops_frames_while_busy():
    def slow(pose: Pose, t_s: float) -> Detection:
        time.sleep(0.05)
        return Detection(True, pose.x, 0.0, 1.0, 50.0)

    params = RowCameraParams(rate_hz=100.0, processing_s=0.01, processing_jitter_s=0.0)
    cam = ThreadedRowCamera(slow, params, random.Random(0))
    try:
        cam.capture(1.0, Pose(0.7, 0.0, 0.0))
        cam.capture(1.01, Pose(0.8, 0.0, 0.0))  # the worker is busy: dropped
        assert cam.dropped == 1
        got = ()
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
            got = cam.poll(1.2)
        (img,) = got
        assert img.offset_m == 0.7 and img.t_s == 1.2
        assert img.capture_t_s == pytest.approx(1.0)  # the image's own time, as a camera's
        assert cam.poll(1.3) == ()
        cam.capture(1.3, Pose(0.9, 0.0, 0.0))
        time.sleep(0.2)
        assert cam.poll(1.305) == ()  # not before the modelled minimum processing time
        assert len(cam.poll(1.31)) == 1
    finally:
        cam.close()


def test_the_real_detector_combs_the_crops_row_spacing():
    # Rows 0.75 m apart (maize, say): a detector combing the default 0.5 m finds no rows in
    # these images; the simulator's real detector takes the crop's spacing and finds them.
    from rowpilot.vision.crop import CropField, CropParams
    from rowpilot.vision.detect import RowDetector
    from rowpilot.vision.render import CameraRenderer

    crop = CropField.for_field(load_field(EXAMPLE), CropParams(row_spacing_m=0.75), seed=1)
    detect = real_detector(CAMERA, crop, 1)
    renderer = CameraRenderer(CAMERA, crop, 1)
    comb_05 = RowDetector(CAMERA)
    row = crop.rows[len(crop.rows) // 2]
    h = row.heading_rad
    for s in (10.0, 15.0, 20.0, 25.0):
        x = row.start[0] + (s - 1.2) * math.cos(h) + 0.04 * math.sin(h)
        y = row.start[1] + (s - 1.2) * math.sin(h) - 0.04 * math.cos(h)
        pose = Pose(x, y, h + 0.02)
        offset, heading = row_truth(crop, CAMERA, pose)
        d = detect(pose, 0.0)
        assert d.rows_found
        assert d.offset_m == pytest.approx(offset, abs=0.01)
        assert d.heading_rad == pytest.approx(heading, abs=0.005)
        assert not comb_05(renderer.render(pose, 0.0)).rows_found
