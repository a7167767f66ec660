"""GET /api/fields/{id}/first-turn: the passes and the first headland turn before a run, the
same turn FollowHeadlandPath generates when it drives the first pass."""

from __future__ import annotations

import itertools
import math

import pytest

from rowpilot.behaviours.follow_headland_path import FollowHeadlandPath, HeadlandParams
from rowpilot.geometry import Pose
from rowpilot.planning.mission import Mission
from rowpilot.robot import RemoteControl, Sensed
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.params import VehicleParams

from .conftest import running_server


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with running_server(tmp_path_factory.mktemp("planning")) as s:
        yield s


def _runtime_turn(field, turn: str, generator: str) -> FollowHeadlandPath:
    """Drive the robot middle exactly along the first pass, 1 mm a tick, until
    FollowHeadlandPath generates its turn."""
    mission = Mission.for_run(field, turn)
    b = FollowHeadlandPath(
        mission,
        VehicleParams(),
        0.1,
        field.settings.speed_mps,
        HeadlandParams(generator=generator),
    )
    b.set_state(True, True)
    line = mission.line(0)
    ux, uy = math.cos(line.heading_rad), math.sin(line.heading_rad)
    length = math.dist(line.start, line.end)
    wheel = WheelMeasurement(0.0, 0.3, 0)
    for k in range(1000):
        s = length - 3.5 + 0.001 * k
        pose = Pose(line.start[0] + s * ux, line.start[1] + s * uy, line.heading_rad)
        b.step(
            Sensed(
                t_s=0.1 * k,
                pose=pose,
                gnss_quality=FixQuality.RTK_FIXED,
                gnss_age_s=0.0,
                wheels=(wheel,) * 4,
                wheel_silence_s=(0.0,) * 4,
                remote=RemoteControl(),
            )
        )
        if b.path is not None:
            return b
    raise AssertionError("no turn generated")


@pytest.mark.parametrize("generator", ["paper", "smooth", "auto"])
def test_the_first_turn_is_the_one_the_robot_generates(server, generator):
    r = server.http.get("/api/fields/1/first-turn", params={"generator": generator})
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["first_turn"] == "right"  # the example field's
    assert plan["generator"] == generator
    if generator == "auto":
        # The turn on the spot stays over the edge pass: it fits with the field's 0.3 m margin.
        assert plan["warning"] is None
    else:
        # The edge pass's middle row is 0.72 m from the edge: the spline swings the robot's rear
        # beyond it (with a 0.6 m tracking allowance, up to 52 cm in the paper, §4.2), the omega
        # its outer side (0.12 m allowance); neither fits.
        assert plan["warning"].startswith(
            "the route to the first turn does not fit: turn 1 sticks out "
        )
    assert plan["pass_count"] == 6 and len(plan["passes"]) == 6
    assert all(p["planned"] for p in plan["passes"])
    assert [p["turn"] for p in plan["passes"]] == ["right", "left"] * 2 + ["right", None]
    detail = server.http.get("/api/fields/1").json()
    assert [p["start"] for p in plan["passes"]] == [p["start"] for p in detail["pass_plan"]]

    turn = plan["turn"]
    assert (turn["from_pass"], turn["to_pass"], turn["direction"]) == (0, 1, "right")
    assert turn["headland"] == plan["passes"][0]["end_headland"]
    assert turn["distance_to_headland_m"] == pytest.approx(3.0)
    path = turn["path"]
    assert path[0] == pytest.approx(turn["points"]["a"])
    assert path[-1] == pytest.approx(turn["points"]["d"])
    if generator == "paper":
        assert len(path) == 159

    field = server.system.field(1)
    b = _runtime_turn(field, "right", generator)
    assert b.points is not None and b.path is not None
    for k in "abcdef":
        assert turn["points"][k] == pytest.approx(list(getattr(b.points, k)), abs=2e-3), k
    if generator == "paper":
        for got, runtime in zip(path, b.path, strict=True):
            assert got == pytest.approx(list(runtime), abs=2e-3)
    else:
        assert len(path) == pytest.approx(len(b.path), abs=1)
        assert path[-1] == pytest.approx(list(b.path[-1]), abs=2e-3)
    length = sum(math.dist(p, q) for p, q in itertools.pairwise(path))
    assert turn["length_m"] == pytest.approx(length)


def test_a_first_turn_towards_the_outside_is_warned_about(server):
    plan = server.http.get("/api/fields/1/first-turn", params={"first_turn": "left"}).json()
    assert plan["first_turn"] == "left"
    assert plan["warning"] == (
        "first turn left leads out of the field: pass 2 lies outside the main field, and "
        "StopOutsideField will stop the robot at the first headland"
    )
    assert plan["passes"][0]["planned"] and not plan["passes"][1]["planned"]
    assert plan["pass_count"] == 6, "the run drives the count all the same, as POST /api/runs"
    assert plan["turn"]["direction"] == "left"


def test_one_pass_has_no_turn(server):
    plan = server.http.get("/api/fields/1/first-turn", params={"passes": 1}).json()
    assert plan["pass_count"] == 1 and len(plan["passes"]) == 1
    assert plan["turn"] is None and plan["warning"] is None
    assert plan["passes"][0]["turn"] is None


@pytest.mark.parametrize(
    "path, params, status, detail",
    [
        ("/api/fields/99/first-turn", {}, 404, "no field 99"),
        ("/api/fields/1/first-turn", {"first_turn": "up"}, 422, "query.first_turn: "),
        ("/api/fields/1/first-turn", {"generator": "bezier"}, 422, "query.generator: "),
        ("/api/fields/1/first-turn", {"passes": 0}, 422, "query.passes: "),
        ("/api/fields/0/first-turn", {}, 422, "path.field_id: "),
    ],
)
def test_bad_requests_name_the_problem(server, path, params, status, detail):
    r = server.http.get(path, params=params)
    assert r.status_code == status
    assert r.json()["detail"].startswith(detail), r.json()
