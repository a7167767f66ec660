"""The camera missions end to end on the simulated platform: map-rows (the paper's: GPS path
following while FollowRow maps the rows) and follow-rows (the hoe follows the rows by camera),
against the true crop rows; determinism; the gps mission unchanged."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from shapely.geometry import Point, Polygon

from rowpilot.field.io import load_field
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.sensors.gnss_sim import default_gnss

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
ROWPILOT = Path(sys.executable).with_name("rowpilot")


@pytest.fixture(scope="module")
def example():
    return load_field(EXAMPLE)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(ROWPILOT), *args], capture_output=True, text=True, timeout=600, check=False
    )


def _strip_wall(report: dict) -> dict:
    out = {k: v for k, v in report.items() if k not in ("wall_time_s", "real_time_factor")}
    if "vision" in out:
        out["vision"] = {k: v for k, v in out["vision"].items() if k != "detector_ms"}
    return out


def test_map_rows_through_the_cli_reports_the_mapped_rows_and_writes_geojson(tmp_path, example):
    report, rows = tmp_path / "r.json", tmp_path / "rows.geojson"
    res = _cli(
        "simulate",
        str(EXAMPLE),
        "--mission",
        "map-rows",
        "--vision",
        "geometric",
        "--passes",
        "2",
        "--report",
        str(report),
        "--rows-geojson",
        str(rows),
    )
    assert res.returncode == 0, res.stderr
    assert "Mapped rows" in res.stdout and "Row following" in res.stdout
    r = json.loads(report.read_text())
    gps = build_report(Simulation(example, SimConfig(passes=1)).run())
    assert set(r) == {*gps, "field", "route", "vision"}  # the old keys kept, the new ones added
    assert r["passes_completed"] == 2 and not r["stopped_outside_field"]
    v = r["vision"]
    assert v["mission"] == "map-rows" and v["detector"] == "geometric"
    assert v["images_added"] > 1000 and v["images"] >= v["images_with_rows"] >= v["images_added"]
    mapped = v["mapped_rows"]
    assert [p["pass"] for p in mapped["passes"]] == [1, 2]
    # Two row positions an image, but those beyond the main field (the near border's as the run
    # begins before its edge): no crop row lies there.
    assert mapped["overall"]["points"] + v["mapped_beyond_field"] == 2 * v["images_added"]
    assert v["mapped_beyond_field"] <= 2
    # The camera chain alone (the same images mapped from the true pose): no constant offset.
    true_pose = mapped["from_true_pose"]
    assert true_pose["rms_cm"] <= 1.0 and abs(true_pose["mean_cm"]) <= 0.2
    # With the GNSS's errors (σ 1.5 cm, heading 0.3° at 2.7–5.1 m lever arms) as budgeted.
    assert mapped["overall"]["rms_cm"] <= 3.5
    # The row map, each pass's positions fused: within the 2 cm RMS of the true rows.
    assert mapped["fused"]["rms_cm"] <= 2.0 and abs(mapped["fused"]["mean_cm"]) <= 1.0
    assert mapped["fused"]["points"] >= 2 * 400  # a vertex every 10 cm over two 45 m rows
    assert all(p["fused"]["rms_cm"] <= 2.5 for p in mapped["passes"])
    assert mapped["rear_c2"]["rms_cm"] < mapped["front_c1"]["rms_cm"]
    # GPS path following, measured against the true (wandering) rows.
    assert v["row_following"]["behaviour"] == "FollowPath"
    assert v["row_following"]["overall"]["lateral_error_cm"]["std"] <= 2.5

    collection = json.loads(rows.read_text())
    assert collection["type"] == "FeatureCollection"
    lines = [f for f in collection["features"] if f["properties"]["feature"] == "mapped_row"]
    points = [
        f for f in collection["features"] if f["properties"]["feature"] == "mapped_row_points"
    ]
    assert [f["properties"]["pass"] for f in lines] == [1, 2]
    assert [f["properties"]["pass"] for f in points] == [1, 2]
    corners = [example.frame.point_to_wgs84(x, y) for x, y in example.main.exterior.coords]
    area = Polygon([(g.lon, g.lat) for g in corners]).buffer(1e-7)
    for f in lines:
        # the row map: fused, a vertex every 10 cm
        assert f["geometry"]["type"] == "LineString" and f["properties"]["fused"]
        coords = f["geometry"]["coordinates"]
        assert len(coords) == len(f["properties"]["x"]) >= 400
        assert all(area.contains(Point(lon, lat)) for lon, lat in coords)
    for f in points:
        assert f["geometry"]["type"] == "MultiPoint"
        coords = f["geometry"]["coordinates"]
        assert len(coords) == f["properties"]["points"] > 500
        assert all(area.contains(Point(lon, lat)) for lon, lat in coords)
        xs, ys = f["properties"]["x"], f["properties"]["y"]
        # ordered along the row: consecutive positions close together
        pts = list(zip(xs, ys, strict=True))
        assert max(math.dist(a, b) for a, b in itertools.pairwise(pts)) < 0.5


def test_map_rows_within_2_cm_rms_with_a_0_1_degree_heading(example):
    """What the mapped rows need of the GNSS: with a 0.1° heading the RMS is within 2 cm."""
    gnss = default_gnss(heading_sigma_deg=0.1)
    config = SimConfig(passes=2, mission="map-rows", vision="geometric", gnss=gnss)
    mapped = build_report(Simulation(example, config).run())["vision"]["mapped_rows"]
    assert mapped["overall"]["rms_cm"] <= 2.0


# Seeds 1 and 2: seed 0's first two passes come to 2.49 cm, too close to the limit for a
# regression guard (the whole field with the real detector: 2.38 cm; docs/navigation.md).
@pytest.mark.parametrize("seed", [1, 2])
def test_follow_rows_keeps_the_hoe_on_the_true_rows(example, seed):
    config = SimConfig(seed=seed, passes=2, mission="follow-rows", vision="geometric")
    result = Simulation(example, config).run()
    r = build_report(result)
    assert r["passes_completed"] == 2 and not r["stopped_outside_field"] and not r["emergency"]
    rf = r["vision"]["row_following"]
    assert rf["behaviour"] == "FollowRow"
    lat = rf["overall"]["lateral_error_cm"]
    assert lat["std"] <= 2.5 and abs(lat["mean"]) <= 1.0, lat
    assert rf["overall"]["samples"] > 0.8 * sum(
        1 for i in range(len(result.samples)) if result.samples.act_in_mid_field[i]
    )
    # GPS drives the turns; FollowRow the passes once it has a line, FollowPath before.
    driven = set(result.samples.behaviour)
    assert {"FollowRow", "FollowPath", "FollowHeadlandPath"} <= driven


def test_follow_rows_without_gnss_errors_has_no_offset(example):
    """The geometry of c1/c2 and the camera-to-hoe transform: with exact GNSS, attitude and
    detection the hoe, placed by the GNSS as the paper placed it, runs on the true (wandering)
    row, no constant offset (the paper's 25 cm)."""
    from rowpilot.sensors.imu import ImuParams
    from rowpilot.sensors.row_camera import RowCameraParams

    config = SimConfig(
        passes=2,
        mission="follow-rows",
        row_frame="field",
        vision="geometric",
        gnss=default_gnss(sigma_rtk_fixed_m=0.0, heading_sigma_deg=0.0),
        imu=ImuParams(roll_sigma_deg=0, pitch_sigma_deg=0, roll_bias_deg=0, pitch_bias_deg=0),
        row_camera=RowCameraParams(offset_sigma_m=0.0, heading_sigma_rad=0.0),
    )
    r = build_report(Simulation(example, config).run())
    lat = r["vision"]["row_following"]["overall"]["lateral_error_cm"]
    assert lat["std"] <= 0.3 and abs(lat["mean"]) <= 0.05, lat
    assert r["vision"]["mapped_rows"]["overall"]["max_cm"] < 1e-3


def _row_following(example, **config) -> dict:
    r = build_report(Simulation(example, SimConfig(mission="follow-rows", **config)).run())
    assert not r["stopped_outside_field"], r["stop_outside_field_events"]
    assert not r["emergency"], r["emergency"]
    return r["vision"]["row_following"]["overall"]["lateral_error_cm"]


# Issue 16 §3: the rows and the hoe placed by the wheels' odometry, the GNSS only tying the
# odometry's biases down, keep the GNSS's scatter from the hoe; by the GNSS (the paper's
# mapping) it reaches the hoe as it is. Three passes, the first of them while the odometry's
# biases are still being learnt (docs/navigation.md has the whole field's figures).
@pytest.mark.parametrize("seed", [1, 3])
def test_in_the_robots_frame_the_gnss_scatter_does_not_reach_the_hoe(example, seed):
    robot = _row_following(example, seed=seed, passes=3, vision="geometric")
    field = _row_following(example, seed=seed, passes=3, vision="geometric", row_frame="field")
    assert robot["std"] <= 1.0 and abs(robot["mean"]) <= 0.3, robot
    assert field["std"] >= 1.5, field
    assert robot["std"] < 0.5 * field["std"], (robot, field)


def test_in_the_robots_frame_float_level_gnss_reaches_the_hoe_much_less(example):
    """GNSS scattering 10 cm (a float solution's), the field's margin widened for it (a receiver
    that poor needs it to keep StopOutsideField quiet): in the robot's frame the hoe keeps to
    the row within about 1.5 cm (1.47 cm here, three passes), placed by the GNSS 8 cm."""
    from rowpilot.field import build_field
    from rowpilot.field.io import read_definition

    roomy = build_field(read_definition(EXAMPLE).with_settings(boundary_margin_m=0.6))
    poor = default_gnss(sigma_rtk_fixed_m=0.1)
    robot = _row_following(roomy, seed=1, passes=3, vision="geometric", gnss=poor)
    field = _row_following(
        roomy, seed=1, passes=3, vision="geometric", gnss=poor, row_frame="field"
    )
    assert robot["std"] <= 2.0 and abs(robot["mean"]) <= 0.5, robot
    assert field["std"] >= 6.0, field
    assert robot["std"] < 0.3 * field["std"], (robot, field)


def test_follow_rows_with_the_real_detector(example):
    config = SimConfig(seed=2, passes=1, mission="follow-rows", vision="real")
    r = build_report(Simulation(example, config).run())
    v = r["vision"]
    assert v["detector"] == "real" and v["detector_ms"]["p50"] > 0.0
    lat = v["row_following"]["overall"]["lateral_error_cm"]
    assert lat["std"] <= 2.5 and abs(lat["mean"]) <= 1.0, lat
    assert v["mapped_rows"]["from_true_pose"]["rms_cm"] <= 1.0


def test_the_same_seed_gives_the_same_camera_run(example):
    config = SimConfig(seed=5, passes=1, mission="follow-rows", vision="geometric")
    a = build_report(Simulation(example, config).run())
    b = build_report(Simulation(example, config).run())
    assert _strip_wall(a) == _strip_wall(b)


def test_the_gps_mission_has_no_camera(example):
    sim = Simulation(example, SimConfig(passes=1))
    assert sim.row_camera is None and sim.crop is None
    r = build_report(sim.run())
    assert "vision" not in r and "mission" not in r["settings"]
