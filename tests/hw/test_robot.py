"""The hardware robot end to end with real bytes: an NMEA log with corrupted, truncated and
garbage lines through ``HardwareRobot.sense`` (the pose from the good epochs, roll-compensated
with the receiver's HRP roll, then stale: poor quality), and the real robot's adapters with
their receive threads on a CAN bus (commands out, feedback and the IMU in, a silent module)."""

from __future__ import annotations

import math
import random
import threading
import time

import pytest

from rowpilot.geometry import FieldFrame, Pose
from rowpilot.hw.can_nodes import open_bus
from rowpilot.hw.nmea import sentence
from rowpilot.hw.robot import HardwareRobot, hardware_robot, parse_can, private_channel
from rowpilot.robot import Actuation, RemoteControl
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssSim, GnssSimParams
from rowpilot.sensors.imu import ImuParams, ImuSim
from rowpilot.sim.can_nodes import SimImuNode, SimWheelModuleNode
from rowpilot.sim.nmea_receiver import SimNmeaReceiver
from rowpilot.vehicle.hydraulics import WheelModuleSim
from rowpilot.vehicle.kinematics import STOP, WheelSetpoints
from rowpilot.vehicle.params import VehicleParams

FRAME = FieldFrame(51.9876, 5.6612)
V = VehicleParams()
ROLL = math.radians(5.0)
TRUTH = [Pose(10.0 + 0.03 * k, 20.0, 0.0) for k in range(30)]


def _log(tmp_path):
    """Thirty epochs of a robot rolled 5° (HRP carries the roll) with, among them, a bad
    checksum, a truncated sentence, garbage, a binary blob, a GSV and two glued sentences."""
    params = GnssSimParams(sigma_rtk_fixed_m=0.0, heading_sigma_deg=0.0, latency_s=0.0)
    sim = GnssSim(params, V, FRAME, random.Random(0))
    rx = SimNmeaReceiver(params)
    lines: list[bytes] = []
    for k, pose in enumerate(TRUTH):
        sim.sample(0.1 * k, pose, ROLL, 0.0)
        (r,) = sim.poll(0.1 * k)
        lines += rx.encode(r, roll_rad=ROLL).splitlines(keepends=True)
    bad = bytearray(lines[6 * 3 + 3])  # epoch 3's GST: one digit changed, checksum kept
    bad[20:21] = b"9" if bad[20:21] != b"9" else b"8"
    lines[6 * 3 + 3] = bytes(bad)
    lines[6 * 5 + 2] = lines[6 * 5 + 2][:14] + b"\r\n"  # epoch 5's VTG truncated
    lines.insert(6 * 7, b"hello receiver\r\n")
    lines.insert(6 * 9, b"\x00\xff\xfe\x10binary\x80\r\n")
    lines.insert(6 * 11, sentence("GPGSV,1,1,01,05,40,083,46").encode() + b"\r\n")
    lines[6 * 13 + 4] = lines[6 * 13 + 4].rstrip() + lines[6 * 13 + 5]  # HDT and HRP glued
    del lines[6 * 13 + 5]
    path = tmp_path / "run.nmea"
    path.write_bytes(b"".join(lines))
    return path


def _sense_until(robot: HardwareRobot, done, timeout_s: float = 5.0):  # type: ignore[no-untyped-def]
    seen = []
    end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < end:
        s = robot.sense(RemoteControl())
        if robot.last_reading is not last:
            last = robot.last_reading
            seen.append(s)
        if done(s):
            return seen, s
        time.sleep(0.005)
    raise AssertionError("timed out")


