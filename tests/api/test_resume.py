"""An interrupted run resumes where it stopped (``runs/resume.py``, ``Commands.resume_stored``):
the live loop drives the example field on the embedded simulator into a real SQLite store; the
loop is dropped mid-pass and mid-turn as a killed server's would be (no end stored, the store
marks the run interrupted at the next start); a new loop on a new simulator takes the run up
from its last stored sample and drives it to its end; the coverage made from the samples of
both has no gap over 5 cm at the join. A stopped run taken up with the robot elsewhere on its
pass drives (or backs up) there with the hoe raised first; off its pass it is refused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rowpilot.api import reads
from rowpilot.events import EventKind
from rowpilot.field.geojson import to_geojson
from rowpilot.field.io import load_field
from rowpilot.geometry import Pose
from rowpilot.geometry.polyline import Track
from rowpilot.live import ControlError, ControlLoop
from rowpilot.planning.mission import Mission
from rowpilot.runs.coverage import Hoe
from rowpilot.runs.resume import ResumeError, ResumePoint, plan_join, resume_point
from rowpilot.runs.store import RunStore, RunWriter
from rowpilot.vehicle.hitch import HITCH_DOWN_TOLERANCE_M
from rowpilot.vehicle.params import VehicleParams

from .conftest import Heartbeat, running_server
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


def _new_loop(tmp_path):  # type: ignore[no-untyped-def]
    """The example field in a new store with one run row, and a live loop on the simulator:
    the field, the store's path, store, writer, ids and the loop."""
    field = load_field(EXAMPLE)
    db = tmp_path / "runs.sqlite"
    store, writer = RunStore(db), RunWriter(db)
    field_id = store.add_field(field.definition.name, to_geojson(field.definition))
    run_id = store.create_run(field_id, SETTINGS, 1.78e9)
    loop = ControlLoop(field, robot_factory=_simulator, store=store, writer=writer)
    return field, db, store, writer, field_id, run_id, loop


def _run_until(tmp_path, until):  # type: ignore[no-untyped-def]
    """A 2-pass run of the example field on the live loop into a new store, driven until
    ``until(loop)``: as :func:`_new_loop`."""
    field, db, store, writer, field_id, run_id, loop = _new_loop(tmp_path)
    loop.start_run(run_id, field_id, field, "right", SPEED, 2)
    _drive(loop, lambda: until(loop))
    return field, db, store, writer, field_id, run_id, loop


def _interrupt_and_resume(tmp_path, interrupted_when):
    """Drive a 2-pass run until ``interrupted_when(loop)``, drop the loop as a kill would, mark
    the run interrupted as the next server start does, resume it on a new loop and drive it to
    its end. Returns the store's path, the run, and the samples' time at the interruption."""
    field, db, store, writer, field_id, run_id, first = _run_until(tmp_path, interrupted_when)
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
    # As the server's start does (api.system._put_back): the simulator where the record says.
    assert point.pose is not None
    second.place_robot(Pose(*point.pose))
    _resume_to_the_end(store, writer, second, field, field_id, run_id, point)
    store.close()
    return db, run_id, t_cut, point


def _resume_to_the_end(store, writer, loop, field, field_id, run_id, point) -> None:  # type: ignore[no-untyped-def]
    """Take a stored run up on ``loop`` and drive it to its end (completed), the loop and the
    writer closed after."""
    try:
        store.reopen_run(run_id)
        loop.resume_stored(run_id, field_id, field, SETTINGS, point, 1.0)
        _drive(loop, lambda: loop.run is None, max_ticks=3000)
        writer.flush(10.0)
    finally:
        loop.stop()
        writer.close()
    assert store.get_run(run_id)["status"] == "completed"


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
    field, _, store, writer, field_id, run_id, loop = _new_loop(tmp_path)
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


def _stopped_run(tmp_path, seconds: float = 30.0):
    """A 2-pass run on the example field stopped by the operator ``seconds`` in (mid-pass);
    the loop still holds the simulator. Returns the store, writer, loop, ids and resume point."""
    field, db, store, writer, field_id, run_id, loop = _run_until(
        tmp_path, lambda lp: lp.robot.now() > seconds
    )
    loop.stop_run()
    writer.flush(10.0)
    assert store.get_run(run_id)["status"] == "stopped"
    count = Mission.for_run(field, "right", 2).pass_count
    point = resume_point(
        run_id, count, store.samples(run_id), store.events(run_id, kinds=["headland_path"])
    )
    return db, store, writer, loop, field, field_id, run_id, point


