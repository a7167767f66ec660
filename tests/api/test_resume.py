"""An interrupted run resumes where it stopped (``runs/resume.py``, ``Commands.resume_stored``):
the live loop drives the example field on the embedded simulator into a real SQLite store; the
loop is dropped mid-pass and mid-turn as a killed server's would be (no end stored, the store
marks the run interrupted at the next start); a new loop on a new simulator takes the run up
from its last stored sample and drives it to its end; the coverage made from the samples of
both has no gap over 5 cm at the join."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rowpilot.api import reads
from rowpilot.events import EventKind
from rowpilot.field.geojson import to_geojson
from rowpilot.field.io import load_field
from rowpilot.live import ControlLoop
from rowpilot.planning.mission import Mission
from rowpilot.runs.coverage import Hoe
from rowpilot.runs.resume import ResumeError, resume_point
from rowpilot.runs.store import RunStore, RunWriter
from rowpilot.vehicle.hitch import HITCH_DOWN_TOLERANCE_M
from rowpilot.vehicle.params import VehicleParams

from .test_missions import _simulator

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
SPEED = 0.8
SETTINGS = {"first_turn": "right", "passes": 2, "speed_mps": SPEED, "mission": "gps"}


def _drive(loop: ControlLoop, until, max_ticks: int = 4000) -> None:
    for _ in range(max_ticks):
        loop.heartbeat()
        loop.tick()
        if until():
            return
    raise AssertionError("the condition never came")


def _interrupt_and_resume(tmp_path, interrupted_when):
    """Drive a 2-pass run until ``interrupted_when(loop)``, drop the loop as a kill would, mark
    the run interrupted as the next server start does, resume it on a new loop and drive it to
    its end. Returns the store's path, the run, and the samples' time at the interruption."""
    field = load_field(EXAMPLE)
    db = tmp_path / "runs.sqlite"
    store, writer = RunStore(db), RunWriter(db)
    field_id = store.add_field(field.definition.name, to_geojson(field.definition))
    run_id = store.create_run(field_id, SETTINGS, 1.78e9)
    first = ControlLoop(field, robot_factory=_simulator, store=store, writer=writer)
    first.start_run(run_id, field_id, field, "right", SPEED, 2)
    _drive(first, lambda: interrupted_when(first))
    writer.flush(10.0)
    first.robot.close()  # killed: nothing more is stored, the run's end neither
    assert store.get_run(run_id)["status"] == "running"
    assert store.interrupt_active_runs() == [run_id]
    run = store.get_run(run_id)
    t_cut = run["t_last"]
    count = Mission.for_run(field, "right", 2).pass_count
    point = resume_point(
        run_id, count, store.samples(run_id), store.events(run_id, kinds=["headland_path"])
    )
    second = ControlLoop(field, robot_factory=_simulator, store=store, writer=writer)
    try:
        store.reopen_run(run_id)
        second.resume_stored(run_id, field_id, field, SETTINGS, point, 1.0)
        _drive(second, lambda: second.run is None, max_ticks=3000)
        writer.flush(10.0)
    finally:
        second.stop()
        writer.close()
    assert store.get_run(run_id)["status"] == "completed"
    store.close()
    return db, run_id, t_cut, point


def _worked_hoe(rows):
    hoe = Hoe.of(VehicleParams(), 1.5)
    below = VehicleParams().hitch_min_m + HITCH_DOWN_TOLERANCE_M
    return [
        (r["t"], hoe.at(r["true_x"], r["true_y"], r["true_heading"]))
        for r in rows
        if r["hitch_m"] is not None and r["hitch_m"] <= below and r["true_x"] is not None
    ]


def test_a_run_killed_mid_pass_resumes_at_the_point_it_stopped_and_leaves_no_gap(tmp_path):
    db, run_id, t_cut, point = _interrupt_and_resume(
        tmp_path, lambda loop: loop.run is not None and loop.robot.now() > 30.0
    )
    assert point.pass_index == 0 and point.passes_done == 0 and point.entered
    store = RunStore(db)
    rows = store.samples(run_id)
    events = store.events(run_id)
    store.close()
    ts = [r["t"] for r in rows]
    assert ts == sorted(ts), "the resumed samples go on after the stored ones"
    resumed = [e for e in events if (e["data"] or {}).get("resumed")]
    assert len(resumed) == 1 and resumed[0]["t"] > t_cut
    # The hoe works on from where it stopped: the first worked point after the join within
    # 10 cm of the last before it (the simulator's truth: where the ground was worked).
    worked = _worked_hoe(rows)
    before = [p for t, p in worked if t <= t_cut][-1]
    after = next(p for t, p in worked if t > t_cut)
    join = math.dist(before, after)
    assert join < 0.10, f"the hoe resumed {join * 100:.1f} cm from where it stopped"
    cov = json.loads(reads.run_coverage(str(db), run_id))
    assert cov["true"]["fraction"] >= 0.98 and cov["fraction"] >= 0.98
    # Neither what was weeded (the truth) nor the record (the GNSS-measured poses) has a gap.
    for figs in (cov, cov["true"]):
        assert figs["gaps"]["features"] == [], [g["properties"] for g in figs["gaps"]["features"]]


def test_a_run_killed_in_its_turn_takes_the_turn_up_again(tmp_path):
    def in_turn(loop):
        run = loop.run
        return run is not None and run.mission.turning and loop.navigator.follow_headland.path

    db, run_id, _, point = _interrupt_and_resume(tmp_path, in_turn)
    assert point.turning and point.turn_a is not None and point.turn_heading is not None
    store = RunStore(db)
    turns = store.events(run_id, kinds=[EventKind.HEADLAND_PATH.value])
    store.close()
    # The turn generated again from its point a and heading is the turn it was in.
    assert len(turns) == 2
    again, before = ([c for q in t["data"]["path"] for c in q] for t in (turns[1], turns[0]))
    assert again == pytest.approx(before, abs=1e-9)
    cov = json.loads(reads.run_coverage(str(db), run_id))
    assert cov["true"]["fraction"] >= 0.98 and cov["true"]["gaps"]["features"] == []


def test_a_run_without_work_left_or_without_a_cursor_is_refused_by_name():
    done = [{"t": 1.0, "pass_index": 1, "passes_done": 2, "pass_entered": False}]
    with pytest.raises(ResumeError, match="run 4 has no work left: all 2 passes are done"):
        resume_point(4, 2, done, [])
    old = [{"t": 1.0, "pass_index": 0, "passes_done": None}]
    with pytest.raises(ResumeError, match="run 4 stored no mission cursor"):
        resume_point(4, 2, old, [])
    turning = [{"t": 9.0, "pass_index": 0, "passes_done": 1, "pass_entered": False}]
    with pytest.raises(ResumeError, match="stopped in the turn after pass 1"):
        resume_point(4, 2, turning, [])


def test_a_run_finishing_a_field_begins_at_the_pass_asked_with_the_robot_at_its_start(tmp_path):
    field = load_field(EXAMPLE)
    db = tmp_path / "runs.sqlite"
    store, writer = RunStore(db), RunWriter(db)
    field_id = store.add_field(field.definition.name, to_geojson(field.definition))
    run_id = store.create_run(field_id, SETTINGS, 1.78e9)
    loop = ControlLoop(field, robot_factory=_simulator, store=store, writer=writer)
    try:
        run = loop.start_run(run_id, field_id, field, "right", SPEED, 6, first_pass=2)
        assert (run.mission.current, run.mission.completed) == (2, 2)
        start = run.mission.start_pose(VehicleParams(), k=2)
        pose = loop.robot.truth()
        assert math.hypot(pose.x - start.x, pose.y - start.y) < 1e-6
        _drive(loop, lambda: loop.robot.speed_mps > 0.5)
        assert loop.run is not None and loop.run.mission.current == 2
    finally:
        loop.stop()
        writer.close()
        store.close()
