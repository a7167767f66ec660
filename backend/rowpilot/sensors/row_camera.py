"""The row camera as a sensor (paper §2.2, §3.5): at the camera rate it takes an image from where
the robot really is and, Δt_image_proc later, delivers the row detection for it.

The simulator sees through a :data:`Detector` (``vision.detectors``): ``real`` renders the image
of the simulated crop and detects the rows in it, ``geometric`` takes the truth of the pose plus
Gaussian noise.

Determinism: the processing time navigation is told (Δt_image_proc, which FollowRow uses to
find ξ(t − Δt)) is modelled and seeded, so the same seed gives the same run; the detector's
wall-clock milliseconds are reported alongside (``measured_ms``) and used for nothing else.

:class:`RowCamera` computes each detection at once, when the image is taken, and holds it back
for the modelled Δt (the headless simulation). :class:`ThreadedRowCamera` runs the detection on
a worker thread, as a camera computer next to the control loop would, and delivers each result
with its capture time and the processing time it really took on the robot's clock (the live
server).
"""

from __future__ import annotations

import math
import random
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

if TYPE_CHECKING:
    from rowpilot.geometry import Pose

Vision = Literal["real", "geometric"]


@dataclass(frozen=True, slots=True)
class RowImage:
    """One processed camera image, as navigation receives it.

    Attributes:
        seq: the image's number, from 0.
        t_s: when the detection became available to navigation.
        processing_s: Δt_image_proc, from taking the image to its detection: the image shows
            the field at ``t_s − processing_s``.
        rows_found: whether rows were detected (the other values are nan when not).
        offset_m: εδ_img, the ground distance from the camera's centre line (the vehicle x axis
            through the camera) to the nearest row at the image border nearest the robot,
            positive when the row lies to the right.
        heading_rad: εθ_img, the row's direction relative to the camera's forward axis,
            positive counter-clockwise.
        confidence: the detector's confidence in [0, 1].
        measured_ms: the detector's wall-clock time (nan for the geometric model); reported,
            never used for navigation.
    """

    seq: int
    t_s: float
    processing_s: float
    rows_found: bool
    offset_m: float
    heading_rad: float
    confidence: float
    measured_ms: float = math.nan

    @property
    def capture_t_s(self) -> float:
        """When the image was taken."""
        return self.t_s - self.processing_s


@dataclass(frozen=True, slots=True)
class RowCameraParams:
    """The simulated row camera (assumptions: the paper gives the camera, not its frame rate).

    Attributes:
        rate_hz: images per second processed for row detection.
        processing_s: mean modelled Δt_image_proc (exposure, transfer and detection).
        processing_jitter_s: the modelled Δt is uniform within ± this of the mean.
        offset_sigma_m, heading_sigma_rad: noise of the geometric model's εδ_img and εθ_img
            (about the real detector's on rendered images: median |error| 0.2 cm, 0.001 rad).
    """

    rate_hz: float = 5.0
    processing_s: float = 0.08
    processing_jitter_s: float = 0.02
    offset_sigma_m: float = 0.003
    heading_sigma_rad: float = 0.002

    def __post_init__(self) -> None:
        if not self.rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        if not 0.0 <= self.processing_jitter_s <= self.processing_s:
            raise ValueError("processing_jitter_s must be within [0, processing_s]")


@dataclass(frozen=True, slots=True)
class Detection:
    """What a detector says about one image (the fields of ``vision.detect.RowDetection``)."""

    rows_found: bool
    offset_m: float
    heading_rad: float
    confidence: float
    ms: float = math.nan


#: Looks at the field from a true robot-middle pose at a time and detects the rows.
Detector = Callable[["Pose", float], Detection]

NO_ROWS = Detection(False, math.nan, math.nan, 0.0)


class RowCameraSource(Protocol):
    """What the simulated robot needs of a row camera: take an image now and then, hand over
    the finished detections."""

    @property
    def next_capture_s(self) -> float:
        """When the next image is due."""
        ...

    def capture(self, t_s: float, pose: Pose) -> None:
        """Take an image at ``t_s`` from the true robot-middle pose."""
        ...

    def poll(self, t_s: float) -> tuple[RowImage, ...]:
        """The detections finished by ``t_s`` and not handed over yet, oldest first."""
        ...


@dataclass(frozen=True, slots=True)
class Capture:
    """An image as the simulator took it: its number, time, the true robot-middle pose it was
    taken from and the detection (kept for the report's truth comparisons)."""

    seq: int
    t_s: float
    pose: Pose
    detection: Detection


