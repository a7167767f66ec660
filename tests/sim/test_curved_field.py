"""A curved field driven whole on the simulated platform with the paper's GNSS noise: curved
passes followed within the straight passes' figures (lateral error σ ≤ 2 cm, §4.1), every pass
completed, no stop outside the field, and the same seed giving the same run."""

from __future__ import annotations

import pytest

from rowpilot.field import build_field
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation

from ..planning.test_curved_passes import ARC_RIGHT, S_CURVE, curved_field

#: The S: 25 m bending left, 25 m bending right at a 40 m radius; six passes 1.5 m apart, the
#: outer ones 2 m from the sides (as the straight example field), 18 m headlands at both ends.
S_FIELD = build_field(curved_field(S_CURVE))


def _assert_curved_acceptance(report: dict) -> None:
    assert not report["stopped_outside_field"]
    assert report["emergency"] == {}
    assert report["passes_completed"] == report["pass_count"]
    assert len(report["passes"]) == report["pass_count"]
    for p in report["passes"]:
        lat, head = p["lateral_error_cm"], p["heading_error_rad"]
        assert lat["std"] <= 2.0, p  # the straight passes' figure (the paper's 1.6 cm)
        assert abs(lat["mean"]) <= 0.5, p
        # The polyline's segment headings step at each vertex (1/R rad for 1 m segments):
        # the extremes run a centimetre wider than on a straight pass (≤ 6 cm there).
        assert max(-lat["min"], lat["max"]) <= 7.5, p
        assert head["std"] <= 0.015, p
        assert p["true_lateral_error_cm"]["std"] <= 2.5, p
    assert len(report["turns"]) == report["pass_count"] - 1
    for t in report["turns"]:
        assert abs(t["exit_lateral_error_cm"]) <= 2.0, t
        assert abs(t["true_exit_lateral_error_cm"]) <= 3.5, t


@pytest.fixture(scope="module")
def s_run():
    result = Simulation(S_FIELD, SimConfig(seed=3)).run()
    return result, build_report(result)


def test_the_s_field_is_driven_whole_within_the_straight_pass_figures(s_run):
    result, report = s_run
    assert report["pass_count"] == 6 and result.mission_complete
    _assert_curved_acceptance(report)
    stds = [p["lateral_error_cm"]["std"] for p in report["passes"]]
    # Measured (seed 3): 1.42–1.54 cm; the straight example field gives 1.22–1.33 cm.
    assert max(stds) <= 1.7, stds
    # (At pass 6's start the camera's view enters the main field and, on the outside of the
    # bend, leaves it again before the hoe is in: FollowHeadlandPath, its turn forgotten, leads
    # the robot onto the pass it turned to instead of standing still.)
    kinds = [e.kind.value for e in result.events]
    assert kinds.count("headland_path") == 5 and kinds.count("pass_completed") == 6
    assert "stop_outside_field" not in kinds


def test_each_turn_starts_on_the_pass_end_tangent_and_lands_on_the_next_pass(s_run):
    _, report = s_run
    for t in report["turns"]:
        # FollowHeadlandPath takes over where FollowPath left the pass: in line with it.
        assert abs(t["start_lateral_error_cm"]) <= 6.0, t
        assert abs(t["start_heading_error_rad"]) <= 0.05, t


def test_an_arc_with_the_smooth_turn_on_the_outside_of_the_bend():
    field = build_field(curved_field(ARC_RIGHT))  # radius 30 m, the passes outside it
    report = build_report(Simulation(field, SimConfig(seed=5, passes=3, generator="smooth")).run())
    _assert_curved_acceptance(report)


def test_same_seed_same_run_other_seed_other_run():
    def run(seed: int):
        return Simulation(S_FIELD, SimConfig(seed=seed, passes=2)).run().samples

    a, b, c = run(7), run(7), run(8)
    assert a.x == b.x and a.lateral_error == b.lateral_error and a.behaviour == b.behaviour
    assert a.x != c.x
