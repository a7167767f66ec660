"""``rowpilot vision calibrate`` (``vision/calibrate.py``): a camera mounted otherwise than its
camera.toml says, estimated from its images of rows and the row spacing; the estimate written
as a camera.toml the detector then finds the true rows with."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.calibrate import CalibrationError, calibrate
from rowpilot.vision.camera_config import camera_toml, load_camera, parse_camera
from rowpilot.vision.crop import CropField
from rowpilot.vision.detect import RowDetector
from rowpilot.vision.evaluate import random_views
from rowpilot.vision.render import CameraRenderer

from .conftest import EXAMPLE
from .test_vision_cli import run

#: How the camera really is: tilted 3° more, rolled 2° to the right, 10 cm higher.
TRUE = replace(CameraParams(), tilt_deg=40.0, roll_deg=2.0, height_m=1.0)


def _shots(camera: CameraParams, count: int = 10, seed: int = 1):  # type: ignore[no-untyped-def]
    from rowpilot.field.io import load_field

    crop = CropField.for_field(load_field(EXAMPLE), seed=seed)
    renderer = CameraRenderer(camera, crop, seed=seed)
    poses = random_views(crop, camera, count, np.random.default_rng(5))
    return [(renderer.render(p, float(i)), renderer.render_truth(p)) for i, p in enumerate(poses)]


def test_the_mounting_is_estimated_and_the_rows_then_found_where_they_are(tmp_path: Path):
    shots = _shots(TRUE)
    for i, (image, _) in enumerate(shots):
        cv2.imwrite(str(tmp_path / f"shot_{i}.png"), image)
    out = tmp_path / "camera.toml"
    names = [str(tmp_path / f"shot_{i}.png") for i in range(len(shots))]
    res = run("vision", "calibrate", *names, "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    est = json.loads(res.stdout)
    assert est["tilt_deg"] == pytest.approx(40.0, abs=0.5)
    assert est["roll_deg"] == pytest.approx(2.0, abs=0.5)
    assert est["height_m"] == pytest.approx(1.0, abs=0.02)
    assert est["used"] == est["images"] == 10
    cam = load_camera(out)
    assert (cam.tilt_deg, cam.roll_deg, cam.height_m) == (
        est["tilt_deg"],
        est["roll_deg"],
        est["height_m"],
    )
    # The paper's camera.toml puts the rows centimetres off; the estimated one where they are.
    believed, calibrated = RowDetector(CameraParams()), RowDetector(cam)
    before = [abs(believed(im).offset_m - truth[0]) for im, truth in shots]
    after = [abs(calibrated(im).offset_m - truth[0]) for im, truth in shots]
    assert np.median(before) > 0.03, before
    assert max(after) < 0.015, after
    text = run("vision", "calibrate", *names[:4])
    assert text.returncode == 0 and text.stdout.startswith("tilt ")


def test_a_level_camera_stays_level():
    cal = calibrate([im for im, _ in _shots(CameraParams(), seed=2)], CameraParams())
    assert cal.camera.tilt_deg == pytest.approx(37.0, abs=0.7)
    assert cal.camera.roll_deg == pytest.approx(0.0, abs=0.5)
    assert cal.camera.height_m == pytest.approx(0.9, abs=0.02)


def test_images_without_rows_or_of_two_sizes_are_refused(tmp_path: Path):
    bare = [np.full((494, 659, 3), (62, 90, 121), dtype=np.uint8)] * 3
    with pytest.raises(CalibrationError, match="rows found in 0 of 3 images"):
        calibrate(bare, CameraParams())
    with pytest.raises(CalibrationError, match="not all of one size"):
        calibrate([bare[0], bare[0][:247, :330]], CameraParams())
    path = tmp_path / "bare.png"
    cv2.imwrite(str(path), bare[0])
    res = run("vision", "calibrate", str(path), str(path))
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.startswith("error: rows found in 0 of 2 images: too few to calibrate")


def test_the_written_camera_toml_reads_back_as_the_camera():
    cam = replace(CameraParams(), tilt_deg=39.87, roll_deg=-1.25, height_m=0.9731)
    assert parse_camera(camera_toml(cam, "a note"), "camera.toml") == cam


#: A camera whose lens is unknown: a shorter focal length than the paper's (a wider view),
#: tilted 3° more and rolled 2°, at the height measured with a tape.
WIDE = replace(CameraParams(), fx_px=330.0, fy_px=330.0, tilt_deg=40.0, roll_deg=2.0)


def test_with_the_height_measured_the_focal_length_is_estimated(tmp_path: Path):
    shots = _shots(WIDE)
    names = []
    for i, (image, _) in enumerate(shots):
        names.append(str(tmp_path / f"wide_{i}.png"))
        cv2.imwrite(names[-1], image)
    out = tmp_path / "camera.toml"
    res = run("vision", "calibrate", *names, "--height", "0.9", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    est = json.loads(res.stdout)
    assert est["focal_estimated"] is True and est["height_m"] == 0.9
    assert est["fx_px"] == pytest.approx(330.0, rel=0.015) and est["fy_px"] == est["fx_px"]
    assert est["tilt_deg"] == pytest.approx(40.0, abs=0.5)
    assert est["roll_deg"] == pytest.approx(2.0, abs=0.5)
    cam = load_camera(out)
    assert cam.fx_px == est["fx_px"] and "height 0.9 m measured" in out.read_text()
    believed, calibrated = RowDetector(CameraParams()), RowDetector(cam)
    before = [abs(believed(im).offset_m - truth[0]) for im, truth in shots]
    after = [abs(calibrated(im).offset_m - truth[0]) for im, truth in shots]
    assert np.nanmedian(before) > 0.03, before
    assert max(after) < 0.015, after


def test_a_height_out_of_reason_is_refused(tmp_path: Path):
    path = tmp_path / "shot.png"
    cv2.imwrite(str(path), _shots(CameraParams(), count=1)[0][0])
    res = run("vision", "calibrate", str(path), "--height", "0.05")
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.startswith("error: --height 0.05: the lens height must be 0.2–5 m")