@pytest.mark.parametrize("moved_m", [0.8, -3.0, -10.0])
def test_a_stopped_run_drives_back_to_where_its_work_stopped_with_the_hoe_up(tmp_path, moved_m):
    """The operator moved the robot along its pass (ahead: it backs up; behind: it drives on),
    the hoe raised, until the hoe is where the work stopped; there the hoe goes down."""
    db, store, writer, loop, field, field_id, run_id, point = _stopped_run(tmp_path)
    assert point.pose is not None and point.entered and not point.turning
    x, y, h = point.pose
    loop.place_robot(Pose(x + moved_m * math.cos(h), y + moved_m * math.sin(h), h))
    t_cut = store.get_run(run_id)["t_last"]
    _resume_to_the_end(store, writer, loop, field, field_id, run_id, point)
    rows = store.samples(run_id)
    events = store.events(run_id)
    store.close()
    after = [r for r in rows if r["t"] > t_cut]
    join = next(e for e in events if (e["data"] or {}).get("joined"))
    driving = [r for r in after if r["t"] < join["t"] and abs(r["speed_setpoint_mps"] or 0.0) > 0.0]
    assert driving, "it drove to where the work stopped"
    # Backwards when ahead, forwards when behind; the hoe raised before it moves, and up all
    # the way.
    assert all((r["speed_setpoint_mps"] < 0.0) == (moved_m > 0.0) for r in driving)
    up = VehicleParams().hitch_max_m - HITCH_DOWN_TOLERANCE_M
    assert all(r["hitch_m"] >= up for r in driving), min(r["hitch_m"] for r in driving)
    assert abs(join["data"]["ahead_m"]) <= 0.02
    worked = _worked_hoe(rows)
    before = [p for t, p in worked if t <= t_cut][-1]
    again = next(p for t, p in worked if t > join["t"])
    gap = math.dist(before, again)
    assert gap < 0.10, f"the hoe went down {gap * 100:.1f} cm from where it stopped"
    cov = json.loads(reads.run_coverage(str(db), run_id))
    for figs in (cov, cov["true"]):
        assert figs["gaps"]["features"] == [], [g["properties"] for g in figs["gaps"]["features"]]
        assert figs["fraction"] >= 0.98


@pytest.mark.parametrize(
    ("side_m", "along_m", "words"),
    [
        (1.0, 0.0, r"not on it: the hoe is (0\.9\d|1\.0\d) m from its line"),
        (
            0.0,
            8.0,
            r"(7\.9|8\.[01])\d m ahead of where the work stopped \(it backs up at most 5 m\)",
        ),
    ],
)
def test_a_robot_that_cannot_join_its_work_from_where_it_is_is_refused(
    tmp_path, side_m, along_m, words
):
    _, store, writer, loop, field, field_id, run_id, point = _stopped_run(tmp_path, 20.0)
    assert point.pose is not None
    x, y, h = point.pose
    c, s = math.cos(h), math.sin(h)
    loop.place_robot(Pose(x + along_m * c - side_m * s, y + along_m * s + side_m * c, h))
    try:
        for _ in range(3):  # a fresh position there
            loop.tick()
        with pytest.raises(ControlError, match=f"run {run_id} stopped on pass 1, and .*{words}"):
            loop.resume_stored(run_id, field_id, field, SETTINGS, point, 1.0)
        assert loop.run is None and not loop.remote.autonomous
    finally:
        loop.stop()
        writer.close()
        store.close()


def _point(**kw) -> ResumePoint:
    base = dict(
        t=10.0,
        pass_index=2,
        passes_done=2,
        entered=True,
        turn_leg=None,
        pose=(0.0, 5.0, math.pi / 2),
        true_pose=None,
        hitch_m=0.06,
    )
    return ResumePoint(**{**base, **kw})  # type: ignore[arg-type]


class _Line(Track):
    """Pass 3 along +y at x = 0, from y = 0 to 40."""

    start, end = (0.0, 0.0), (0.0, 40.0)

    @property
    def points(self):  # type: ignore[no-untyped-def]
        return (self.start, self.end)


HOE_XY = (-1.4, 0.0)  # behind the middle; the hoe at y = 3.6 where the work stopped


def test_the_join_is_planned_from_where_the_robot_stands():
    line = _Line()
    here = plan_join(_point(), line, HOE_XY, (0.0, 5.01, math.pi / 2), 7)
    assert here.to_m is None and here.ahead_m == pytest.approx(0.01)
    ahead = plan_join(_point(), line, HOE_XY, (0.05, 7.0, math.pi / 2), 7)
    # (the hoe down 2 cm behind where the work stopped: 2 cm worked twice)
    assert ahead.to_m == pytest.approx(3.58) and ahead.ahead_m == pytest.approx(2.0)
    behind = plan_join(_point(), line, HOE_XY, (0.0, -2.0, math.pi / 2), 7)
    assert behind.to_m == pytest.approx(3.58) and behind.ahead_m == pytest.approx(-7.0)
    near = plan_join(_point(), line, HOE_XY, (0.0, 4.97, math.pi / 2), 7)
    assert near.to_m is None and near.ahead_m == pytest.approx(-0.03)
    # Not begun on this pass: from behind its start the robot simply drives on.
    fresh = plan_join(_point(entered=False), line, HOE_XY, (0.0, -2.0, math.pi / 2), 7)
    assert fresh.to_m is None
    with pytest.raises(ResumeError, match="stopped before pass 3's start, and the robot is"):
        plan_join(
            _point(entered=False, pose=(0.0, 1.0, math.pi / 2)),
            line,
            HOE_XY,
            (0.0, 6.0, math.pi / 2),
            7,
        )
    with pytest.raises(ResumeError, match="20° off its direction"):
        plan_join(_point(), line, HOE_XY, (0.0, 5.0, math.radians(110.0)), 7)


