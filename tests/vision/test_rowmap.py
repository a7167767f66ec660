"""The row map: a pass's mapped positions fused into one line (vision/rowmap.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowpilot.geometry import FieldFrame, GeoPoint
from rowpilot.vision.rowmap import RowMapParams, fuse_row, near_wgs84


def _row(s: np.ndarray) -> np.ndarray:
    """A true row along a 20° line that wanders like a manually sown one (3 cm, 11 m)."""
    h = math.radians(20.0)
    lateral = 0.03 * np.sin(2 * math.pi * s / 11.0)
    return np.column_stack(
        [s * math.cos(h) - lateral * math.sin(h), s * math.sin(h) + lateral * math.cos(h)]
    )


def _lateral_error(line: np.ndarray) -> np.ndarray:
    """Distance of points to the true row, through a dense polyline of it."""
    dense = _row(np.arange(-1.0, 41.0, 0.005))
    d = np.hypot(line[:, None, 0] - dense[None, :, 0], line[:, None, 1] - dense[None, :, 1])
    return d.min(axis=1)


def test_fusing_averages_the_gnss_scatter_and_keeps_the_wander():
    rng = np.random.default_rng(1)
    s = np.sort(rng.uniform(0.0, 40.0, 1300))  # about one position every 3 cm, as c1 and c2
    true = _row(s)
    noisy = true + rng.normal(0.0, 0.025, true.shape)
    raw_rms = math.sqrt(np.mean(_lateral_error(noisy) ** 2))
    line = fuse_row(noisy[:, 0], noisy[:, 1], s)
    e = _lateral_error(line)
    assert raw_rms > 0.02
    assert math.sqrt(np.mean(e**2)) < 0.006, "fused within 6 mm RMS of the wandering row"
    # Vertices every 10 cm, in the driving direction, covering the row.
    steps = np.hypot(*np.diff(line, axis=0).T)
    assert np.allclose(steps, 0.1, atol=0.01)
    assert np.hypot(*(line[0] - true[0])) < 0.1 and np.hypot(*(line[-1] - true[-1])) < 0.1
    backwards = fuse_row(noisy[:, 0], noisy[:, 1], -s)
    assert np.hypot(*(backwards[0] - true[-1])) < 0.1, "oriented the way it was driven"


def test_a_misdetected_image_does_not_pull_the_line():
    rng = np.random.default_rng(2)
    s = np.sort(rng.uniform(0.0, 20.0, 700))
    pts = _row(s) + rng.normal(0.0, 0.01, (len(s), 2))
    bad = (s > 9.8) & (s < 10.2)  # a few positions 25 cm off (a weed patch taken for the row)
    pts[bad] += np.array([-math.sin(math.radians(20.0)), math.cos(math.radians(20.0))]) * 0.25
    line = fuse_row(pts[:, 0], pts[:, 1], s)
    assert bad.sum() >= 8
    assert _lateral_error(line).max() < 0.03
    plain = fuse_row(pts[:, 0], pts[:, 1], s, RowMapParams(huber_m=10.0))
    assert _lateral_error(plain).max() > 0.04, "without the Huber weights it would be pulled"


def test_too_few_positions_give_no_line():
    assert fuse_row([0.0, 0.1, 0.2], [0.0, 0.0, 0.0]).shape == (0, 2)
    # four positions bunched at one end span too little
    assert fuse_row([0.0, 0.05, 0.1, 0.15], [0.0] * 4).shape == (0, 2)
    assert fuse_row([0.0, 0.2, 0.4, 0.6, math.nan], [0.0] * 5).shape[0] >= 2


@pytest.mark.parametrize("lat0, lon0", [(51.9877, 5.6612), (-85.0, 120.0), (0.0, 179.9999)])
def test_wgs84_of_fused_vertices_from_the_nearest_position(lat0, lon0):
    frame = FieldFrame(lat0, lon0)
    xs = np.array([0.0, 10.0, 20.0, 30.0])
    ys = np.array([0.0, 0.5, 1.0, 1.5])
    geo = [frame.point_to_wgs84(x, y) for x, y in zip(xs, ys, strict=True)]
    lat = np.array([g.lat for g in geo])
    lon = np.array([g.lon for g in geo])
    px = xs + np.array([0.07, -0.05, 0.03, 0.1])
    py = ys + np.array([0.02, 0.06, -0.04, 0.0])
    out_lat, out_lon = near_wgs84(px, py, xs, ys, lat, lon)
    for a, b, x, y in zip(out_lat, out_lon, px, py, strict=True):
        back = frame.point_to_local(GeoPoint(float(a), float(b)))
        assert math.hypot(back[0] - x, back[1] - y) < 1e-4
