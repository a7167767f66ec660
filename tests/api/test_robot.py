"""GET /api/robot (the vehicle for drawing) and GET /api/behaviours (the key to the stored
behaviour bitmask), and what a run stores of both."""

from __future__ import annotations

import math
import time

import pytest

from rowpilot.sensors.camera import CameraParams
from rowpilot.supervisor import BEHAVIOURS, TABLE_1, decode_state
from rowpilot.vehicle.params import VehicleParams

from .conftest import Heartbeat


def test_the_robot_geometry_is_in_the_vehicle_frame(server):
    r = server.http.get("/api/robot")
    assert r.status_code == 200
    g = r.json()
    v = VehicleParams()
    assert g["contour"] == [list(p) for p in v.contour]
    assert [w["name"] for w in g["wheels"]] == [
        "front_left",
        "front_right",
        "rear_left",
        "rear_right",
    ]
    fl, fr, rl, rr = ((w["x"], w["y"]) for w in g["wheels"])
    assert fl == (v.wheelbase_m / 2, v.track_m / 2) and rr == (-v.wheelbase_m / 2, -v.track_m / 2)
    assert fr[1] < 0 < rl[1] and rl[0] < 0 < fr[0], "x forward, y left"
    assert (g["wheelbase_m"], g["track_m"]) == (1.91, 1.5)
    assert g["max_wheel_angle_rad"] == pytest.approx(math.radians(111))
    assert (g["wheel_radius_m"], g["wheel_width_m"]) == (0.375, 0.16)
    assert g["hoe"] == [-1.40, 0.0]
    assert [(a["name"], a["role"], a["x"], a["z"]) for a in g["antennas"]] == [
        ("antenna1", "position", -1.40, 2.0),
        ("antenna2", "heading", 0.60, 2.0),
    ]
    cam = g["camera"]
    assert cam["footprint"] == [list(p) for p in CameraParams().footprint()]
    assert len(cam["footprint"]) == 4 and all(x > cam["x"] for x, _ in cam["footprint"])
    assert (cam["height_m"], cam["tilt_deg"]) == (0.9, 37.0)


def test_the_behaviours_and_table_1(server):
    b = server.http.get("/api/behaviours").json()
    assert b["names"] == list(BEHAVIOURS)
    assert (b["bits_per_behaviour"], b["released_bit"], b["suppressed_bit"]) == (2, 0, 1)
    assert len(b["table_1"]) == len(TABLE_1) == 18
    assert b["table_1"][0] == {
        "autonomous": 1,
        "act_in_mid_field": 0,
        "rows_in_view": 0,
        "behaviour": "FollowPath",
        "released": 1,
        "suppressed": 1,
    }
    assert b["table_1"][-1]["autonomous"] is None, "a blank cell"


def test_a_run_stores_the_behaviour_bitmask_and_the_wheel_angles(server):
    with Heartbeat(server):
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        time.sleep(1.5)
        server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
    samples = server.http.get(f"/api/runs/{run_id}/samples").json()
    # Put at the first pass, the robot waits in manual mode for its first position there (the
    # readings from where it stood before tell of that place), a few ticks at most.
    waiting = next(i for i, s in enumerate(samples) if s["mode"] == "autonomous")
    assert waiting <= 3 and all(s["mode"] == "manual" for s in samples[:waiting])
    assert len(samples) - waiting >= 5
    for s in samples[waiting:]:
        state = decode_state(s["behaviours"])
        assert state["FollowPath"] == {"released": True, "suppressed": False}
        assert state["FollowHeadlandPath"]["suppressed"] is True
        assert state["Listen2RemoteControl"]["released"] is False
        assert all(isinstance(s[c], float) for c in ("wheel_fl_rad", "wheel_rr_rad"))
        # The hitch's height and the simulator's truth, from which the worked area is made.
        assert VehicleParams().hitch_min_m <= s["hitch_m"] <= VehicleParams().hitch_max_m
        assert math.hypot(s["true_x"] - s["x"], s["true_y"] - s["y"]) < 0.1
    decimated = server.http.get(f"/api/runs/{run_id}/samples", params={"max": 3}).json()
    assert decimated[-1] == samples[-1]
    csv = server.http.get(f"/api/runs/{run_id}/export.csv").text
    assert csv.splitlines()[0].endswith(
        "behaviours,wheel_fl_rad,wheel_fr_rad,wheel_rl_rad,wheel_rr_rad,"
        "hitch_m,true_x,true_y,true_heading,passes_done,pass_entered,turn_leg"
    )
