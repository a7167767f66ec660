"""The row detector's hard cases, rendered (issue 16): one scene per way real fields defeat a
detector — seedlings that barely stand out from the soil, soils of other colours, canopies
wider than the row band, sparse rows, big weeds, ground with weeds and no crop, an image of
another size — each judged found / correct / wrong / missed against the renderer's truth.

Shared by the tests (``tests/vision/test_cases.py``) and ``bench/bench_vision_cases.py``. The
scenes are made here from the simulator's crop and renderer; no image comes from elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from rowpilot.field.model import Field
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropParams
from rowpilot.vision.detect import DetectorParams
from rowpilot.vision.evaluate import Sample, evaluate
from rowpilot.vision.render import RenderParams

#: A found row is correct within these of the truth (at the image's near border) ...
CORRECT_OFFSET_M = 0.03
CORRECT_HEADING_RAD = 0.05
#: ... and wrong beyond them: for a hoe, a wrong row is worse than none.


@dataclass(frozen=True, slots=True)
class Case:
    """One hard case.

    Attributes:
        name: what it is.
        crop: the crop's settings.
        render: the images' look.
        camera: the camera that takes the images (size, intrinsics, mounting).
        has_rows: whether the images show crop rows (False: any row reported is wrong).
        believed: the camera the detector is told of, if not that one (a wrong camera.toml).
    """

    name: str
    crop: CropParams = field(default_factory=CropParams)
    render: RenderParams = field(default_factory=RenderParams)
    camera: CameraParams = field(default_factory=CameraParams)
    has_rows: bool = True
    believed: CameraParams | None = None


def _scaled(camera: CameraParams, factor: float) -> CameraParams:
    """The same camera with an image ``factor`` times larger (the intrinsics scaled)."""
    return camera.scaled_to(round(camera.width_px * factor), round(camera.height_px * factor))


def cases() -> tuple[Case, ...]:
    """The cases, the first the sugar beet of the paper as the simulator renders it."""
    base = CropParams()
    return (
        Case("sugar beet (the paper's)"),
        Case(
            "low-contrast seedlings",
            crop=replace(base, plant_size_m=(0.03, 0.06)),
            render=RenderParams(plant_contrast=0.35),
        ),
        Case("purple soil", render=RenderParams(soil_bgr=(112.0, 66.0, 104.0))),
        Case("pale dry soil", render=RenderParams(soil_bgr=(150.0, 168.0, 180.0))),
        Case("wide canopy", crop=replace(base, plant_size_m=(0.25, 0.40), plant_spacing_m=0.25)),
        Case("sparse rows", crop=replace(base, missing_fraction=0.6)),
        Case("big weeds", crop=replace(base, weeds_per_m2=12.0, weed_size_m=(0.10, 0.25))),
        Case(
            "weeds, no crop",
            crop=replace(base, missing_fraction=1.0, weeds_per_m2=12.0),
            has_rows=False,
        ),
        Case("another image size (1.5×)", camera=_scaled(CameraParams(), 1.5)),
        Case("camera rolled 3°, in camera.toml", camera=replace(CameraParams(), roll_deg=3.0)),
        Case(
            "camera rolled 3°, not known",
            camera=replace(CameraParams(), roll_deg=3.0),
            believed=CameraParams(),
        ),
    )


@dataclass(frozen=True, slots=True)
class Judged:
    """A case's images judged.

    Attributes:
        case: the case.
        images, found, correct, wrong, missed: counts (missed: rows in view, none reported).
        offset_median_m: median |offset error| of the correct detections.
        ms_p50: the detector's median time per image.
    """

    case: Case
    images: int
    found: int
    correct: int
    wrong: int
    missed: int
    offset_median_m: float
    ms_p50: float


def is_correct(s: Sample) -> bool:
    """A detection within :data:`CORRECT_OFFSET_M` and :data:`CORRECT_HEADING_RAD`."""
    return (
        s.detection.rows_found
        and abs(s.offset_error_m) <= CORRECT_OFFSET_M
        and abs(s.heading_error_rad) <= CORRECT_HEADING_RAD
    )


def judge(case: Case, samples: Sequence[Sample]) -> Judged:
    """Count a case's samples."""
    found = [s for s in samples if s.detection.rows_found]
    correct = [s for s in found if case.has_rows and is_correct(s)]
    errors = [abs(s.offset_error_m) for s in correct]
    return Judged(
        case,
        len(samples),
        len(found),
        len(correct),
        len(found) - len(correct),
        len(samples) - len(found) if case.has_rows else 0,
        float(np.median(errors)) if errors else math.nan,
        float(np.median([s.detection.ms for s in samples])) if samples else math.nan,
    )


def case_samples(
    fld: Field,
    case: Case,
    count: int,
    seeds: Sequence[int] = (0, 1),
    detector: DetectorParams | None = None,
) -> list[Sample]:
    """Render ``count`` images of a case and detect the rows in them."""
    return evaluate(
        fld,
        case.camera,
        count,
        seeds,
        crop_params=case.crop,
        render_params=case.render,
        detector_params=detector,
        detector_camera=case.believed,
    )


def run_case(
    fld: Field,
    case: Case,
    count: int,
    seeds: Sequence[int] = (0, 1),
    detector: DetectorParams | None = None,
) -> Judged:
    """Render ``count`` images of a case and judge what the detector makes of them."""
    return judge(case, case_samples(fld, case, count, seeds, detector))


__all__ = [
    "CORRECT_HEADING_RAD",
    "CORRECT_OFFSET_M",
    "Case",
    "Judged",
    "case_samples",
    "cases",
    "is_correct",
    "judge",
    "run_case",
]
