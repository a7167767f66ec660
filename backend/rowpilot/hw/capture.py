"""The row camera on a real capture device (paper §2.2: a Basler 301fc, 659 × 494, on FireWire):
frames from a V4L2 device or a video file through OpenCV, timestamped at capture, detected by
the same :class:`~rowpilot.vision.detect.RowDetector` the simulator's camera uses, and handed to
FollowRow as the same :class:`~rowpilot.sensors.row_camera.RowImage` with its capture time and
Δt_image_proc (§3.5).

Timestamps, on the navigation clock (injected; the monotonic clock for hardware):

* a device: the clock when ``grab()`` returned (the frame has just arrived), minus
  ``exposure_offset_s`` (how much earlier the exposure was; 0 by default);
* a file: the clock at the first frame plus the frame's position in the file
  (``CAP_PROP_POS_MSEC``), so a replay keeps the recording's spacing. Replayed at its pace
  (``pace=True``, default), a frame is handed over no earlier than its timestamp and
  Δt_image_proc is the clock from then to the detection's end; as fast as it reads
  (``pace=False``, tests), Δt is the detector's own time.

Frames are taken at most at ``rate_hz`` (the others are read and dropped, so a device's buffer
never holds an old frame); detection runs on the capture thread, so navigation's control tick
never waits for it. A frame whose size differs from the camera's by a few pixels (codecs that
want an even width) is padded or cropped at the right and bottom edges, which leaves the
principal point alone; a larger difference is scaled.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from rowpilot.clock import Clock, WallClock
from rowpilot.geometry import Pose
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.row_camera import RowImage

log = logging.getLogger("rowpilot.hw")

#: A frame within this many pixels of the camera's size is padded or cropped, not scaled.
_PAD_PX = 4


def open_capture(target: str) -> tuple[Any, bool]:
    """A ``cv2.VideoCapture`` of a device (``/dev/video0``, or an index such as ``0``) or a
    video file; and whether it is a file.

    Raises:
        OSError: it does not open.
    """
    is_file = Path(target).is_file()
    if is_file:
        cap = cv2.VideoCapture(target)
    elif target.isdigit():
        cap = cv2.VideoCapture(int(target), cv2.CAP_V4L2)
    else:
        cap = cv2.VideoCapture(target, cv2.CAP_V4L2)
    if not cap.isOpened():
        raise OSError(f"cannot open the camera {target!r} (a V4L2 device or a video file)")
    if not is_file:
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest frame, not one queued in the driver
    return cap, is_file


def fit_frame(frame: np.ndarray, width: int, height: int) -> np.ndarray:
    """The frame at the camera's size: padded or cropped within a few pixels, else scaled."""
    h, w = frame.shape[:2]
    if (w, h) == (width, height):
        return frame
    if abs(w - width) <= _PAD_PX and abs(h - height) <= _PAD_PX:
        frame = frame[: min(h, height), : min(w, width)]
        pad_h, pad_w = height - frame.shape[0], width - frame.shape[1]
        if pad_h or pad_w:
            frame = cv2.copyMakeBorder(frame, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
        return frame
    return cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)


