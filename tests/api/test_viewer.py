"""The viser 3D view follows the robot and draws the headland paths."""

from __future__ import annotations

import math
import threading
import time
from contextlib import contextmanager

import httpx
import pytest
import uvicorn

from rowpilot.api.app import create_app
from rowpilot.api.settings import ServerSettings
from rowpilot.api.system import build_system

from .conftest import REPO, TOKEN, free_port


@pytest.fixture
def system(tmp_path):
    port = free_port()
    sys_ = build_system(
        ServerSettings(
            port=port,
            db_path=tmp_path / "v.sqlite",
            token=TOKEN,
            fields_dir=REPO / "fields",
            surveys_dir=tmp_path / "s",
            viewer_port=free_port(),
        )
    )
    yield sys_
    sys_.close()


def test_the_robot_in_the_3d_view_is_where_telemetry_says(system):
    viewer = system.viewer
    assert viewer is not None
    loop = system.loop
    for _ in range(5):
        loop.heartbeat()
        frame = loop.tick()
    assert viewer.updates >= 5
    truth = frame["true_pose"]
    x, y, z = viewer.robot.position
    assert (x, y, z) == pytest.approx((truth["x"], truth["y"], 0.0))
    w, _, _, qz = viewer.robot.wxyz
    assert 2.0 * math.atan2(qz, w) == pytest.approx(truth["heading"], abs=1e-9)
    angles = [wh["angle_rad"] for wh in frame["wheels"]]
    for handle, angle in zip(viewer.wheels, angles, strict=True):
        hw, _, _, hz = handle.wxyz
        assert 2.0 * math.atan2(hz, hw) == pytest.approx(angle, abs=1e-9)
    # The offline web client is served on its own port.
    page = httpx.get(f"http://127.0.0.1:{viewer.port}/", timeout=5)
    assert page.status_code == 200 and "<html" in page.text.lower()


def test_headland_paths_are_drawn(system):
    viewer = system.viewer
    assert viewer is not None
    viewer.update(
        {
            "type": "event",
            "kind": "headland_path",
            "data": {"path": [[0, 0], [1, 0], [1, 1]], "points": {"a": [0, 0], "d": [1, 1]}},
        }
    )
    assert viewer.headland_path is not None
    assert viewer.headland_path.points.shape == (2, 2, 3)


def _stored_run(system, ticks: int = 30) -> int:
    """A short run driven by ticking the loop by hand, stored."""
    loop = system.loop
    field = system.field(system.default_field_id)
    run_id = system.store.create_run(system.default_field_id, {}, 0.0)
    loop.start_run(run_id, system.default_field_id, field, None, 0.5)
    for _ in range(ticks):
        loop.heartbeat()
        loop.tick()
    loop.stop_run()
    system.writer.flush()
    return run_id


@contextmanager
def _serve(system):
    """A uvicorn server over the system without its lifespan: the loop stays ticked by hand."""
    port = free_port()
    config = uvicorn.Config(
        create_app(system), host="127.0.0.1", port=port, log_level="warning", lifespan="off"
    )
    uv = uvicorn.Server(config)
    thread = threading.Thread(target=uv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not uv.started:
        assert time.monotonic() < deadline, "server did not start"
        time.sleep(0.02)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10) as client:
            yield client
    finally:
        uv.should_exit = True
        thread.join(timeout=10)


def test_a_stored_run_is_replayed_in_the_3d_view(system, monkeypatch):
    viewer = system.viewer
    run_id = _stored_run(system)
    with _serve(system) as client:
        _replay(system, viewer, run_id, client, monkeypatch)


