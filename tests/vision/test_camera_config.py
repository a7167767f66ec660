"""camera.toml: the paper's camera by default, and one-line errors naming file, line and key."""

from __future__ import annotations

import math

import pytest

from rowpilot.field import FieldError
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.camera_config import CAMERA_KEYS, CameraConfigError, load_camera

from .conftest import REPO


def test_the_example_is_the_papers_camera():
    cam = load_camera(REPO / "docs" / "camera.toml.example")
    assert cam == CameraParams()
    text = (REPO / "docs" / "camera.toml.example").read_text()
    for key in CAMERA_KEYS:
        assert f"\n{key} = " in text, key


def test_absent_keys_take_the_defaults_and_ints_are_numbers(tmp_path):
    path = tmp_path / "camera.toml"
    path.write_text("# a steeper camera\ntilt_deg = 45\nx_m = 1.5\ny_m = -0.25\n")
    cam = load_camera(path)
    assert cam == CameraParams(tilt_deg=45.0, x_m=1.5, y_m=-0.25)
    assert isinstance(cam.tilt_deg, float)


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "width_px = 659\nzoom = 2\n",
            ":2: unknown key 'zoom' (known: width_px, height_px, fx_px, fy_px, cx_px, cy_px, height_m, tilt_deg, x_m, y_m, roll_deg)",
        ),
        ("\n\nwidth_px = 659.0\n", ":3: width_px must be an integer, not 659.0"),
        ('fx_px = "380"\n', ":1: fx_px must be a number, not '380'"),
        ("height_m = true\n", ":1: height_m must be a number, not True"),
        ("fy_px = nan\n", ":1: fy_px must be a finite number, not nan"),
        ("fx_px = 0\n", ":1: fx_px must be positive, not 0.0"),
        ("height_px = 8\n", ":1: height_px must be between 16 and 100000, not 8"),
        ("cx_px = 700\n", ":1: cx_px 700.0 lies outside the image (0 to width_px 659)"),
        ("height_m = -0.9\n", ":1: height_m must be above 0 and at most 10 m, not -0.9"),
        ("# tilt\ntilt_deg = 90\n", ":2: tilt_deg must be at least 0 and below 90, not 90.0"),
        (
            "tilt_deg = 60.0\n",
            ":1: the image's top border sees the horizon: tilt_deg 60.0 + 33.0° above the optical axis must stay below 89°",
        ),
        ("x_m = 12\n", ":1: x_m must be within 10 m of the robot middle, not 12.0"),
        ("roll_deg = 25\n", ":1: roll_deg must be within ±20°, not 25.0"),
        ("tilt_deg = \n", ":1: invalid TOML: Invalid value (at line 1, column 12)"),
    ],
)
def test_errors_name_the_file_line_and_key(tmp_path, text, expected):
    path = tmp_path / "camera.toml"
    path.write_text(text)
    with pytest.raises(CameraConfigError) as err:
        load_camera(path)
    assert str(err.value) == f"{path}{expected}"
    assert isinstance(err.value, FieldError)  # the CLI reports it as one error line


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(CameraConfigError, match=r"camera\.toml: file is missing"):
        load_camera(tmp_path / "camera.toml")
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe tilt")
    with pytest.raises(CameraConfigError, match="not UTF-8"):
        load_camera(bad)


@pytest.mark.parametrize("roll", [-4.0, 0.0, 3.0])
def test_a_rolled_camera_sees_the_ground_it_rays_to(roll):
    """ground_to_pixel inverts pixel_to_ground with a roll, and a roll to the right (right side
    down) sees the ground to the right nearer: its right near corner moves towards the robot."""
    from dataclasses import replace

    from rowpilot.sensors.camera import CameraParams

    cam = replace(CameraParams(), roll_deg=roll)
    for u, v in ((10.0, 480.0), (329.0, 246.5), (650.0, 20.0)):
        g = cam.pixel_to_ground(u, v)
        assert g is not None
        back = cam.ground_to_pixel(*g)
        assert back is not None and back == pytest.approx((u, v), abs=1e-6)
    level = CameraParams().footprint()
    near_right, near_left = cam.footprint()[0], cam.footprint()[3]
    if roll > 0:
        assert math.hypot(*near_right) < math.hypot(*level[0])
        assert math.hypot(*near_left) > math.hypot(*level[3])
