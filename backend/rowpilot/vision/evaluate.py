"""The detector against the truth on rendered images: the acceptance set of issue 6 (weeds,
gaps, shadows), shared by the tests and ``bench/bench_vision.py``."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rowpilot.field.model import Field
from rowpilot.geometry import Pose
from rowpilot.geometry.polygon import all_inside
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropField, CropParams
from rowpilot.vision.detect import DetectorParams, RowDetection, RowDetector
from rowpilot.vision.render import CameraRenderer, RenderParams, pose_for_view


@dataclass(frozen=True, slots=True)
class Sample:
    """One rendered image, its truth and what the detector made of it."""

    pose: Pose
    true_offset_m: float
    true_heading_rad: float
    detection: RowDetection
    render_ms: float
    shadow_fraction: float

    @property
    def offset_error_m(self) -> float:
        """Detected minus true εδ_img (NaN without a detection)."""
        return self.detection.offset_m - self.true_offset_m

    @property
    def heading_error_rad(self) -> float:
        """Detected minus true εθ_img (NaN without a detection)."""
        return self.detection.heading_rad - self.true_heading_rad


@dataclass(frozen=True, slots=True)
class Accuracy:
    """Figures over a set of samples (errors over the images with rows found)."""

    images: int
    found: int
    offset_median_m: float
    offset_p95_m: float
    offset_max_m: float
    heading_median_rad: float
    heading_p95_rad: float
    detect_ms_p50: float
    detect_ms_p95: float
    render_ms_p50: float
    shadowed: float  # share of images with at least 5 % of the picture in shadow


def random_views(
    crop: CropField,
    camera: CameraParams,
    count: int,
    rng: np.random.Generator,
    max_offset_m: float = 0.2,
    max_heading_rad: float = 0.15,
) -> list[Pose]:
    """Poses looking along random rows in both directions, |εδ_img| ≤ ``max_offset_m`` and
    |εθ_img| ≤ ``max_heading_rad`` (uniform), with the whole footprint on the main field."""
    ring = [(float(x), float(y)) for x, y in np.asarray(crop.main.exterior.coords)[:-1]]
    fp = camera.footprint()
    out: list[Pose] = []
    for _ in range(200 * count):
        if len(out) == count:
            break
        k = int(rng.integers(len(crop.rows)))
        s = float(rng.uniform(0.0, crop.rows[k].length_m))
        pose = pose_for_view(
            crop,
            camera,
            k,
            s,
            float(rng.uniform(-max_offset_m, max_offset_m)),
            float(rng.uniform(-max_heading_rad, max_heading_rad)),
            reverse=bool(rng.uniform() < 0.5),
        )
        if all_inside(pose.transform_all(fp), [ring]):
            out.append(pose)
    return out


def evaluate(
    fld: Field,
    camera: CameraParams,
    count: int = 200,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    crop_params: CropParams | None = None,
    render_params: RenderParams | None = None,
    detector_params: DetectorParams | None = None,
    detector_camera: CameraParams | None = None,
) -> list[Sample]:
    """Render ``count`` images spread over crops of several seeds and detect the rows (with
    ``detector_camera``, the camera the detector believes in, if not the one that took them)."""
    detector = RowDetector(detector_camera or camera, detector_params)
    samples: list[Sample] = []
    per_seed = [count // len(seeds) + (i < count % len(seeds)) for i in range(len(seeds))]
    for seed, n in zip(seeds, per_seed, strict=True):
        crop = CropField.for_field(fld, crop_params or CropParams(), seed=seed)
        renderer = CameraRenderer(camera, crop, seed=seed, params=render_params)
        rng = np.random.default_rng([seed, 0xACCE])
        for i, pose in enumerate(random_views(crop, camera, n, rng)):
            t0 = time.perf_counter()
            image, info = renderer.render_with_info(pose, t_s=float(i))
            render_ms = (time.perf_counter() - t0) * 1e3
            true_offset, true_heading = renderer.render_truth(pose)
            samples.append(
                Sample(
                    pose,
                    true_offset,
                    true_heading,
                    detector(image),
                    render_ms,
                    info.shadow_fraction,
                )
            )
    return samples


def accuracy(samples: Sequence[Sample]) -> Accuracy:
    """The acceptance figures of a set of samples."""
    found = [s for s in samples if s.detection.rows_found]
    off = np.abs([s.offset_error_m for s in found]) if found else np.array([math.nan])
    head = np.abs([s.heading_error_rad for s in found]) if found else np.array([math.nan])
    ms = np.array([s.detection.ms for s in samples])
    return Accuracy(
        images=len(samples),
        found=len(found),
        offset_median_m=float(np.median(off)),
        offset_p95_m=float(np.percentile(off, 95)),
        offset_max_m=float(off.max()),
        heading_median_rad=float(np.median(head)),
        heading_p95_rad=float(np.percentile(head, 95)),
        detect_ms_p50=float(np.median(ms)),
        detect_ms_p95=float(np.percentile(ms, 95)),
        render_ms_p50=float(np.median([s.render_ms for s in samples])),
        shadowed=float(np.mean([s.shadow_fraction >= 0.05 for s in samples])),
    )
