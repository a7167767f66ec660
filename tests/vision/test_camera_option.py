"""`--camera camera.toml` reaches the simulator and the server, not only the detector."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from rowpilot.api.settings import ServerSettings
from rowpilot.api.system import build_system
from rowpilot.sensors.camera import CameraParams

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "fields" / "wageningen-2008"
ROWPILOT = Path(sys.executable).with_name("rowpilot")


def _simulate(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(ROWPILOT), "simulate", str(EXAMPLE), "--mission", "map-rows", "--vision",
         "geometric", "--passes", "1", *args],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip


def test_simulate_takes_the_camera_toml(tmp_path):
    paper = tmp_path / "paper.json"
    assert _simulate("--report", str(paper)).returncode == 0
    # A camera mounted lower and tilted less sees a smaller patch nearer the robot: the images
    # along the same pass differ, so the run does too. (One mounted higher and tilted further
    # sees past the first pass's 2 m margin, so CheckRowsInViewOfCam never releases it.)
    cam = tmp_path / "camera.toml"
    cam.write_text("height_m = 0.8\ntilt_deg = 33.0\n")
    other = tmp_path / "other.json"
    res = _simulate("--camera", str(cam), "--report", str(other))
    assert res.returncode == 0, res.stderr
    a, b = json.loads(paper.read_text()), json.loads(other.read_text())
    assert b["passes_completed"] == 1
    assert b["vision"]["images_added"] > 100
    assert a["vision"]["mapped_rows"]["overall"] != b["vision"]["mapped_rows"]["overall"]


def test_a_bad_camera_toml_is_one_line_naming_the_file_and_key(tmp_path):
    cam = tmp_path / "camera.toml"
    cam.write_text("height_m = 0.9\ntilt_deg = 95.0\n")
    res = _simulate("--camera", str(cam))
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "camera.toml:2" in lines[0] and "tilt_deg" in lines[0], lines


def test_the_server_drives_with_the_camera_toml(tmp_path):
    cam = tmp_path / "camera.toml"
    cam.write_text("height_m = 1.0\ntilt_deg = 35.0\nx_m = 1.25\n")
    system = build_system(
        ServerSettings(
            db_path=tmp_path / "r.sqlite",
            token="t",
            fields_dir=REPO / "fields",
            surveys_dir=tmp_path / "s",
            camera_file=cam,
        )
    )
    try:
        want = CameraParams(height_m=1.0, tilt_deg=35.0, x_m=1.25)
        assert system.loop.camera == want
        assert system.loop.navigator.check_rows is not None
    finally:
        system.close()
