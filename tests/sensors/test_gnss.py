"""Simulated dual-antenna RTK receiver: geometry, noise statistics, timing, dropouts, tilt."""

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from rowpilot.geometry import FieldFrame, GeoPoint, Pose, normalize_angle
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import (
    Dropout,
    GnssReading,
    GnssSim,
    GnssSimParams,
    GnssSource,
    is_good,
    pose_from_reading,
)
from rowpilot.vehicle import VehicleParams

FRAME = FieldFrame.around([GeoPoint(51.9875, 5.661), GeoPoint(51.988, 5.6615)])
VEHICLE = VehicleParams()
EXACT = GnssSimParams(
    sigma_rtk_fixed_m=0.0,
    sigma_rtk_float_m=0.0,
    sigma_dgps_m=0.0,
    sigma_gps_m=0.0,
    heading_sigma_deg=0.0,
)


def _sim(params: GnssSimParams = EXACT, seed: int = 1) -> GnssSim:
    return GnssSim(params, VEHICLE, FRAME, random.Random(seed))


def _run(sim: GnssSim, n: int, pose: Pose, roll: float = 0.0, pitch: float = 0.0):
    """Sample n epochs at a fixed pose and return every reading once it has arrived."""
    for _ in range(n):
        sim.sample(sim.next_epoch_s, pose, roll, pitch)
    return sim.poll(math.inf)


