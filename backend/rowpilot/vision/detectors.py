"""The row camera's detectors for the simulator (``sensors.row_camera.Detector``): what the
camera sees of the simulated crop from a pose.

* ``real``: the image is rendered (``render``) and the rows are detected in it (``detect``) —
  the pipeline a real camera feeds;
* ``geometric``: the truth of the pose (``views.row_truth``, the renderer's own definition of
  εδ_img and εθ_img) plus Gaussian noise — a fast stand-in for tests, which sees no rows where
  no row crosses the image's near border, as the real detector.
"""

from __future__ import annotations

import importlib.util
import math
import random
from typing import TYPE_CHECKING

from rowpilot.geometry import Pose
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.row_camera import NO_ROWS, Detection, Detector, RowCameraParams, Vision
from rowpilot.vision.crop import CropField
from rowpilot.vision.views import row_truth

if TYPE_CHECKING:
    from rowpilot.vision.mounting import OnlineMounting


def geometric_detector(
    camera: CameraParams, crop: CropField, params: RowCameraParams, rng: random.Random
) -> Detector:
    """The fast stand-in: the truth (:func:`~rowpilot.vision.views.row_truth`) plus Gaussian
    noise; no rows where the truth has none."""

    def detect(pose: Pose, t_s: float) -> Detection:
        offset, heading = row_truth(crop, camera, pose)
        if not (math.isfinite(offset) and math.isfinite(heading)):
            return NO_ROWS
        return Detection(
            True,
            float(offset) + rng.gauss(0.0, params.offset_sigma_m),
            float(heading) + rng.gauss(0.0, params.heading_sigma_rad),
            1.0,
        )

    return detect


def real_detector(
    camera: CameraParams,
    crop: CropField,
    seed: int,
    *,
    believed: CameraParams | None = None,
    mounting: OnlineMounting | None = None,
) -> Detector:
    """Render the camera's image of the simulated crop and detect the rows in it.

    ``camera`` is how the camera really is (the renderer's); the detector looks through
    ``believed`` (its camera.toml; default: the same), or through what ``mounting`` has refined
    it to, as soon as it adopts an estimate.
    """
    # Imported here: OpenCV and the renderer are only needed when this pipeline runs.
    from rowpilot.vision.detect import DetectorParams, RowDetector
    from rowpilot.vision.render import CameraRenderer

    renderer = CameraRenderer(camera, crop, seed)
    # The detector's comb is the crop's row spacing (the field's ``row_spacing_m``).
    params = DetectorParams(row_spacing_m=crop.params.row_spacing_m)
    looking = believed or camera
    detector = RowDetector(looking, params)

    def detect(pose: Pose, t_s: float) -> Detection:
        nonlocal looking, detector
        image = renderer.render(pose, t_s)
        if mounting is not None and mounting.camera != looking:
            looking = mounting.camera
            detector = RowDetector(looking, params)
        d = detector(image)
        if mounting is not None:
            mounting.offer(image, bool(d.rows_found), float(d.confidence))
        return Detection(
            bool(d.rows_found),
            float(d.offset_m),
            float(d.heading_rad),
            float(d.confidence),
            float(d.ms),
        )

    return detect


def make_detector(
    vision: Vision,
    camera: CameraParams,
    crop: CropField,
    params: RowCameraParams,
    seed: int,
    mounting: OnlineMounting | None = None,
) -> Detector:
    """The detector of a vision mode, its randomness seeded from ``seed`` (the real one with
    the online refinement of its mounting, if given)."""
    if vision == "geometric":
        return geometric_detector(camera, crop, params, random.Random(f"row-detector-{seed}"))
    return real_detector(camera, crop, seed, mounting=mounting)


def vision_available() -> bool:
    """Whether the real render-and-detect pipeline is installed."""
    try:
        return all(
            importlib.util.find_spec(m) is not None
            for m in ("rowpilot.vision.detect", "rowpilot.vision.render", "cv2")
        )
    except ImportError:
        return False


__all__ = ["geometric_detector", "make_detector", "real_detector", "vision_available"]
