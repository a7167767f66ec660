"""The row detector on its hard cases (issue 16, ``vision/cases.py``): per case the images
rendered, rows found, correct (within 3 cm and 0.05 rad of the truth), wrong, missed, the
median |offset error| of the correct ones and the detector's median time per image on one core.

Run: make bench  (or .venv/bin/python bench/bench_vision_cases.py [--count N]). Prints figures,
asserts nothing; ``--old`` also runs the fixed thresholds of before (exg floor and contrast
0.15, no lower floor from the image's soil) for comparison.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from rowpilot.field.io import load_field
from rowpilot.vision.cases import case_samples, cases, is_correct, judge
from rowpilot.vision.detect import DetectorParams

EXAMPLE = Path(__file__).resolve().parents[1] / "fields" / "wageningen-2008"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=60, help="images per case (default 60)")
    ap.add_argument("--old", action="store_true", help="also the fixed thresholds of before")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    field = load_field(EXAMPLE)
    settings = [("adaptive", None)]
    if args.old:
        fixed = DetectorParams(low_exg_floor=0.15, low_min_contrast=0.15)
        settings.append(("fixed 0.15", fixed))
    print(f"{args.count} images per case, crop seeds 0–2, one core")
    print(f"{'case':34s} {'detector':10s} found correct wrong missed  median err  ms p50")
    t0 = time.perf_counter()
    pooled = []  # (confidence, |offset error|, correct) of the detector of now, geometry known
    for case in cases():
        for label, params in settings:
            samples = case_samples(field, case, args.count, (0, 1, 2), params)
            j = judge(case, samples)
            if params is None and case.believed is None:
                pooled += [
                    (s.detection.confidence, abs(s.offset_error_m), case.has_rows and is_correct(s))
                    for s in samples
                    if s.detection.rows_found
                ]
            err = f"{j.offset_median_m * 100:5.2f} cm" if j.correct else "    —   "
            print(
                f"{case.name:34s} {label:10s} {j.found:5d} {j.correct:7d} {j.wrong:5d} "
                f"{j.missed:6d}  {err}  {j.ms_p50:6.2f}"
            )
    print(f"({time.perf_counter() - t0:.0f} s)")
    # What the confidence means: the rows reported, by confidence, over every case whose camera
    # the detector knows (a wrong camera.toml is the calibration's to fix, not the detector's).
    print("\nconfidence   found  wrong  |offset error| p50   p95")
    for lo, hi in ((0.3, 0.5), (0.5, 0.7), (0.7, 0.9), (0.9, 1.01)):
        sel = [(e, ok) for c, e, ok in pooled if lo <= c < hi]
        if not sel:
            print(f"{lo:.1f}–{min(hi, 1.0):.1f}     {0:5d}")
            continue
        errs = np.array([e for e, _ in sel])
        wrong = sum(not ok for _, ok in sel)
        print(
            f"{lo:.1f}–{min(hi, 1.0):.1f}     {len(sel):5d}  {wrong:5d}   "
            f"{np.median(errs) * 100:5.2f} cm  {np.percentile(errs, 95) * 100:5.2f} cm"
        )


if __name__ == "__main__":
    main()
