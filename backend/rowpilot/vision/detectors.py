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

from rowpilot.geometry import Pose
from rowpilot.sensors.camera import CameraParams
from rowpilot.sensors.row_camera import NO_ROWS, Detection, Detector, RowCameraParams, Vision
from rowpilot.vision.crop import CropField
from rowpilot.vision.views import row_truth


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


def real_detector(camera: CameraParams, crop: CropField, seed: int) -> Detector:
    """Render the camera's image of the simulated crop and detect the rows in it."""
    # Imported here: OpenCV and the renderer are only needed when this pipeline runs.
    from rowpilot.vision.detect import DetectorParams, RowDetector
    from rowpilot.vision.render import CameraRenderer

    renderer = CameraRenderer(camera, crop, seed)
    # The detector's comb is the crop's row spacing (the field's ``row_spacing_m``).
    detector = RowDetector(camera, DetectorParams(row_spacing_m=crop.params.row_spacing_m))

    def detect(pose: Pose, t_s: float) -> Detection:
        image = renderer.render(pose, t_s)
        d = detector(image)
        return Detection(
            bool(d.rows_found),
            float(d.offset_m),
            float(d.heading_rad),
            float(d.confidence),
            float(d.ms),
        )

    return detect


def make_detector(
    vision: Vision, camera: CameraParams, crop: CropField, params: RowCameraParams, seed: int
) -> Detector:
    """The detector of a vision mode, its randomness seeded from ``seed``."""
    if vision == "geometric":
        return geometric_detector(camera, crop, params, random.Random(f"row-detector-{seed}"))
    return real_detector(camera, crop, seed)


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
