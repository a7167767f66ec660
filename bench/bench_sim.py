"""Simulator real-time factor: simulated seconds per wall second on the example field.

Run: make bench  (or .venv/bin/python bench/bench_sim.py). Prints figures, asserts nothing.
"Whole field" is six passes and five headland turns (auto: turns on the spot beside the edge
passes); "one pass" has no turn; paper and smooth turns are timed on a wider field.
The protocol paths (``--gnss-nmea``: NMEA bytes and back; ``--can``: python-can's virtual bus)
are measured on one pass, three runs each (``--can`` costs: the virtual bus deep-copies every
frame for every node on the channel). ``--quick`` runs only those.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from rowpilot.field import build_field
from rowpilot.field.io import load_field
from rowpilot.field.model import Field
from rowpilot.field.synthetic import FieldLayout, make_field
from rowpilot.headless.simulation import SimConfig, Simulation

EXAMPLE = Path(__file__).resolve().parents[1] / "fields" / "wageningen-2008"


def rtf(
    config: SimConfig, repeat: int = 5, field: Field | None = None
) -> tuple[float, float, float]:
    """Best and median real-time factor over ``repeat`` runs on ``field`` (default: the example
    field) (noise on a shared machine only slows a run down, so the best is the figure of the
    code) and the simulated seconds."""
    field = field or load_field(EXAMPLE)
    factors = []
    sim_s = 0.0
    for _ in range(repeat):
        sim = Simulation(field, config)
        t0 = time.perf_counter()
        result = sim.run()
        wall = time.perf_counter() - t0
        sim_s = result.sim_time_s
        factors.append(sim_s / wall)
    return max(factors), statistics.median(factors), sim_s


def main() -> None:
    import sys

    for label, cfg in (
        ("one pass, direct         ", SimConfig(seed=0, passes=1)),
        ("one pass, --gnss-nmea    ", SimConfig(seed=0, passes=1, gnss_nmea=True)),
        ("one pass, --can          ", SimConfig(seed=0, passes=1, can=True)),
        ("one pass, both           ", SimConfig(seed=0, passes=1, can=True, gnss_nmea=True)),
        ("one pass, 5° slope       ", SimConfig(seed=0, passes=1, slope_deg=5.0)),
    ):
        best, median, sim_s = rtf(cfg, repeat=3)
        print(
            f"{label}: best {best:5.0f}x, median {median:5.0f}x real time "
            f"({sim_s:7.1f} simulated s)"
        )
    if "--quick" in sys.argv:
        return
    for label, field, cfg in (
        ("one pass, no turn        ", None, SimConfig(seed=0, passes=1)),
        ("whole field, auto turns  ", None, SimConfig(seed=0)),
        ("whole field, 20 Hz GNSS  ", None, SimConfig(seed=0, gnss=_gnss20())),
        ("whole field at 1.0 m/s   ", None, SimConfig(seed=0, speed_mps=1.0)),
        # The example field's edge passes leave no room for loops: these on a wider field.
        ("roomy field, paper turns ", _roomy(), SimConfig(seed=0, generator="paper")),
        ("roomy field, smooth turns", _roomy(), SimConfig(seed=0, generator="smooth")),
    ):
        best, median, sim_s = rtf(cfg, field=field)
        print(
            f"{label}: best {best:5.0f}x, median {median:5.0f}x real time "
            f"({sim_s:7.1f} simulated s)"
        )


def _roomy() -> Field:
    """The example field's layout 11.5 m wide, 2 m beside the edge passes: room for loops."""
    return build_field(make_field(FieldLayout(width_m=11.5, first_row_offset_m=2.0), "roomy"))


def _gnss20():
    from rowpilot.sensors.gnss_sim import default_gnss

    return default_gnss(rate_hz=20.0)


if __name__ == "__main__":
    main()
