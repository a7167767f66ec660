"""Roll compensation's parts: the simulated IMU (noise, bias, seeding), the terrain's roll and
pitch at a heading, the tilted lever arm taken back down to the ground, and GnssPose choosing
the receiver's attitude or the IMU's."""

from __future__ import annotations

import math
import random
import statistics
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rowpilot.geometry import FieldFrame, Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssPose, GnssReading, GnssSim, GnssSimParams, pose_from_reading
from rowpilot.sensors.imu import MAX_ATTITUDE_AGE_S, AttitudeReading, ImuParams, ImuSim
from rowpilot.sim.terrain import Terrain
from rowpilot.vehicle.params import VehicleParams

FRAME = FieldFrame(51.9876, 5.6612)
V = VehicleParams()
EXACT = GnssSimParams(sigma_rtk_fixed_m=0.0, heading_sigma_deg=0.0, latency_s=0.0)


def test_the_imu_has_its_bias_and_noise_and_the_seed_decides():
    p = ImuParams(
        roll_sigma_deg=0.05, pitch_sigma_deg=0.1, roll_bias_deg=0.03, pitch_bias_deg=-0.02
    )
    imu = ImuSim(p, random.Random(7))
    rolls, pitches = [], []
    for k in range(4000):
        r = imu.sample(k / 50.0, math.radians(5.0), 0.0)
        rolls.append(math.degrees(r.roll_rad) - 5.0)
        pitches.append(math.degrees(r.pitch_rad))
    assert statistics.fmean(rolls) == pytest.approx(0.03, abs=0.005)
    assert statistics.pstdev(rolls) == pytest.approx(0.05, rel=0.05)
    assert statistics.fmean(pitches) == pytest.approx(-0.02, abs=0.008)
    assert statistics.pstdev(pitches) == pytest.approx(0.1, rel=0.05)
    a, b = ImuSim(p, random.Random(7)), ImuSim(p, random.Random(7))
    assert [a.sample(k / 50.0, 0.1, 0.0) for k in range(5)] == [
        b.sample(k / 50.0, 0.1, 0.0) for k in range(5)
    ]


def test_the_latest_sample_is_the_one_taken_by_then_and_not_too_old():
    imu = ImuSim(ImuParams(), random.Random(0))
    assert imu.latest(0.0) is None
    imu.sample(0.0, 0.1, 0.0)
    second = imu.sample(0.02, 0.1, 0.0)
    assert imu.next_sample_s == pytest.approx(0.04)
    assert imu.latest(0.03) is second
    assert imu.latest(0.01).t_s == 0.0
    assert imu.latest(0.02 + MAX_ATTITUDE_AGE_S + 0.01) is None
    assert [r.t_s for r in imu.since(0.0)] == [0.02]


def test_a_side_slope_rolls_the_robot_one_way_and_back():
    t = Terrain.side_slope(5.0, pass_heading_rad=0.3)
    roll, pitch = t.attitude(0.3)
    assert roll == pytest.approx(math.radians(5.0)) and pitch == pytest.approx(0.0, abs=1e-12)
    roll, pitch = t.attitude(0.3 + math.pi)  # the pass back: right side up
    assert roll == pytest.approx(-math.radians(5.0)) and pitch == pytest.approx(0.0, abs=1e-12)
    roll, pitch = t.attitude(0.3 - math.pi / 2)  # facing downhill: nose down, level across
    assert roll == pytest.approx(0.0, abs=1e-12) and pitch == pytest.approx(math.radians(5.0))
    assert Terrain(roll_rad=0.1).attitude(2.0) == (0.1, 0.0)


@settings(max_examples=100, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    roll_deg=st.floats(-15.0, 15.0),
    pitch_deg=st.floats(-15.0, 15.0),
)
def test_the_tilted_lever_arm_is_taken_back_to_the_ground(heading, roll_deg, pitch_deg):
    """pose_from_reading with the true roll and pitch inverts the simulator's antenna geometry;
    without them a robot rolled by r is 2 m · sin r off to the side."""
    truth = Pose(12.0, -7.0, heading)
    sim = GnssSim(EXACT, V, FRAME, random.Random(0))
    roll, pitch = math.radians(roll_deg), math.radians(pitch_deg)
    sim.sample(0.0, truth, roll, pitch)
    (reading,) = sim.poll(0.0)
    est = pose_from_reading(reading, FRAME, V, roll, pitch)
    assert est is not None
    assert math.hypot(est.x - truth.x, est.y - truth.y) < 1e-4
    assert abs(math.remainder(est.heading - heading, math.tau)) < 1e-6
    raw = pose_from_reading(reading, FRAME, V)
    assert raw is not None
    lateral = -(raw.x - truth.x) * math.sin(heading) + (raw.y - truth.y) * math.cos(heading)
    assert lateral == pytest.approx(-2.0 * math.sin(roll), abs=1e-6)


@dataclass
class Epoch:
    roll_deg: float
    pitch_deg: float


class Source:
    """A GnssSource with epochs, fed by the test."""

    def __init__(self) -> None:
        self.pairs: list = []

    def poll(self, now_s: float) -> list[GnssReading]:
        return [r for _, r in self.poll_epochs(now_s)]

    def poll_epochs(self, now_s: float) -> list:
        out, self.pairs = self.pairs, []
        return out


class Imu:
    def __init__(self, roll: float | None) -> None:
        self.roll = roll

    def latest(self, now_s: float) -> AttitudeReading | None:
        return None if self.roll is None else AttitudeReading(now_s, self.roll, 0.0)


def _reading(roll: float) -> GnssReading:
    sim = GnssSim(EXACT, V, FRAME, random.Random(0))
    sim.sample(0.0, Pose(0.0, 0.0, 0.0), roll, 0.0)
    return sim.poll(0.0)[0]


def test_gnss_pose_takes_the_receivers_attitude_before_the_imus():
    roll = math.radians(5.0)
    src = Source()
    loc = GnssPose(FRAME, V, Imu(0.0))  # a wrong IMU: the receiver's HRP wins
    src.pairs = [(Epoch(5.0, 0.0), _reading(roll))]
    loc.update(src, 0.1)
    assert loc.pose is not None and abs(loc.pose.y) < 1e-4 and loc.compensated == 1
    loc = GnssPose(FRAME, V, Imu(roll))  # no roll in HRP (two antennas): the IMU's
    src.pairs = [(Epoch(math.nan, 0.0), _reading(roll))]
    loc.update(src, 0.1)
    assert loc.pose is not None and abs(loc.pose.y) < 1e-4
    assert loc.roll_rad == roll and loc.quality is FixQuality.RTK_FIXED
    loc = GnssPose(FRAME, V, Imu(None))  # nothing knows the roll: the paper's uncorrected pose
    src.pairs = [(None, _reading(roll))]
    loc.update(src, 0.1)
    assert loc.pose is not None and loc.pose.y == pytest.approx(-0.174, abs=1e-3)
    assert loc.uncompensated == 1 and loc.compensated == 0
    loc = GnssPose(FRAME, V, Imu(roll), roll_compensation=False)
    src.pairs = [(Epoch(5.0, 0.0), _reading(roll))]
    loc.update(src, 0.1)
    assert loc.pose is not None and loc.pose.y == pytest.approx(-0.174, abs=1e-3)