def test_a_log_with_bad_lines_through_the_hardware_robot(tmp_path):
    path = _log(tmp_path)
    robot = hardware_robot(
        FRAME, V, gnss_url=f"file://{path}?pace=0", can_spec=f"virtual:{private_channel()}"
    )
    loc = robot.localisation
    poses = []
    take = loc.take

    def spy(r, epoch=None):  # type: ignore[no-untyped-def]
        take(r, epoch)
        poses.append(loc.pose)

    loc.take = spy  # type: ignore[method-assign]
    try:
        assert isinstance(robot, HardwareRobot) and robot.truth() is None
        assert not robot.place(TRUTH[0])  # a real robot is driven there
        _, last = _sense_until(robot, lambda s: s.gnss_quality is FixQuality.NONE)
        stats = robot.gnss.stats  # type: ignore[attr-defined]
    finally:
        robot.close()
    # Every epoch comes through (the corrupted sentences are dropped, the epochs made up
    # without them), each pose on the ground under the rolled antennas to 1 mm.
    fixes = [p for p in poses if p is not None]
    assert len(fixes) == len(TRUTH) and poses[-1] is None  # the stale marker last
    for p, truth in zip(fixes, TRUTH, strict=True):
        assert math.hypot(p.x - truth.x, p.y - truth.y) < 1e-3, (p, truth)
    assert robot.localisation.compensated == len(TRUTH)
    assert stats.bad_checksum == 1 and stats.valid == 6 * len(TRUTH) - 2
    assert stats.unparsed >= 4  # truncated, garbage, the blob, GSV (a type not read)
    assert stats.other_types["GPGSV"] == 1
    # The log ended: stale after 0.5 s, which navigation perceives as poor quality.
    assert last.pose is None and last.gnss_quality is FixQuality.NONE
    assert last.gnss_age_s > 0.5


def test_the_real_robots_adapters_on_a_bus_with_their_threads(tmp_path):
    channel = private_channel()
    path = _log(tmp_path)
    robot = hardware_robot(
        FRAME, V, gnss_url=f"file://{path}?pace=0", can_spec=f"virtual:{channel}"
    )
    modules = [WheelModuleSim(V, 0.02, random.Random(i)) for i in range(4)]
    nodes = [
        SimWheelModuleNode(open_bus("virtual", channel), i, m, V, 0.02)
        for i, m in enumerate(modules)
    ]
    imu = ImuSim(ImuParams(roll_sigma_deg=0.0, roll_bias_deg=0.0), random.Random(0))
    imu_node = SimImuNode(open_bus("virtual", channel), imu)
    stop = threading.Event()

    def controllers() -> None:  # the modules' micro-controllers, at 50 Hz of wall time
        t0 = time.monotonic()
        while not stop.is_set():
            t = time.monotonic() - t0
            imu.sample(t, ROLL, 0.0)
            for n in nodes:
                n.step(t)
            imu_node.step(t)
            stop.wait(0.02)

    thread = threading.Thread(target=controllers, daemon=True)
    thread.start()
    try:
        time.sleep(0.3)
        s = robot.sense(RemoteControl())
        assert all(w is not None for w in s.wheels) and max(s.wheel_silence_s) < 0.1
        att = robot.imu.latest(robot.now())  # type: ignore[union-attr]
        assert att is not None and att.roll_rad == pytest.approx(ROLL, abs=1e-4)
        sp = WheelSetpoints((0.1, 0.1, -0.1, -0.1), (0.3, 0.3, 0.3, 0.3))
        act = Actuation([0.2] * 4, [0.4] * 4, 0, {"manual": True}, sp, None, None, STOP)
        robot.actuate(act)
        time.sleep(0.1)
        assert all(n.mode == "valves" and n.valves == pytest.approx((0.2, 0.4)) for n in nodes)
        assert nodes[2].command.angle_rad == pytest.approx(-0.1, abs=1e-4)
        robot.neutral()
        time.sleep(0.1)
        assert all(n.valves == (0.0, 0.0) for n in nodes)
        nodes[3].silent = True
        time.sleep(0.35)
        s = robot.sense(RemoteControl())
        assert s.wheels[3] is None and s.wheel_silence_s[3] > 0.2
        assert max(s.wheel_silence_s[:3]) < 0.1
    finally:
        stop.set()
        thread.join()
        robot.close()
        for n in (*nodes, imu_node):
            n.close()


@pytest.mark.parametrize(
    "spec, message",
    [("can0", "expected INTERFACE:CHANNEL"), ("socketcan:", "expected"), (":x", "expected")],
)
def test_a_bus_is_interface_and_channel(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_can(spec)
    assert parse_can("slcan:/dev/ttyACM0") == ("slcan", "/dev/ttyACM0")