def _antenna_errors(readings: list[GnssReading], pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """East and north errors of antenna 1 against its true (untilted) position."""
    x, y = FRAME.to_local([r.lat_deg for r in readings], [r.lon_deg for r in readings])
    tx, ty = pose.transform(VEHICLE.antenna1[0], VEHICLE.antenna1[1])
    return x - tx, y - ty


def _heading_errors_deg(readings: list[GnssReading], pose: Pose) -> np.ndarray:
    true_deg = (90.0 - math.degrees(pose.heading)) % 360.0
    h = np.array([r.heading_deg for r in readings])
    return (h - true_deg + 180.0) % 360.0 - 180.0


def _lag1(e: np.ndarray) -> float:
    e = e - e.mean()
    return float(np.dot(e[:-1], e[1:]) / np.dot(e, e))


def test_the_simulator_is_a_gnss_source():
    assert isinstance(_sim(), GnssSource)


@pytest.mark.parametrize("heading_deg", [0.0, 37.0, 90.0, 179.0, -135.0, -60.0])
def test_noise_free_readings_give_back_the_exact_pose(heading_deg):
    truth = Pose(42.3, 117.8, math.radians(heading_deg))
    (reading,) = _run(_sim(), 1, truth)
    pose = pose_from_reading(reading, FRAME, VEHICLE)
    assert pose is not None
    assert abs(pose.x - truth.x) < 1e-3
    assert abs(pose.y - truth.y) < 1e-3
    assert abs(normalize_angle(pose.heading - truth.heading)) < 1e-6
    assert 0.0 <= reading.heading_deg < 360.0
    assert reading.height_m == pytest.approx(VEHICLE.antenna1[2])
    assert is_good(reading)


def test_a_baseline_off_the_x_axis_is_accounted_for():
    vehicle = replace(VEHICLE, antenna1=(0.3, 0.4, 2.0), antenna2=(-0.3, -0.4, 2.0))
    truth = Pose(10.0, 20.0, math.radians(25.0))
    sim = GnssSim(EXACT, vehicle, FRAME, random.Random(0))
    (reading,) = _run(sim, 1, truth)
    # The receiver reports the bearing of antenna 1 → antenna 2, not the vehicle's heading.
    baseline_deg = math.degrees(math.atan2(-0.8, -0.6))
    assert reading.heading_deg == pytest.approx((90.0 - 25.0 - baseline_deg) % 360.0)
    pose = pose_from_reading(reading, FRAME, vehicle)
    assert pose is not None
    assert math.hypot(pose.x - truth.x, pose.y - truth.y) < 1e-3
    assert abs(normalize_angle(pose.heading - truth.heading)) < 1e-6


def test_white_noise_statistics_match_the_receiver_specification():
    truth = Pose(30.0, 60.0, math.radians(30.0))
    readings = _run(_sim(GnssSimParams(), seed=7), 5000, truth)
    ex, ey = _antenna_errors(readings, truth)
    for e in (ex, ey):
        assert abs(e.mean()) < 1e-3
        assert e.std() == pytest.approx(0.015, rel=0.05)
        assert abs(_lag1(e)) < 0.05
    heights = np.array([r.height_m for r in readings])
    assert heights.mean() == pytest.approx(2.0, abs=2e-3)
    assert heights.std() == pytest.approx(0.030, rel=0.05)
    eh = _heading_errors_deg(readings, truth)
    assert abs(eh.mean()) < 0.02
    assert eh.std() == pytest.approx(0.3, rel=0.05)


def test_gauss_markov_noise_is_correlated_with_the_right_stationary_sigma():
    tau_s, rate_hz = 0.5, 10.0
    params = GnssSimParams(rate_hz=rate_hz, noise_correlation_s=tau_s)
    truth = Pose(30.0, 60.0, 0.0)
    readings = _run(_sim(params, seed=11), 50_000, truth)
    expected = math.exp(-1.0 / rate_hz / tau_s)
    ex, ey = _antenna_errors(readings, truth)
    for e in (ex, ey):
        assert _lag1(e) == pytest.approx(expected, abs=0.02)
        assert e.std() == pytest.approx(0.015, rel=0.05)
        assert abs(e.mean()) < 2e-3
    eh = _heading_errors_deg(readings, truth)
    assert _lag1(eh) == pytest.approx(expected, abs=0.02)
    assert eh.std() == pytest.approx(0.3, rel=0.05)


@pytest.mark.parametrize("rate_hz", [10.0, 20.0])
def test_readings_are_at_the_epochs_and_arrive_after_the_latency(rate_hz):
    params = replace(EXACT, rate_hz=rate_hz, latency_s=0.03)
    sim = _sim(params)
    truth = Pose(5.0, 5.0, 0.0)
    arrived: list[GnssReading] = []
    dt = 0.001
    for step in range(2001):  # 2 s of simulated time in 1 ms steps
        now = step * dt
        while sim.next_epoch_s <= now:
            sim.sample(sim.next_epoch_s, truth)
        for r in sim.poll(now):
            assert now - dt < r.received_s <= now + 1e-9  # arrives on the first poll after
            arrived.append(r)
    n = len(arrived)
    assert [r.t_s for r in arrived] == [k / rate_hz for k in range(n)]
    assert all(r.received_s == r.t_s + 0.03 for r in arrived)
    assert arrived[-1].t_s + 0.03 <= 2.0 < arrived[-1].t_s + 1.0 / rate_hz + 0.03


def test_poll_returns_each_reading_once_and_only_after_it_arrived():
    sim = _sim()
    sim.sample(0.0, Pose(0.0, 0.0, 0.0))
    sim.sample(0.1, Pose(0.0, 0.0, 0.0))
    assert sim.poll(0.029) == []
    assert [r.t_s for r in sim.poll(0.03)] == [0.0]
    assert sim.poll(0.1) == []
    assert [r.t_s for r in sim.poll(0.2)] == [0.1]
    assert sim.poll(10.0) == []


def test_epochs_must_increase():
    sim = _sim()
    sim.sample(1.0, Pose(0.0, 0.0, 0.0))
    assert sim.next_epoch_s == pytest.approx(1.1)
    with pytest.raises(ValueError, match="increase"):
        sim.sample(1.0, Pose(0.0, 0.0, 0.0))


def test_scripted_dropouts_change_the_quality_at_the_scripted_times():
    params = replace(
        GnssSimParams(),
        dropouts=(
            Dropout(1.0, 2.0, FixQuality.NONE),
            Dropout(3.0, 4.0, FixQuality.GPS),
            Dropout(5.0, 6.0, FixQuality.RTK_FLOAT),
            Dropout(5.5, 5.7, FixQuality.DGPS),  # overlapping: the worst wins
        ),
    )
    truth = Pose(20.0, 20.0, 1.0)
    readings = _run(_sim(params), 70, truth)

    def expected(t: float) -> FixQuality:
        if 1.0 <= t < 2.0:
            return FixQuality.NONE
        if 3.0 <= t < 4.0:
            return FixQuality.GPS
        if 5.5 <= t < 5.7:
            return FixQuality.DGPS
        if 5.0 <= t < 6.0:
            return FixQuality.RTK_FLOAT
        return FixQuality.RTK_FIXED

    assert [r.quality for r in readings] == [expected(r.t_s) for r in readings]
    by_t = {round(r.t_s, 6): r for r in readings}
    assert by_t[0.9].quality is FixQuality.RTK_FIXED
    assert by_t[1.0].quality is FixQuality.NONE
    assert by_t[2.0].quality is FixQuality.RTK_FIXED
    for r in readings:
        pose = pose_from_reading(r, FRAME, VEHICLE)
        if r.quality is FixQuality.NONE:
            assert math.isnan(r.lat_deg) and math.isnan(r.lon_deg) and math.isnan(r.height_m)
            assert math.isnan(r.heading_deg) and math.isnan(r.hdop)
            assert r.satellites == 0
            assert pose is None
        elif r.quality in (FixQuality.GPS, FixQuality.DGPS):
            # Position but no heading solution: navigation gets no pose.
            assert math.isfinite(r.lat_deg) and math.isnan(r.heading_deg)
            assert pose is None
        else:
            assert pose is not None and math.isfinite(r.heading_deg)
        assert is_good(r) == (r.quality is FixQuality.RTK_FIXED)


def test_degraded_quality_has_its_own_noise():
    params = replace(GnssSimParams(), nominal_quality=FixQuality.RTK_FLOAT)
    truth = Pose(30.0, 60.0, 0.0)
    readings = _run(_sim(params, seed=3), 5000, truth)
    ex, ey = _antenna_errors(readings, truth)
    assert ex.std() == pytest.approx(0.15, rel=0.05)
    assert ey.std() == pytest.approx(0.15, rel=0.05)


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 217.0])
def test_roll_moves_the_pose_to_the_right_of_the_robot(heading_deg):
    """Positive roll (left side up) tilts the 2 m mast to the right: the uncorrected pose lies
    2 m · sin(roll) ≈ 0.174 m to the right (−y of the vehicle) of the truth."""
    truth = Pose(50.0, 50.0, math.radians(heading_deg))
    roll = math.radians(5.0)
    (reading,) = _run(_sim(), 1, truth, roll=roll)
    pose = pose_from_reading(reading, FRAME, VEHICLE)
    assert pose is not None
    forward, left = _in_vehicle_frame(pose, truth)
    assert left == pytest.approx(-2.0 * math.sin(roll), abs=1e-3)
    assert left == pytest.approx(-0.174, abs=1e-3)
    assert forward == pytest.approx(0.0, abs=1e-3)
    assert abs(normalize_angle(pose.heading - truth.heading)) < 1e-6  # baseline along x


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 217.0])
def test_pitch_moves_the_pose_forward_when_the_nose_is_down(heading_deg):
    truth = Pose(50.0, 50.0, math.radians(heading_deg))
    pitch = math.radians(5.0)
    for sign in (1.0, -1.0):
        (reading,) = _run(_sim(), 1, truth, pitch=sign * pitch)
        pose = pose_from_reading(reading, FRAME, VEHICLE)
        assert pose is not None
        forward, left = _in_vehicle_frame(pose, truth)
        ax, _, az = VEHICLE.antenna1
        # Antenna 1 at (0.5, 0, 2.0): its horizontal offset becomes 0.5 cos θ + 2.0 sin θ.
        expected = ax * (math.cos(pitch) - 1.0) + sign * az * math.sin(pitch)
        assert forward == pytest.approx(expected, abs=1e-3)
        assert abs(forward) == pytest.approx(0.17, abs=0.01)
        assert math.copysign(1.0, forward) == sign  # nose down (+) → ahead of the truth
        assert left == pytest.approx(0.0, abs=1e-3)


