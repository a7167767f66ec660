"""Field-model benchmark: load, check and plan the example field, and frame transforms.

Run: make bench  (or .venv/bin/python bench/bench_field.py). Prints figures, asserts nothing.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from rowpilot.field.io import load_field
from rowpilot.planning import plan_passes

EXAMPLE = Path(__file__).resolve().parents[1] / "fields" / "wageningen-2008"


def best_of(fn, repeat: int = 7, number: int = 20) -> float:
    """Best mean seconds per call over ``repeat`` rounds of ``number`` calls."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main() -> None:
    field = load_field(EXAMPLE)
    t_load = best_of(lambda: load_field(EXAMPLE))
    t_plan = best_of(lambda: plan_passes(field))
    rng = np.random.default_rng(0)
    lat = 51.98 + rng.uniform(-0.01, 0.01, 100_000)
    lon = 5.66 + rng.uniform(-0.01, 0.01, 100_000)
    t_fwd = best_of(lambda: field.frame.to_local(lat, lon), number=3)
    x, y = field.frame.to_local(lat, lon)
    t_inv = best_of(lambda: field.frame.to_wgs84(x, y), number=3)
    print(f"load + check example field: {t_load * 1e3:8.2f} ms")
    print(f"plan passes (6 passes):     {t_plan * 1e3:8.2f} ms")
    print(f"WGS84 -> field, 1e5 points: {t_fwd * 1e3:8.2f} ms")
    print(f"field -> WGS84, 1e5 points: {t_inv * 1e3:8.2f} ms")


if __name__ == "__main__":
    main()
