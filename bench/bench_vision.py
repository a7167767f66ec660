"""Row detection and camera rendering on one core: time per image and accuracy (issue 6).

Run: make bench  (or .venv/bin/python bench/bench_vision.py). Prints figures, asserts nothing.
The accuracy set is the tests' acceptance set: 200 rendered images of five crops (weeds, gaps,
shadows), |εδ_img| ≤ 0.2 m, |εθ_img| ≤ 0.15 rad, both driving directions. Bakker et al. (2008)
took 0.5–1.3 s per image; the issue asks ≤ 5 ms.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from rowpilot.field.io import load_field
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropField, CropParams
from rowpilot.vision.detect import RowDetector
from rowpilot.vision.evaluate import accuracy, evaluate, random_views
from rowpilot.vision.render import CameraRenderer

EXAMPLE = Path(__file__).resolve().parents[1] / "fields" / "wageningen-2008"


def _ms(fn, repeat: int) -> np.ndarray:
    out = np.empty(repeat)
    for i in range(repeat):
        t0 = time.perf_counter()
        fn(i)
        out[i] = (time.perf_counter() - t0) * 1e3
    return out


def main() -> None:
    cv2.setNumThreads(1)
    field = load_field(EXAMPLE)
    camera = CameraParams()
    t0 = time.perf_counter()
    crop = CropField.for_field(field, seed=0)
    t_crop = time.perf_counter() - t0
    t0 = time.perf_counter()
    renderer = CameraRenderer(camera, crop, seed=0)
    t_ren = time.perf_counter() - t0
    t0 = time.perf_counter()
    detector = RowDetector(camera)
    t_det = time.perf_counter() - t0
    poses = random_views(crop, camera, 100, np.random.default_rng(1))
    images = [renderer.render(p, float(i)) for i, p in enumerate(poses)]
    render = _ms(lambda i: renderer.render(poses[i % 100], float(i)), 300)
    detect = _ms(lambda i: detector(images[i % 100]), 500)
    print(f"crop of the example field:  {t_crop * 1e3:7.1f} ms ({len(crop.plants)} plants)")
    print(f"renderer set-up:            {t_ren * 1e3:7.1f} ms")
    print(f"detector set-up:            {t_det * 1e3:7.1f} ms")
    print(
        f"render one image (1 core):  p50 {np.median(render):5.2f} ms, "
        f"p95 {np.percentile(render, 95):5.2f} ms"
    )
    print(
        f"detect one image (1 core):  p50 {np.median(detect):5.2f} ms, "
        f"p95 {np.percentile(detect, 95):5.2f} ms, max {detect.max():5.2f} ms"
    )
    dense = CropField.for_field(
        field,
        CropParams(plant_size_m=(0.15, 0.25), weeds_per_m2=40.0, weed_row_clearance_m=0.0),
        seed=2,
    )
    dense_ren = CameraRenderer(camera, dense, seed=2)
    dense_images = [
        dense_ren.render(p) for p in random_views(dense, camera, 20, np.random.default_rng(2))
    ]
    dense_ms = _ms(lambda i: detector(dense_images[i % 20]), 200)
    print(
        f"detect, dense vegetation:   p50 {np.median(dense_ms):5.2f} ms, "
        f"p95 {np.percentile(dense_ms, 95):5.2f} ms (plants 15–25 cm, 40 weeds/m²)"
    )
    for label, params in (
        ("acceptance set (200)", CropParams()),
        ("weedy: 12 weeds/m² (100)", replace(CropParams(), weeds_per_m2=12.0)),
        ("gappy: 40 % missing (100)", replace(CropParams(), missing_fraction=0.4)),
    ):
        n = 200 if label.startswith("acceptance") else 100
        acc = accuracy(evaluate(field, camera, count=n, crop_params=params))
        print(
            f"{label:26s} rows found {acc.found}/{acc.images}; |offset error| median "
            f"{acc.offset_median_m * 100:.2f} cm, p95 {acc.offset_p95_m * 100:.2f} cm, max "
            f"{acc.offset_max_m * 100:.2f} cm; |heading error| median "
            f"{acc.heading_median_rad:.4f} rad, p95 {acc.heading_p95_rad:.4f} rad; "
            f"{acc.shadowed * 100:.0f} % with shadows"
        )
    bare = CameraRenderer(camera, CropField.bare_soil(field), seed=0)
    weeds = CropField.for_field(field, CropParams(missing_fraction=1.0, weeds_per_m2=10.0))
    weeds_only = CameraRenderer(camera, weeds, seed=0)
    for label, ren in (("bare soil", bare), ("weeds only, 10/m²", weeds_only)):
        found = sum(detector(ren.render(p, float(i))).rows_found for i, p in enumerate(poses))
        print(f"{label:26s} rows reported on {found} of {len(poses)} images")


if __name__ == "__main__":
    main()
