"""Field-model benchmark: load, check and plan the example field, frame transforms, and a field
derived from a boundary alone (what the console's editor asks for at every preview): a
rectangle, and a 300 m × 400 m boundary with two ponds, worked in cells.

Run: make bench  (or .venv/bin/python bench/bench_field.py). Prints figures, asserts nothing.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from rowpilot.field import build_field
from rowpilot.field.derive import DeriveOptions, derive_field
from rowpilot.field.errors import Where
from rowpilot.field.io import load_field
from rowpilot.field.model import FieldDefinition, Ring
from rowpilot.geometry import FieldFrame
from rowpilot.planning import plan_passes
from rowpilot.planning.route import turn_room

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


def _boundary(xy, zones=()) -> FieldDefinition:
    frame = FieldFrame(52.52, 5.70)

    def ring(points) -> Ring:
        return Ring(tuple(frame.point_to_wgs84(x, y) for x, y in points), Where("bench"))

    return FieldDefinition("bench", ring(xy), (), (), no_go=tuple(ring(z) for z in zones))


def _circle(cx: float, cy: float, r: float) -> list[tuple[float, float]]:
    return [(cx + r * np.cos(a), cy + r * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 24, False)]


def derived_figures() -> None:
    """Derive, check and plan: the cost of one preview in the console's editor."""
    opts = DeriveOptions(12.0, 0.0, turn_room)
    cases = {
        "rectangle 24 m x 60 m": _boundary([(0, 0), (24, 0), (24, 60), (0, 60)]),
        "300 m x 400 m, two ponds": _boundary(
            [(0, 0), (300, 0), (300, 400), (0, 400)],
            [_circle(100, 150, 6), _circle(200, 280, 10)],
        ),
    }
    for name, defn in cases.items():
        plan = plan_passes(build_field(derive_field(defn, opts)))
        t = best_of(lambda d=defn: plan_passes(build_field(derive_field(d, opts))), 3, 3)
        cells = len(plan.cells) if plan.in_cells else 1
        print(
            f"derive + check + plan, {name}: {t * 1e3:8.1f} ms "
            f"({len(plan.passes)} passes, {cells} cells)"
        )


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
    derived_figures()


if __name__ == "__main__":
    main()
