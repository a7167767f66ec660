"""The viser 3D view follows the robot and draws the headland paths."""

from __future__ import annotations

import math

import httpx
import pytest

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
