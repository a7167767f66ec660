"""Route-check benchmark (issue 13): the robot's contour swept along every pass and every
headland turn of a 100-pass field — 150 m wide, 100 m long, rows 1.5 m apart, a 0.3 m boundary
margin — as ``rowpilot field check`` and ``POST /api/runs`` run it before a start. Goal: at most
100 ms. Besides the whole check, the turns' generation alone (FollowHeadlandPath's own
functions, which the check calls) and the check with the console's swept outlines.

Run: make bench  (or .venv/bin/python bench/bench_route.py). Prints figures, asserts nothing.
"""

from __future__ import annotations

import dataclasses
import functools
import statistics
import time
from collections.abc import Callable

from rowpilot.field import build_field
from rowpilot.field.model import Field
from rowpilot.field.synthetic import FieldLayout, make_field
from rowpilot.planning import headland
from rowpilot.planning.mission import Mission
from rowpilot.planning.turn_choice import HeadlandParams, turn_after_pass
from rowpilot.route_check import check_route
from rowpilot.vehicle.params import VehicleParams

GOAL_MS = 100.0


def median_of(fn: Callable[[], object], repeat: int = 5) -> float:
    """Median seconds of ``repeat`` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def field_100_passes() -> Field:
    """150 m × 100 m, rows 1.5 m apart (the first 0.75 m from the edge), a 0.3 m margin."""
    layout = FieldLayout(width_m=150.0, length_m=100.0, working_width_m=1.5)
    return build_field(make_field(layout).with_settings(boundary_margin_m=0.3))


def turns_only(mission: Mission, generator: str, speed_mps: float) -> None:
    """The turns as the robot generates them, without the sweep (what the check calls)."""
    v = VehicleParams()
    p = HeadlandParams(generator=generator)  # type: ignore[arg-type]
    limits = headland.turn_limits(v, speed_mps)
    from rowpilot.planning.turn_choice import ideal_turn_start

    m = dataclasses.replace(mission)
    for k in range(m.pass_count - 1):
        m.current = k
        got = ideal_turn_start(m.line(k), m.boundary_ahead(), p)
        assert got is not None
        turn_after_pass(m, got[0], got[1], p, limits, v, speed_mps)


def main() -> None:
    field = field_100_passes()
    mission = Mission.for_run(field)
    fit = check_route(mission)
    print(
        f"route check field: {mission.pass_count} passes, {len(fit.stretches)} stretches; "
        f"{fit.route_line()}"
    )
    for generator in ("auto", "paper", "smooth"):
        t = median_of(functools.partial(check_route, mission, None, generator, 0.3))
        t_turns = median_of(functools.partial(turns_only, mission, generator, 0.3), 3)
        verdict = "within" if t * 1e3 <= GOAL_MS else "over"
        print(
            f"route check, {generator:>6} turns: {t * 1e3:8.1f} ms median "
            f"({verdict} the {GOAL_MS:.0f} ms goal); generating the turns alone "
            f"{t_turns * 1e3:7.1f} ms, the sweep {max(t - t_turns, 0.0) * 1e3:6.1f} ms"
        )
    t = median_of(lambda: check_route(mission, outlines=True), 3)
    print(f"route check with the swept outlines (GET /api/fields/{{id}}/route): {t * 1e3:.1f} ms")
    turns = [s for s in fit.stretches if s.kind == "turn"]
    kinds = sorted({s.turn_type or "-" for s in turns})
    print(
        f"turns: {', '.join(kinds)}; mean {statistics.mean(s.time_s for s in turns):.0f} s, "
        f"{statistics.mean(s.length_m for s in turns):.1f} m long, deepest "
        f"{max(s.depth_m or 0.0 for s in turns):.1f} m into the headland"
    )


if __name__ == "__main__":
    main()
