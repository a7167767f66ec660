"""Headland-turn benchmark (issue 13): the turns Rowpilot plans for its four-wheel-steered robot
against the paper's B-spline, and issue 13's acceptance sweep.

1. Nominal turns from a pass 0.75 m from the field edge (1.5 m working width): length, time and
   how deep past the main field the robot's contour reaches, for the paper's spline, the smooth
   turn, the turn that shifts inward before its loop and the spin turn at 0.3, 0.5 and 1.0 m/s;
   with the reference figures the paper and Fields2Cover give (the paper: 52 cm largest lateral
   error in its turns, §4.2; Fields2Cover's Dubins turn for this robot: 8.0 m long, 3.1 m deep).
2. Shallow headlands (3.6 m, 0.3 m margin): the steep turn on the spot against the one that
   backs up after braking.
3. Issue 13's field (24 m × 50 m, rows at 37°, headland boundaries skewed 8°, southern
   hemisphere, the outer passes 0.75 m from the edge) with a 0.3 m margin, driven whole with the
   ``auto`` turns at 0.3, 0.5 and 1.0 m/s on seeds 1–5, steering on the fused pose (the
   default) and on each fix (the paper's): passes worked, StopOutsideField, the turns' largest
   lateral error, largest exit error, and the true exit and in-row errors.

Run: .venv/bin/python bench/bench_turns.py  (part of make bench). Prints figures, asserts nothing.
"""

from __future__ import annotations

import itertools
import math
import time

from shapely.geometry import box

from rowpilot.events import EventKind
from rowpilot.field import build_field
from rowpilot.field.synthetic import EDGE_ROWS, make_field
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.planning import headland, route, shift_turn, turns
from rowpilot.runs.stats import stats_of
from rowpilot.vehicle.params import VehicleParams

V = VehicleParams()
SPEEDS = (0.3, 0.5, 1.0)
MAIN = box(0.0, 0.0, 24.0, 50.0)
REGION = box(-0.3, -18.3, 24.3, 68.3)
NORTH = [(-10.0, 50.0), (40.0, 50.0)]
A, START = (0.75, 47.0), (0.75, 0.0)


def _length(path) -> float:
    return sum(math.dist(p, q) for p, q in itertools.pairwise(path))


def _depth_and_room(poses_or_path, *, poses: bool) -> tuple[float, float]:
    if poses:
        px, py = route.contour_at_poses(poses_or_path, V)
    else:
        px, py = route.contour_along(poses_or_path, V)
    return float(py.max()) - 50.0, route.clearance(REGION, px, py).clearance_m


def nominal() -> None:
    print("Nominal turns from the edge pass (0.75 m from the edge, 0.3 m margin, 1.5 m width)")
    print(f"{'turn':<22}{'speed':>6}{'length m':>10}{'time s':>8}{'depth m':>9}{'room m':>8}")
    pts = headland.headland_points(A, math.pi / 2, NORTH, 1.5, "right")
    paper = headland.paper_headland_path(pts)
    depth, room = _depth_and_room(paper, poses=False)
    for v in SPEEDS:
        print(
            f"{'paper B-spline':<22}{v:>6.1f}{_length(paper):>10.2f}{_length(paper) / v:>8.1f}"
            f"{depth:>9.2f}{room:>8.2f}"
        )
    for v in SPEEDS:
        try:
            smooth = headland.smooth_headland_path(
                A, math.pi / 2, NORTH, 1.5, "right", headland.turn_limits(V, v)
            )
        except ValueError as exc:
            print(f"{'smooth':<22}{v:>6.1f}  {exc}")
            continue
        depth, room = _depth_and_room(smooth, poses=False)
        length = _length(smooth)
        print(f"{'smooth':<22}{v:>6.1f}{length:>10.2f}{length / v:>8.1f}{depth:>9.2f}{room:>8.2f}")
    for v in SPEEDS:
        st, _ = turns.best_spin_turn(A, math.pi / 2, START, NORTH, MAIN, REGION, 1.5, "right", V, v)
        depth, room = _depth_and_room(st.poses(), poses=True)
        print(
            f"{'spin (crab, on spot)':<22}{v:>6.1f}{st.length_m:>10.2f}{st.time_s(v, V):>8.1f}"
            f"{depth:>9.2f}{room:>8.2f}"
        )
    for v in SPEEDS:
        # The turn that shifts inward before its loop: the quickest shift that fits, else the
        # one with the most room (allowance subtracted to compare).
        limits = headland.turn_limits(V, v)
        built = []
        for shift in shift_turn.shifts_m(1.5):
            t = shift_turn.shift_turn(
                A, math.pi / 2, START, NORTH, 1.5, "right", V, shift, limits, v
            )
            depth, room = _depth_and_room(t.poses(), poses=True)
            built.append((room - route.TRACKING_ALLOWANCE_M["shift"], shift, t, depth, room))
        fits = [b for b in built if b[0] >= 0.0]
        _, shift, t, depth, room = (
            min(fits, key=lambda b: b[2].time_s(v, V)) if fits else max(built, key=lambda b: b[0])
        )
        name = f"shift {shift:.2f} + loop"
        print(
            f"{name:<22}{v:>6.1f}{t.length_m:>10.2f}{t.time_s(v, V):>8.1f}{depth:>9.2f}{room:>8.2f}"
        )
    print("reference: the paper's turns, up to 52 cm lateral error (§4.2);")
    print("           Fields2Cover's Dubins turn for this robot, 8.0 m long, 3.1 m deep")
    print("(depth: the contour's reach past the main field; room: clearance to field ∪ headlands")
    print(" grown by the margin, before the tracking allowance; the spin turn's room is the")
    print(" edge pass's own, 0.75 + 0.3 − 0.875 m)")


