"""The row camera's mounting refined while the robot works (issue 16): the images the detector
sees are calibrated from now and then (``vision/calibrate.py``), and where two calibrations
in a row agree, their mean replaces the camera the detector looks through.

Every ``stride``-th image with rows found at ``min_confidence`` or more is kept, ``keep`` of them
(so they come from several places along the rows); when ``keep`` are in hand they are calibrated,
starting from the camera in use, with the tilt searched ``tilt_span_deg`` either side of it, and
the next ``keep`` are gathered afresh. Where an estimate agrees with the one before within
``agree_tilt_deg``, ``agree_roll_deg`` and ``agree_height_m``, the mean of the two is taken,
unless it lies further than ``max_shift_*`` from the camera the robot was given (a camera
knocked that far is a mechanic's job, not the estimator's): one unlucky set of images moves
nothing. What it found is kept for
telemetry (:meth:`OnlineMounting.state`).

The calibration takes about a second of CPU: ``threaded`` runs it on a worker thread of its own
(the live server, so the camera's detections keep coming), otherwise inline, where the same
images give the same estimates (the headless simulation, the tests).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.calibrate import Calibration, CalibrationError, calibrate


@dataclass(frozen=True, slots=True)
class MountingParams:
    """When the mounting is re-estimated and when an estimate is taken.

    Attributes:
        keep: images per calibration.
        stride: one image kept in this many with rows found.
        min_confidence: the least detection confidence of an image kept.
        tilt_span_deg: the tilt searched this far either side of the camera in use.
        agree_tilt_deg, agree_roll_deg, agree_height_m: two estimates in a row this close are
            taken (their mean).
        max_shift_tilt_deg, max_shift_roll_deg, max_shift_height_m: never further than this
            from the camera the robot was given.
    """

    keep: int = 8
    stride: int = 5
    min_confidence: float = 0.7
    tilt_span_deg: float = 3.0
    agree_tilt_deg: float = 0.5
    agree_roll_deg: float = 0.5
    agree_height_m: float = 0.015
    max_shift_tilt_deg: float = 6.0
    max_shift_roll_deg: float = 6.0
    max_shift_height_m: float = 0.25

    def __post_init__(self) -> None:
        if self.keep < 2 or self.stride < 1:
            raise ValueError("keep must be at least 2 and stride at least 1")


class OnlineMounting:
    """The camera's mounting, refined from the images the detector sees.

    Args:
        given: the camera the robot was given (its camera.toml).
        row_spacing_m: the crop's row spacing.
        params: when to re-estimate and adopt.
        threaded: calibrate on a worker thread (else inline, deterministic).
    """

    def __init__(
        self,
        given: CameraParams,
        row_spacing_m: float,
        params: MountingParams | None = None,
        *,
        threaded: bool = False,
    ) -> None:
        self.given = given
        self.row_spacing_m = row_spacing_m
        self.params = params or MountingParams()
        self.threaded = threaded
        self._lock = threading.Lock()
        self._camera = given
        self._images: list[np.ndarray] = []
        self._seen = 0
        self._busy = False
        self._last: Calibration | None = None
        self.estimates = 0
        self.adopted = 0
        self.failed = 0
        self.last_error: str | None = None

    @property
    def camera(self) -> CameraParams:
        """The camera the detector should look through now."""
        with self._lock:
            return self._camera

    def offer(self, image: np.ndarray, rows_found: bool, confidence: float) -> None:
        """An image the detector has looked at, with what it found."""
        p = self.params
        if not rows_found or not confidence >= p.min_confidence:
            return
        self._seen += 1
        if (self._seen - 1) % p.stride or self._busy:
            return
        self._images.append(image)
        if len(self._images) < p.keep:
            return
        images, self._images = self._images, []
        self._busy = True
        if self.threaded:
            threading.Thread(
                target=self._estimate, args=(images,), name="camera-mounting", daemon=True
            ).start()
        else:
            self._estimate(images)

    def _estimate(self, images: list[np.ndarray]) -> None:
        p = self.params
        try:
            start = self.camera
            cal = calibrate(images, start, self.row_spacing_m, tilt_span_deg=p.tilt_span_deg)
        except (CalibrationError, ValueError) as exc:
            with self._lock:
                self.failed += 1
                self.last_error = str(exc)
                self._busy = False
            return
        with self._lock:
            self.estimates += 1
            prev, self._last = self._last, cal
            if (
                prev is not None
                and _within(
                    prev.camera, cal.camera, p.agree_tilt_deg, p.agree_roll_deg, p.agree_height_m
                )
                and _within(
                    self.given,
                    cal.camera,
                    p.max_shift_tilt_deg,
                    p.max_shift_roll_deg,
                    p.max_shift_height_m,
                )
            ):
                a, b = prev.camera, cal.camera
                self._camera = replace(
                    start,
                    tilt_deg=round(0.5 * (a.tilt_deg + b.tilt_deg), 2),
                    roll_deg=round(0.5 * (a.roll_deg + b.roll_deg), 2),
                    height_m=round(0.5 * (a.height_m + b.height_m), 4),
                )
                self.adopted += 1
            self._busy = False

    def state(self) -> dict[str, Any]:
        """What the estimator has found, for telemetry: the mounting in use, the last estimate
        (None before the first), and how many estimates were made, taken and failed."""
        with self._lock:
            cam, last = self._camera, self._last
            return {
                "tilt_deg": cam.tilt_deg,
                "roll_deg": cam.roll_deg,
                "height_m": cam.height_m,
                "estimate": (
                    {
                        "tilt_deg": last.camera.tilt_deg,
                        "roll_deg": last.camera.roll_deg,
                        "height_m": last.camera.height_m,
                        "images": last.used,
                        "spacing_m": round(last.spacing_m, 5)
                        if math.isfinite(last.spacing_m)
                        else None,
                    }
                    if last is not None
                    else None
                ),
                "estimates": self.estimates,
                "adopted": self.adopted,
                "failed": self.failed,
            }


def _within(
    a: CameraParams, b: CameraParams, tilt_deg: float, roll_deg: float, height_m: float
) -> bool:
    """Whether two mountings are this close in tilt, roll and height."""
    return (
        abs(a.tilt_deg - b.tilt_deg) <= tilt_deg
        and abs(a.roll_deg - b.roll_deg) <= roll_deg
        and abs(a.height_m - b.height_m) <= height_m
    )


__all__ = ["MountingParams", "OnlineMounting"]