class CaptureRowCamera:
    """A row camera fed by a capture device or a video file; a
    :class:`~rowpilot.sensors.row_camera.RowCameraSource` whose images come from the device,
    not from the simulator (``capture`` does nothing, ``next_capture_s`` is never due).

    Args:
        target: ``/dev/video0`` (or an index), or a video file.
        camera: the camera's geometry (``camera.toml``), which the detector's ground geometry
            comes from.
        clock: the navigation clock the timestamps are on (default: monotonic).
        rate_hz: images processed per second at most; None: every frame.
        pace: a file is replayed at its recorded pace (default); False: as fast as it reads.
        exposure_offset_s: a device's exposure came this long before ``grab()`` returned.
        loop: a file starts again at its end (a demo camera for the server), its times
            running on.
        detector: detects one BGR image (default: ``RowDetector(camera)``).
        start: start the capture thread now.
    """

    def __init__(
        self,
        target: str,
        camera: CameraParams,
        *,
        clock: Clock | None = None,
        rate_hz: float | None = 5.0,
        pace: bool = True,
        exposure_offset_s: float = 0.0,
        loop: bool = False,
        detector: Any = None,
        start: bool = True,
    ) -> None:
        if detector is None:
            # Imported here: OpenCV's detector only for a camera that is used.
            from rowpilot.vision.detect import RowDetector

            detector = RowDetector(camera)
        self.target = target
        self.camera = camera
        self.clock: Clock = clock or WallClock()
        self.rate_hz = rate_hz
        self.pace = pace
        self.exposure_offset_s = exposure_offset_s
        self.loop = loop
        self.detector = detector
        self._cap, self.is_file = open_capture(target)
        self._lock = threading.Lock()
        self._done: deque[RowImage] = deque(maxlen=1000)
        self._stop = threading.Event()
        self.ended = threading.Event()
        self.frames = 0
        self.processed = 0
        self.failed = 0
        self.measured_ms: deque[float] = deque(maxlen=10_000)
        self._thread = threading.Thread(target=self._run, name="row-capture", daemon=True)
        if start:
            self._thread.start()

    # -- RowCameraSource --

    @property
    def next_capture_s(self) -> float:
        """Never: the device takes its images by itself."""
        return math.inf

    def capture(self, t_s: float, pose: Pose) -> None:
        """Nothing: a real camera does not take its images from the simulator's truth."""

    def poll(self, t_s: float) -> tuple[RowImage, ...]:
        """The detections finished by ``t_s`` and not handed over yet, oldest first."""
        out = []
        with self._lock:
            while self._done and self._done[0].t_s <= t_s + 1e-9:
                out.append(self._done.popleft())
        return tuple(out)

    # -- the capture thread --

    def _run(self) -> None:
        cap = self._cap
        origin: float | None = None
        next_s = -math.inf
        period = 1.0 / self.rate_hz if self.rate_hz else 0.0
        fps = float(cap.get(cv2.CAP_PROP_FPS)) if self.is_file else 0.0
        frame_s = 1.0 / fps if fps > 0.0 else 0.04
        base_s = 0.0  # a looping file's earlier rounds
        pos_s = 0.0
        try:
            while not self._stop.is_set():
                if not cap.grab():
                    if self.is_file and self.loop and self.frames:
                        cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                        base_s += pos_s + frame_s
                        continue
                    if self.is_file:
                        return
                    self.failed += 1
                    self._stop.wait(0.05)  # an unplugged or stalled device: try again
                    continue
                now = self.clock.now()
                seq = self.frames
                self.frames += 1
                if self.is_file:
                    pos_s = float(cap.get(cv2.CAP_PROP_POS_MSEC)) / 1e3
                    if origin is None:
                        origin = now - pos_s
                    t_cap = origin + base_s + pos_s
                else:
                    t_cap = now - self.exposure_offset_s
                if t_cap < next_s - 1e-9:
                    continue  # above the processing rate: read and dropped
                next_s = t_cap + period
                if self.is_file and self.pace:
                    while (wait := t_cap - self.clock.now()) > 0.0 and not self._stop.is_set():
                        self._stop.wait(min(wait, 0.01))
                ok, frame = cap.retrieve()
                if not ok or frame is None:
                    self.failed += 1
                    continue
                self._detect(seq, t_cap, frame)
        except Exception:  # a broken device must not take navigation with it
            log.exception("row camera capture failed")
        finally:
            self.ended.set()

    def _detect(self, seq: int, t_cap: float, frame: np.ndarray) -> None:
        cam = self.camera
        image = fit_frame(frame, cam.width_px, cam.height_px)
        try:
            d = self.detector(image)
            found, offset, heading = bool(d.rows_found), float(d.offset_m), float(d.heading_rad)
            confidence, ms = float(d.confidence), float(d.ms)
        except Exception:  # an image that fails is an image without rows
            log.exception("row detection failed on frame %d", seq)
            found, offset, heading, confidence, ms = False, math.nan, math.nan, 0.0, math.nan
        done = self.clock.now()
        if (self.is_file and not self.pace) or done < t_cap:
            done = t_cap + (ms / 1e3 if math.isfinite(ms) else 0.0)
        image_out = RowImage(
            seq,
            done,
            done - t_cap,
            found,
            offset if found else math.nan,
            heading if found else math.nan,
            confidence,
            ms,
        )
        with self._lock:
            self.processed += 1
            if math.isfinite(ms):
                self.measured_ms.append(ms)
            self._done.append(image_out)

    def close(self) -> None:
        """Stop the capture thread and release the device."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        self._cap.release()