def _replay(system, viewer, run_id, client, monkeypatch):
    info = client.get("/api/viewer").json()
    assert info == {"enabled": True, "port": viewer.port, "replay_run_id": None}

    samples = system.store.samples(run_id)
    mid = samples[len(samples) // 2]
    r = client.put("/api/viewer/replay", json={"run_id": run_id, "t": mid["t"] + 0.01})
    assert r.status_code == 200, r.text
    shown = r.json()
    wheels = [mid[c] for c in ("wheel_fl_rad", "wheel_fr_rad", "wheel_rl_rad", "wheel_rr_rad")]
    assert shown == {
        "run_id": run_id,
        "field_id": system.default_field_id,
        "t": mid["t"],
        "x": mid["x"],
        "y": mid["y"],
        "heading": mid["heading"],
        "wheel_angles_rad": wheels,
        "track_points": sum(s["x"] is not None for s in samples),
    }
    assert viewer.replay_robot.visible
    assert tuple(viewer.replay_robot.position) == pytest.approx((mid["x"], mid["y"], 0.0))
    w, _, _, qz = viewer.replay_robot.wxyz
    assert 2.0 * math.atan2(qz, w) == pytest.approx(mid["heading"], abs=1e-9)
    for handle, angle in zip(viewer.replay_wheels, wheels, strict=True):
        hw, _, _, hz = handle.wxyz
        assert 2.0 * math.atan2(hz, hw) == pytest.approx(angle, abs=1e-9)
    assert viewer.replay_track.points.shape == (shown["track_points"] - 1, 2, 3)
    assert client.get("/api/viewer").json()["replay_run_id"] == run_id

    # Scrubbing: the track is not read again, and each call is cheap.
    def no_reread(*args, **kwargs):
        raise AssertionError("the track was read again")

    monkeypatch.setattr(system.store, "samples", no_reread)
    start = time.monotonic()
    for i in range(50):
        t = samples[i % len(samples)]["t"]
        r = client.put("/api/viewer/replay", json={"run_id": run_id, "t": t})
        assert r.status_code == 200 and r.json()["t"] == t
    assert (time.monotonic() - start) / 50 < 0.05
    monkeypatch.undo()

    assert client.put("/api/viewer/replay", json={"run_id": 999, "t": 0.0}).json() == {
        "detail": "no run 999"
    }
    bad = client.put("/api/viewer/replay", json={"run_id": run_id, "t": "1"})
    assert bad.status_code == 422 and bad.json()["detail"].startswith("t: ")
    empty = system.store.create_run(None, {}, 0.0)
    r = client.put("/api/viewer/replay", json={"run_id": empty, "t": 0.0})
    assert r.status_code == 409
    assert r.json() == {"detail": f"run {empty} has no samples with a position"}

    assert client.delete("/api/viewer/replay").status_code == 204
    assert not viewer.replay_robot.visible and viewer.replay_track is None
    assert client.get("/api/viewer").json()["replay_run_id"] is None


def test_replay_needs_the_3d_view(server):
    assert server.http.get("/api/viewer").json() == {
        "enabled": False,
        "port": None,
        "replay_run_id": None,
    }
    r = server.http.put("/api/viewer/replay", json={"run_id": 1, "t": 0.0})
    assert r.status_code == 409
    assert r.json() == {"detail": "the 3D view is off (start the server with a viewer port)"}
    assert server.http.delete("/api/viewer/replay").status_code == 409


def test_mapped_rows_are_drawn_live_and_in_replay(system):
    viewer = system.viewer
    assert viewer is not None
    # Live: mapped_rows event frames (c1 and c2 of each image) become points on the soil.
    for i in range(15):
        viewer.update(
            {
                "type": "event",
                "kind": "mapped_rows",
                "data": {"pass": 1, "points": [[2.0, 10.0 + 0.1 * i], [2.01, 12.4 + 0.1 * i]]},
            }
        )
    assert len(viewer.mapped) == 30
    assert viewer.mapped_cloud is not None
    assert viewer.mapped_cloud.points.shape == (20, 3)  # redrawn every 20 new positions
    assert viewer.mapped_cloud.points.dtype.name == "float32"
    # A new run clears them.
    viewer.set_field(system.field(system.default_field_id))
    assert viewer.mapped == [] and viewer.mapped_cloud is None

    # Replay: the stored positions of a mapping run, fused into one line per pass.
    run_id = _stored_run(system, ticks=5)
    from rowpilot.runs.store import RunWriter

    with RunWriter(system.settings.db_path) as writer:
        for i in range(60):
            writer.add_mapped_row(run_id, 0.1 * i, 3.0 + 0.005 * (i % 2), 5.0 + 0.1 * i, 52.0, 5.66)
    from rowpilot.api.routes.viewer import _load

    run = _load(system, run_id)
    (line,) = run.mapped_rows
    assert len(line) >= 50
    assert line[:, 0] == pytest.approx(3.0025, abs=0.002)
    samples = system.store.samples(run_id)
    from rowpilot.geometry import Pose

    viewer.show_replay(run, Pose(samples[0]["x"], samples[0]["y"], samples[0]["heading"]), [])
    assert viewer.replay_rows is not None
    assert viewer.replay_rows.points.shape == (len(line) - 1, 2, 3)
    viewer.hide_replay()
    assert viewer.replay_rows is None
