"""The row camera's mounting refined while the robot works (``vision/mounting.py``): a camera
mounted otherwise than its camera.toml says is found from the images the detector sees, taken
only where two estimates agree, and the detector then looks through it."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from rowpilot.field.io import load_field
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropField
from rowpilot.vision.detectors import real_detector
from rowpilot.vision.evaluate import random_views
from rowpilot.vision.mounting import MountingParams, OnlineMounting
from rowpilot.vision.views import row_truth

from .conftest import EXAMPLE

#: How the camera really is: tilted 3° more, rolled 2° to the right, 10 cm higher.
TRUE = replace(CameraParams(), tilt_deg=40.0, roll_deg=2.0, height_m=1.0)


@pytest.fixture(scope="module")
def crop() -> CropField:
    return CropField.for_field(load_field(EXAMPLE), seed=1)


def _drive(crop: CropField, mounting: OnlineMounting, count: int) -> list[tuple[float, float]]:
    """The detector on ``count`` views, each image's |offset error| (m) and the estimates made
    by then."""
    detect = real_detector(TRUE, crop, 1, believed=CameraParams(), mounting=mounting)
    out = []
    for i, pose in enumerate(random_views(crop, TRUE, count, np.random.default_rng(3))):
        d = detect(pose, 0.1 * i)
        truth = row_truth(crop, TRUE, pose)
        if d.rows_found and np.isfinite(truth[0]):
            out.append((abs(d.offset_m - truth[0]), float(mounting.estimates)))
    return out


def test_the_mounting_is_found_while_working_and_the_rows_then_where_they_are(crop):
    mounting = OnlineMounting(CameraParams(), 0.5)
    errors = _drive(crop, mounting, 200)
    state = mounting.state()
    assert state["estimates"] >= 3 and state["adopted"] >= 1 and state["failed"] == 0
    assert state["tilt_deg"] == pytest.approx(40.0, abs=0.6)
    assert state["roll_deg"] == pytest.approx(2.0, abs=0.5)
    assert state["height_m"] == pytest.approx(1.0, abs=0.02)
    assert mounting.camera.tilt_deg == state["tilt_deg"]
    before = [e for e, n in errors if n == 0]
    after = [e for e, n in errors if n >= 3]
    assert np.median(before) > 0.03, np.median(before)
    assert np.median(after) < 0.01 and max(after) < 0.02, after


def test_one_estimate_alone_moves_nothing_and_nor_does_one_too_far_from_the_given_camera(crop):
    first = OnlineMounting(CameraParams(), 0.5, MountingParams(keep=8, stride=5))
    _drive(crop, first, 45)
    assert (first.estimates, first.adopted) == (1, 0)
    assert first.camera == CameraParams() and first.state()["estimate"]["tilt_deg"] > 39.0
    # A camera 3° off its camera.toml is more than this robot lets the estimator move it.
    tight = OnlineMounting(CameraParams(), 0.5, MountingParams(max_shift_tilt_deg=1.0))
    _drive(crop, tight, 120)
    assert tight.estimates >= 2 and tight.adopted == 0 and tight.camera == CameraParams()


def test_threaded_the_detections_go_on_while_it_estimates(crop):
    mounting = OnlineMounting(CameraParams(), 0.5, threaded=True)
    detect = real_detector(TRUE, crop, 1, believed=CameraParams(), mounting=mounting)
    views = random_views(crop, TRUE, 45, np.random.default_rng(3))
    for i, pose in enumerate(views):
        detect(pose, 0.1 * i)
    deadline = time.monotonic() + 30.0
    while mounting.estimates == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert mounting.estimates == 1 and mounting.state()["estimate"]["tilt_deg"] > 39.0
