"""Issue 13's acceptance in the simulator: a field surveyed as the paper did (the outer passes
0.75 m from the field edge) with a 0.3 m boundary margin is worked whole at 0.3–1.0 m/s, its
turns planned for the four-wheel-steered platform; the paper's and the smooth turn do not fit."""

from __future__ import annotations

import functools
from typing import Any

import pytest

from rowpilot.behaviours.tracking import SteerOn
from rowpilot.events import EventKind
from rowpilot.field import Field, build_field
from rowpilot.field.synthetic import EDGE_ROWS, make_field
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, SimResult, Simulation
from rowpilot.runs.stats import stats_of

# 24 m × 50 m, rows at 37°, headland boundaries skewed 8°, southern hemisphere, the first row
# the middle of the first three-row bed: 16 passes, the outer ones 0.75 m from the edge.
LAYOUT = EDGE_ROWS


@functools.cache
def _field() -> Field:
    return build_field(make_field(LAYOUT).with_settings(boundary_margin_m=0.3))


@pytest.fixture(scope="module")
def field() -> Field:
    return _field()


@functools.cache
def _run(speed: float, steer_on: SteerOn = "fused") -> tuple[SimResult, dict[str, Any]]:
    cfg = SimConfig(seed=1, speed_mps=speed, first_turn="right", steer_on=steer_on)
    result = Simulation(_field(), cfg).run()
    return result, build_report(result)


@pytest.mark.parametrize("speed", [0.3, 0.5, 1.0])
def test_the_whole_field_is_worked_with_spin_turns_inside_the_margin(speed):
    result, report = _run(speed)
    assert not report["stopped_outside_field"], report["stop_outside_field_events"]
    assert report["passes_completed"] == 16 and result.mission_complete
    kinds = [e.data["generator"] for e in result.events if e.kind is EventKind.HEADLAND_PATH]
    # Beside the edge passes only the spin turn fits; between inner passes the smooth turn is
    # quicker at 1.0 m/s (23 s against 29 s), the spin turn at 0.3 and 0.5 m/s.
    assert len(kinds) == 15 and kinds[0] == kinds[-1] == "spin"
    assert set(kinds[1:-1]) == ({"smooth"} if speed == 1.0 else {"spin"})
    for turn in report["turns"]:
        assert turn["type"] in ("spin", "smooth"), turn
        assert turn["max_lateral_error_cm"] <= 15.0, turn
        # Where the hoe leaves the headland, as path following measures it (issue 13: <= 2 cm);
        # it steers on the fixes fused with the wheels (behaviours/tracking.py).
        assert abs(turn["exit_lateral_error_cm"]) <= 2.0, turn
        assert abs(turn["true_exit_lateral_error_cm"]) <= 4.0, turn


def _true_on_passes(result: SimResult) -> float:
    s = result.samples
    errors = [
        s.true_lateral_error[i]
        for i in range(len(s))
        if s.act_in_mid_field[i] and s.behaviour[i] == "FollowPath"
    ]
    return stats_of(errors)["std"]


def test_steering_on_the_fused_pose_keeps_the_hoe_nearer_the_true_path():
    # The paper steered on each fix: the receiver's epoch-to-epoch scatter reached the wheels.
    fused_result, fused = _run(0.5)
    fix_result, fix = _run(0.5, "gnss")
    assert fused["settings"]["steer_on"] == "fused" and fix["settings"]["steer_on"] == "gnss"
    assert fix["passes_completed"] == 16 and not fix["stopped_outside_field"]
    # The hoe's true error on the passes: 1.20 cm std against 1.31 cm on this seed.
    assert _true_on_passes(fused_result) < 0.95 * _true_on_passes(fix_result)
    # And in the turns: the largest error is 5.3 cm against 8.2 cm, the largest exit 0.8 cm
    # against 1.7 cm (measured to the pose each steers on).
    worst = [max(t["max_lateral_error_cm"] for t in r["turns"]) for r in (fused, fix)]
    assert worst[0] < 0.8 * worst[1]
    exits = [max(abs(t["exit_lateral_error_cm"]) for t in r["turns"]) for r in (fused, fix)]
    assert exits[0] < 0.7 * exits[1]


@pytest.mark.parametrize(("generator", "speed"), [("paper", 0.3), ("smooth", 0.5)])
def test_the_looping_turns_leave_the_margin_at_the_first_turn(field, generator, speed):
    cfg = SimConfig(seed=1, speed_mps=speed, first_turn="right", generator=generator)
    report = build_report(Simulation(field, cfg).run())
    assert report["stopped_outside_field"] and report["passes_completed"] == 1