def _in_vehicle_frame(pose: Pose, truth: Pose) -> tuple[float, float]:
    """The pose's offset from the truth, in the true vehicle frame (forward, left)."""
    dx, dy = pose.x - truth.x, pose.y - truth.y
    c, s = math.cos(truth.heading), math.sin(truth.heading)
    return c * dx + s * dy, -s * dx + c * dy


def test_same_seed_same_readings_different_seed_different_readings():
    params = replace(
        GnssSimParams(noise_correlation_s=1.0),
        dropouts=(Dropout(2.0, 3.0, FixQuality.NONE),),
    )
    truth = Pose(12.0, 34.0, 0.5)

    def readings(seed: int) -> list[str]:
        return [repr(r) for r in _run(_sim(params, seed), 50, truth, roll=0.01)]

    assert readings(5) == readings(5)
    assert readings(5) != readings(6)


def test_invalid_parameters_are_rejected():
    with pytest.raises(ValueError):
        GnssSimParams(rate_hz=0.0)
    with pytest.raises(ValueError):
        GnssSimParams(latency_s=-0.01)
    with pytest.raises(ValueError):
        GnssSimParams(sigma_rtk_fixed_m=-1.0)
    with pytest.raises(ValueError):
        Dropout(2.0, 1.0, FixQuality.NONE)
