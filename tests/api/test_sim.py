"""POST /api/sim/place: the simulator's teleport."""

from __future__ import annotations

import math

import pytest

from rowpilot.geometry import GeoPoint

from .conftest import Heartbeat


def _place(server, body, auth=True):
    return server.http.post("/api/sim/place", json=body, headers=server.auth if auth else {})


def test_the_robot_is_where_it_was_put(server):
    """The position antenna (above the hoe, 1.40 m behind the middle) lands on the place given,
    so a survey capture there records that place."""
    frame = server.system.loop.robot.frame
    target = frame.point_to_wgs84(20.0, 15.0)
    body = {"lat": target.lat, "lon": target.lon, "heading_rad": 3 * math.pi / 2}
    assert _place(server, body, auth=False).status_code == 401
    r = _place(server, body)
    assert r.status_code == 200, r.text
    placed = r.json()
    # Heading south: the middle stands 1.40 m south of the antenna.
    assert (placed["x"], placed["y"]) == pytest.approx((20.0, 13.6), abs=1e-6)
    assert placed["heading"] == pytest.approx(-math.pi / 2)
    assert (placed["lat"], placed["lon"]) == (target.lat, target.lon)
    with server.ws() as ws:
        frames = server.frames(ws, 5)
    last = frames[-1]
    assert (last["true_pose"]["x"], last["true_pose"]["y"]) == pytest.approx((20.0, 13.6), abs=0.01)
    # The GNSS-measured pose follows at once (RTK noise of a few cm).
    pose = last["pose"]
    assert (pose["x"], pose["y"]) == pytest.approx((20.0, 13.6), abs=0.1)
    assert pose["heading"] == pytest.approx(-math.pi / 2, abs=0.05)
    captured = server.system.loop.capture(10)
    x, y = frame.point_to_local(GeoPoint(captured.lat, captured.lon))
    assert math.hypot(x - 20.0, y - 15.0) < 0.05


def test_placing_is_refused_during_a_run(server):
    start = server.system.loop.robot.frame.point_to_wgs84(0.0, 0.0)
    body = {"lat": start.lat, "lon": start.lon, "heading_rad": 0.0}
    with Heartbeat(server):
        run_id = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth).json()[
            "id"
        ]
        r = _place(server, body)
        assert r.status_code == 409
        assert r.json() == {"detail": f"run {run_id} is in progress: stop it first"}
        server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
    assert _place(server, body).status_code == 200


def test_placing_a_robot_that_is_not_simulated_is_refused(server):
    loop = server.system.loop

    class Hardware:
        """Stands in for a hardware adapter: the simulator's calls, but a real robot."""

        simulated = False

        def __init__(self, robot):
            self._robot = robot

        def __getattr__(self, name):
            return getattr(self._robot, name)

    with loop.lock:
        sim = loop.robot
        loop.robot = Hardware(sim)
    try:
        frame = sim.frame
        p = frame.point_to_wgs84(1.0, 1.0)
        r = _place(server, {"lat": p.lat, "lon": p.lon, "heading_rad": 0.0})
        assert r.status_code == 409
        assert r.json() == {"detail": "the robot is not simulated"}
    finally:
        with loop.lock:
            loop.robot = sim


@pytest.mark.parametrize(
    "body, detail",
    [
        ({"lat": 91.0, "lon": 5.0, "heading_rad": 0.0}, "lat: Input should be less than or equal"),
        ({"lat": 52.0, "lon": 5.0, "heading_rad": 7.0}, "heading_rad: Input should be less"),
        ({"lat": "52", "lon": 5.0, "heading_rad": 0.0}, "lat: Input should be a valid number"),
        ({"lat": 52.0, "lon": 5.0}, "heading_rad: Field required"),
        ({"lat": 52.0, "lon": 5.0, "heading_rad": 0.0, "z": 1}, "z: Extra inputs"),
    ],
)
def test_bad_places_name_the_problem(server, body, detail):
    r = _place(server, body)
    assert r.status_code == 422
    assert r.json()["detail"].startswith(detail), r.json()


def test_a_place_far_from_the_field_is_refused(server):
    frame = server.system.loop.robot.frame
    far = frame.point_to_wgs84(0.0, 20_000.0)
    r = _place(server, {"lat": far.lat, "lon": far.lon, "heading_rad": 0.0})
    assert r.status_code == 422
    assert r.json()["detail"].endswith("the simulator places the robot within 10000 m of it")
    antipode = GeoPoint(-far.lat, far.lon - 180.0)
    r = _place(server, {"lat": antipode.lat, "lon": antipode.lon, "heading_rad": 0.0})
    assert r.status_code == 422
