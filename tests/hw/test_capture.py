"""Camera capture: a video file written with cv2.VideoWriter from rendered images of the
simulated crop, read back through OpenCV by CaptureRowCamera — detections that match the
per-frame truth and the detector on the original images, timestamps from the frames'
positions, the processing rate, and the server's --camera-device feeding FollowRow."""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowpilot.field.io import load_field
from rowpilot.hw.capture import CaptureRowCamera, fit_frame, open_capture
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropField
from rowpilot.vision.detect import RowDetector
from rowpilot.vision.render import CameraRenderer, poses_along_first_pass, row_truth

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
CAMERA = CameraParams()
FPS = 25.0
FRAMES = 16


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    """The rendered frames, their truth, and the lossless (FFV1) video of them."""
    field = load_field(EXAMPLE)
    crop = CropField.for_field(field, seed=3)
    renderer = CameraRenderer(CAMERA, crop, seed=3)
    poses = poses_along_first_pass(field, CAMERA, FRAMES, seed=3)
    images = [renderer.render(pose, t) for t, pose in poses]
    truth = [row_truth(crop, CAMERA, pose) for _, pose in poses]
    path = tmp_path_factory.mktemp("video") / "rows.mkv"
    size = (CAMERA.width_px, CAMERA.height_px)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, size)
    assert writer.isOpened()
    for img in images:
        writer.write(img)
    writer.release()
    return path, images, truth


def _all(cam: CaptureRowCamera, timeout_s: float = 10.0):  # type: ignore[no-untyped-def]
    assert cam.ended.wait(timeout_s)
    try:
        return cam.poll(math.inf)
    finally:
        cam.close()


def test_detections_from_the_video_file_match_the_truth_of_each_frame(video):
    path, images, truth = video
    cam = CaptureRowCamera(str(path), CAMERA, rate_hz=None, pace=False)
    got = _all(cam)
    assert [g.seq for g in got] == list(range(FRAMES)) and cam.frames == FRAMES
    direct = RowDetector(CAMERA)
    off_err, head_err = [], []
    for g in got:
        tru_off, tru_head = truth[g.seq]
        assert g.rows_found, g
        off_err.append(abs(g.offset_m - tru_off))
        head_err.append(abs(g.heading_rad - tru_head))
        # The same detector on the original image: the capture path changes nothing (the
        # codec's even width costs the last pixel column, padded back).
        d = direct(images[g.seq])
        assert g.offset_m == pytest.approx(d.offset_m, abs=0.002)
        assert g.heading_rad == pytest.approx(d.heading_rad, abs=0.002)
    assert statistics.median(off_err) <= 0.01 and max(off_err) <= 0.03
    assert statistics.median(head_err) <= 0.01
    # Timestamps from the frames' positions: the recording's 25 Hz; Δt the detector's time.
    caps = [g.capture_t_s for g in got]
    assert np.diff(caps) == pytest.approx(np.full(FRAMES - 1, 1.0 / FPS), abs=1e-6)
    assert all(g.processing_s == pytest.approx(g.measured_ms / 1e3) for g in got)


def test_a_paced_replay_keeps_the_rate_and_real_processing_times(video):
    path, _, _ = video
    t0 = time.monotonic()
    cam = CaptureRowCamera(str(path), CAMERA, rate_hz=10.0)
    got = _all(cam)
    caps = [g.capture_t_s for g in got]
    # at most 10 Hz of the 25 Hz frames: every third (0.12 s apart)
    assert [g.seq for g in got] == list(range(0, FRAMES, 3))
    assert np.diff(caps) == pytest.approx(np.full(len(caps) - 1, 0.12), abs=1e-6)
    assert t0 <= caps[0] <= t0 + 1.0  # on the monotonic clock
    assert all(0.0 <= g.processing_s < 0.5 for g in got)
    assert all(g.t_s >= g.capture_t_s for g in got)


def test_frames_are_fitted_to_the_camera_and_a_missing_device_is_refused():
    odd = np.zeros((494, 658, 3), np.uint8)
    odd[:, -1] = 200
    fitted = fit_frame(odd, 659, 494)
    assert fitted.shape == (494, 659, 3) and (fitted[:, -1] == 200).all()
    assert fit_frame(np.zeros((247, 330, 3), np.uint8), 659, 494).shape == (494, 659, 3)
    with pytest.raises(OSError, match="cannot open the camera"):
        open_capture("/dev/video-none")


def test_the_server_takes_its_row_camera_from_the_device(tmp_path, video):
    from tests.api.conftest import Heartbeat, running_server

    path, _, _ = video
    with running_server(tmp_path, camera_device=str(path)) as server:
        loop = server.system.loop
        assert loop.robot.has_own_camera  # type: ignore[attr-defined]
        assert isinstance(loop.robot.row_camera, CaptureRowCamera)  # type: ignore[attr-defined]
        with Heartbeat(server):
            body = {"field_id": 1, "mission": "map-rows"}
            r = server.http.post("/api/runs", json=body, headers=server.auth)
            assert r.status_code == 201, r.text
            assert isinstance(loop.robot.row_camera, CaptureRowCamera)  # type: ignore[attr-defined]
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                frame = server.http.get("/api/state").json()
                if (frame.get("vision") or {}).get("images", 0) >= 6:
                    break
                time.sleep(0.1)
        # FollowRow took the device's detections, the file looping at 5 Hz of the sim clock.
        assert frame["vision"]["images"] >= 6
        assert "row camera" in server.system.robot_description