def shallow() -> None:
    print()
    print("Shallow headlands: the edge pass's turn on the spot in 3.6 m headlands, 0.3 m margin")
    print(f"{'turn':<22}{'speed':>6}{'length m':>10}{'time s':>8}{'depth m':>9}{'room m':>8}")
    region = box(-0.3, -3.9, 24.3, 53.9)
    for v in SPEEDS:
        for name, reverse in (("steep spin", False), ("backing up", True)):
            st = max(
                (
                    turns.spin_turn(
                        A,
                        math.pi / 2,
                        START,
                        NORTH,
                        MAIN,
                        1.5,
                        "right",
                        V,
                        shift,
                        v,
                        crab_angle_rad=turns.STEEP_CRAB_ANGLE_RAD,
                        approach_m=turns.STEEP_APPROACH_M,
                        reverse=reverse,
                    )
                    for shift in (0.0, 0.33, 0.66, 1.0, 1.33)
                ),
                key=lambda t: _clearance(t.poses(), region),
            )
            px, py = route.contour_at_poses(st.poses(), V)
            depth, room = float(py.max()) - 50.0, route.clearance(region, px, py).clearance_m
            print(
                f"{name + ' (' + st.kind + ')':<22}{v:>6.1f}{st.length_m:>10.2f}"
                f"{st.time_s(v, V):>8.1f}{depth:>9.2f}{room:>8.2f}"
            )
    print("(room before the tracking allowance, 0.1 m: the turn fits where room ≥ 0.1 m)")


def _clearance(poses, region) -> float:
    px, py = route.contour_at_poses(poses, V)
    return route.clearance(region, px, py).clearance_m


def _sd(values: list[float]) -> float:
    return stats_of(values)["std"]


def sweep() -> None:
    layout = EDGE_ROWS
    field = build_field(make_field(layout).with_settings(boundary_margin_m=0.3))
    print()
    print("Issue 13's field with a 0.3 m margin, auto turns, seeds 1-5, steering on the fused pose")
    print("(the default) and on each fix (--steer-on gnss, the paper's)")
    print(
        f"{'steer':>6}{'speed':>6}{'seed':>5}{'passes':>7}{'stops':>6}{'types':>12}"
        f"{'max lat':>8}{'true':>6}{'max exit':>9}{'>2cm':>5}{'true exit sd':>13}"
        f"{'max':>6}{'in-row true sd':>15}{'wall s':>7}"
    )
    for steer, v in itertools.product(("fused", "gnss"), SPEEDS):
        all_true: list[float] = []
        for seed in range(1, 6):
            t0 = time.perf_counter()
            cfg = SimConfig(seed=seed, speed_mps=v, first_turn="right", steer_on=steer)
            res = Simulation(field, cfg).run()
            wall = time.perf_counter() - t0
            r = build_report(res)
            kinds = sorted(
                {str(e.data["generator"]) for e in res.events if e.kind is EventKind.HEADLAND_PATH}
            )
            tt = r["turns"]
            lat = max(t["max_lateral_error_cm"] for t in tt)
            true = max(t["true_max_lateral_error_cm"] for t in tt)
            exits = [abs(t["exit_lateral_error_cm"] or 0.0) for t in tt]
            true_exits = [
                math.nan if (e := t["true_exit_lateral_error_cm"]) is None else e for t in tt
            ]
            all_true += true_exits
            s = res.samples
            in_row = [
                s.true_lateral_error[i] * 100.0
                for i in range(len(s))
                if s.act_in_mid_field[i] and s.behaviour[i] == "FollowPath"
            ]
            print(
                f"{steer:>6}{v:>6.1f}{seed:>5}{r['passes_completed']:>7}"
                f"{len(r['stop_outside_field_events']):>6}{','.join(kinds):>12}"
                f"{lat:>8.2f}{true:>6.2f}{max(exits):>9.2f}{sum(e > 2.0 for e in exits):>5}"
                f"{_sd(true_exits):>13.2f}{max(abs(e) for e in true_exits):>6.2f}"
                f"{_sd(in_row):>15.2f}{wall:>7.1f}"
            )
        print(f"{'':>17}true exit error sd over the five seeds' turns: {_sd(all_true):.2f} cm")
    print("(cm; max lat: the turns' largest measured lateral error, true: the simulator's truth;")
    print(" exit: the measured error where the hoe leaves the headland, averaged over 0.6 m of")
    print(" travel; in-row: the hoe's true error on the passes)")


if __name__ == "__main__":
    nominal()
    shallow()
    sweep()