def test_a_turn_resumes_only_near_where_it_stopped():
    turning = _point(passes_done=3)
    assert plan_join(turning, _Line(), HOE_XY, (0.3, 5.2, math.pi / 2), 7).to_m is None
    with pytest.raises(ResumeError, match=r"turn after pass 3, and the robot is 1\.00 m from"):
        plan_join(turning, _Line(), HOE_XY, (1.0, 5.0, math.pi / 2), 7)


def test_over_http_a_stopped_run_resumes_and_a_robot_off_its_pass_is_refused(tmp_path):
    with running_server(tmp_path) as server, Heartbeat(server), server.ws() as ws:
        r = server.http.post(
            "/api/runs",
            json={"field_id": 1, "first_turn": "right", "speed_mps": 1.0},
            headers=server.auth,
        )
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        server.frames_until(ws, lambda f: f["speed_setpoint_mps"] > 0.0, timeout=10.0)
        server.frames(ws, 20)  # 2 s into the pass
        r = server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
        assert r.status_code == 200 and r.json()["status"] == "stopped"
        loop = server.system.loop
        stood = server.frames_until(ws, lambda f: f["speed_mps"] < 0.01)[-1]["pose"]
        x, y, h = stood["x"], stood["y"], stood["heading"]
        loop.place_robot(Pose(x - 1.5 * math.sin(h), y + 1.5 * math.cos(h), h))  # a bed over
        server.frames_until(ws, lambda f: f["pose"] is not None and f["pose"]["x"] < x - 0.5)
        r = server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth)
        assert r.status_code == 409, r.text
        assert f"run {run_id} stopped on pass 1, and the robot is not on it" in r.json()["detail"]
        assert server.http.get(f"/api/runs/{run_id}").json()["status"] == "stopped"
        # Put back where it stood, it resumes: the hoe down, the robot driving the pass.
        loop.place_robot(Pose(x, y, h))
        r = server.http.post(f"/api/runs/{run_id}/resume", headers=server.auth)
        assert r.status_code == 200 and r.json()["status"] == "running", r.text
        going = server.frames_until(
            ws, lambda f: f["speed_setpoint_mps"] > 0.5 and f["run_id"] == run_id, timeout=20.0
        )[-1]
        assert going["hitch"]["height_m"] < 0.08 and going["run_status"] == "running"


def test_finishing_a_field_takes_its_first_pass_up_where_its_work_ends(tmp_path):
    """A run stopped mid-pass and never resumed; a run finishing the field drives that pass
    from its start with the hoe raised to where the work ends, lowers it there and works the
    rest: the two runs together leave no gap and work the strip they share twice only by
    centimetres."""
    db, store, writer, loop, field, field_id, run_id, _ = _stopped_run(tmp_path)
    first, last, from_m = reads.passes_left(str(db), field_id, "right")
    assert (first, last) == (0, 5) and 10.0 < from_m < 30.0, from_m  # 6 passes in the field
    finish = store.create_run(field_id, {**SETTINGS, "first_pass": 1}, 1.78e9 + 100)
    try:
        loop.start_run(finish, field_id, field, "right", SPEED, 2, first_pass=0, from_m=from_m)
        _drive(loop, lambda: loop.run is None, max_ticks=4000)
        writer.flush(10.0)
    finally:
        loop.stop()
        writer.close()
    assert store.get_run(finish)["status"] == "completed"
    before, after = store.samples(run_id), store.samples(finish)
    events = store.events(finish)
    store.close()
    join = next(e for e in events if (e["data"] or {}).get("joined"))
    up = VehicleParams().hitch_max_m - HITCH_DOWN_TOLERANCE_M
    driving = [r for r in after if r["t"] < join["t"] and (r["speed_setpoint_mps"] or 0.0) > 0]
    assert driving and all(r["hitch_m"] >= up for r in driving), "the hoe up to the join"
    last_worked = _worked_hoe(before)[-1][1]
    again = next(p for t, p in _worked_hoe(after) if t > join["t"])
    assert math.dist(last_worked, again) < 0.10, math.dist(last_worked, again)
    whole = json.loads(reads.field_coverage(str(db), field_id))
    assert whole["gaps"]["features"] == [], [g["properties"] for g in whole["gaps"]["features"]]
    assert [p["fraction"] >= 0.98 for p in whole["passes"][:2]] == [True, True]
