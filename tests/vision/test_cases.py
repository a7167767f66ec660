"""The detector on its hard cases (``vision/cases.py``, issue 16): rendered scenes of the ways
real fields defeat a detector, each judged against the renderer's truth. The figures asserted
are those measured on these very images (``bench/bench_vision_cases.py`` prints them for more);
the detector must never report a wrong row on any of them."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowpilot.field.io import load_field
from rowpilot.vision.appearance import faded, leaf_layouts
from rowpilot.vision.cases import CORRECT_OFFSET_M, cases, run_case
from rowpilot.vision.crop import CropField
from rowpilot.vision.detect import DetectorParams

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
CASES = {c.name: c for c in cases()}
#: Found of 20 images (seeds 0 and 1), at least: what the detector does on them now.
AT_LEAST = {
    "sugar beet (the paper's)": 20,
    "low-contrast seedlings": 19,
    "purple soil": 20,
    "pale dry soil": 20,
    "wide canopy": 20,
    "sparse rows": 18,
    "big weeds": 19,
    "another image size (1.5×)": 20,
    "camera rolled 3°, in camera.toml": 20,
}


@pytest.fixture(scope="module")
def field():  # type: ignore[no-untyped-def]
    return load_field(EXAMPLE)


@pytest.mark.parametrize("name", list(AT_LEAST))
def test_the_rows_are_found_on_each_hard_case_and_never_wrong(field, name):
    j = run_case(field, CASES[name], 20)
    assert j.wrong == 0, f"{name}: {j.wrong} wrong rows"
    assert j.found >= AT_LEAST[name], f"{name}: {j.found} of {j.images} found"
    assert j.offset_median_m < CORRECT_OFFSET_M / 3


def test_weeds_without_a_crop_give_no_rows(field):
    j = run_case(field, CASES["weeds, no crop"], 30, seeds=(0, 1, 2))
    assert j.found == 0


@pytest.mark.parametrize(
    ("name", "params", "at_most"),
    [
        # the fixed thresholds of before (no floor from the image's soil): seedlings that
        # barely stand out are not seen
        ("low-contrast seedlings", DetectorParams(low_exg_floor=0.15, low_min_contrast=0.15), 0),
    ],
)
def test_what_the_fixed_thresholds_missed(field, name, params, at_most):
    """The case that showed the problem, kept: the old settings miss it."""
    assert run_case(field, CASES[name], 20, detector=params).found <= at_most


def test_faded_plants_move_towards_the_soil_colour(field):
    import numpy as np

    crop = CropField.for_field(field, seed=0)
    layouts = leaf_layouts(np.random.default_rng(0), crop)
    soil = (68.0, 92.0, 122.0)
    assert faded(layouts, soil, 1.0) is layouts
    half = faded(layouts, soil, 0.5)
    leaf = layouts.color[0, 2].astype(float)
    assert half.color[0, 2] == pytest.approx((leaf + np.array(soil)) / 2, abs=1.0)
    assert faded(layouts, soil, 0.0).color[0, 2] == pytest.approx(soil, abs=0.5)


def test_an_unknown_roll_shifts_every_offset_by_the_height_times_the_roll(field):
    """A camera rolled 3° that the detector takes for level: each row found, each offset off by
    the same 4–6 cm (0.9 m × tan 3° ≈ 4.7 cm, more towards the far border), the heading not:
    a roll must be known (camera.toml's ``roll_deg``) or estimated, not left to the detector."""
    import numpy as np

    from rowpilot.vision.evaluate import evaluate

    case = CASES["camera rolled 3°, not known"]
    samples = evaluate(
        field,
        case.camera,
        20,
        (0, 1),
        crop_params=case.crop,
        render_params=case.render,
        detector_camera=case.believed,
    )
    assert all(s.detection.rows_found for s in samples)
    offsets = np.array([s.offset_error_m for s in samples])
    assert offsets.min() > 0.04 and offsets.max() < 0.06, offsets
    assert np.abs([s.heading_error_rad for s in samples]).max() < 0.01