class RowCamera:
    """A row camera whose detections are computed when the image is taken and delivered a
    modelled, seeded Δt_image_proc later (deterministic)."""

    def __init__(
        self,
        detector: Detector,
        params: RowCameraParams,
        rng: random.Random,
        *,
        record: bool = False,
    ) -> None:
        self.detector = detector
        self.params = params
        self._rng = rng
        self._period = 1.0 / params.rate_hz
        self._k = 0
        self._seq = 0
        self._pending: deque[RowImage] = deque()
        self.measured_ms: list[float] = []
        #: Every image taken, when ``record``.
        self.captures: list[Capture] | None = [] if record else None

    @property
    def next_capture_s(self) -> float:
        """When the next image is due (on the camera's own clock: k / rate)."""
        return self._k * self._period

    def _delay(self) -> float:
        p = self.params
        return p.processing_s + p.processing_jitter_s * (2.0 * self._rng.random() - 1.0)

    def capture(self, t_s: float, pose: Pose) -> None:
        """Take an image and detect its rows; the result waits for its processing time."""
        self._k = math.floor(t_s / self._period + 1e-9) + 1
        det = self.detector(pose, t_s)
        delay = self._delay()
        if not math.isnan(det.ms):
            self.measured_ms.append(det.ms)
        if self.captures is not None:
            self.captures.append(Capture(self._seq, t_s, pose, det))
        self._pending.append(_image(self._seq, t_s + delay, delay, det))
        self._seq += 1

    def poll(self, t_s: float) -> tuple[RowImage, ...]:
        """The detections due by ``t_s``."""
        out = []
        while self._pending and self._pending[0].t_s <= t_s + 1e-9:
            out.append(self._pending.popleft())
        return tuple(out)


class ThreadedRowCamera:
    """A row camera whose detections run on a worker thread, like a camera computer beside the
    control loop: an image is taken only while the worker is free (a frame is dropped while it
    is busy), and each result is delivered with its capture time and the processing time it
    really took on the robot's clock (at least the modelled minimum)."""

    def __init__(self, detector: Detector, params: RowCameraParams, rng: random.Random) -> None:
        self.detector = detector
        self.params = params
        self._rng = rng
        self._period = 1.0 / params.rate_hz
        self._k = 0
        self._seq = 0
        self._lock = threading.Lock()
        self._job: tuple[int, float, float, Pose] | None = None
        self._done: deque[tuple[int, float, float, Detection]] = deque()
        self._wake = threading.Condition(self._lock)
        self._closed = False
        self.measured_ms: deque[float] = deque(maxlen=10_000)
        self.dropped = 0
        self._thread = threading.Thread(target=self._work, name="row-camera", daemon=True)
        self._thread.start()

    @property
    def next_capture_s(self) -> float:
        """When the next image is due."""
        return self._k * self._period

    def capture(self, t_s: float, pose: Pose) -> None:
        """Hand the image to the worker, unless it is still busy with the previous one."""
        self._k = math.floor(t_s / self._period + 1e-9) + 1
        p = self.params
        minimum = p.processing_s + p.processing_jitter_s * (2.0 * self._rng.random() - 1.0)
        with self._lock:
            if self._job is not None:
                self.dropped += 1
                return
            self._job = (self._seq, t_s, minimum, pose)
            self._seq += 1
            self._wake.notify()

    def _work(self) -> None:
        while True:
            with self._lock:
                while self._job is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                assert self._job is not None
                seq, t_s, minimum, pose = self._job
            t0 = time.perf_counter()
            try:
                det = self.detector(pose, t_s)
            except Exception:  # a failed image is an image without rows, not a dead camera
                det = NO_ROWS
            ms = det.ms if not math.isnan(det.ms) else (time.perf_counter() - t0) * 1e3
            with self._lock:
                self.measured_ms.append(ms)
                self._done.append((seq, t_s, minimum, det))
                self._job = None

    def poll(self, t_s: float) -> tuple[RowImage, ...]:
        """The finished detections whose modelled minimum processing time has passed."""
        out = []
        with self._lock:
            while self._done and self._done[0][1] + self._done[0][2] <= t_s + 1e-9:
                seq, t_cap, _, det = self._done.popleft()
                out.append(_image(seq, t_s, t_s - t_cap, det))
        return tuple(out)

    def close(self) -> None:
        """Stop the worker."""
        with self._lock:
            self._closed = True
            self._wake.notify()
        self._thread.join(timeout=5.0)


def _image(seq: int, t_s: float, processing_s: float, det: Detection) -> RowImage:
    return RowImage(
        seq,
        t_s,
        processing_s,
        det.rows_found,
        det.offset_m if det.rows_found else math.nan,
        det.heading_rad if det.rows_found else math.nan,
        det.confidence,
        det.ms,
    )


def camera_rng(seed: int) -> random.Random:
    """The generator of the modelled processing times, independent of every other stream."""
    return random.Random(f"row-camera-{seed}")
