"""The simulator through the hardware robot's paths: the receiver through NMEA 0183 bytes
(``--gnss-nmea``) and the wheel modules, hitch, lamps and IMU over python-can's virtual bus
(``--can``) — deterministic, with the figures of the direct path; and a wheel module that goes
silent on the bus stops the robot."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rowpilot.field.io import load_field
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.sim.protocol_robot import ProtocolSimRobot

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"


@pytest.fixture(scope="module")
def example():
    return load_field(EXAMPLE)


def _run(example, **kw):
    result = Simulation(example, SimConfig(seed=3, passes=1, **kw)).run()
    return result, build_report(result)


def _close(a: dict, b: dict, std_cm: float, mean_cm: float, max_cm: float) -> None:
    for key in ("lateral_error_cm", "true_lateral_error_cm"):
        x, y = a[key], b[key]
        assert x["std"] == pytest.approx(y["std"], abs=std_cm), key
        assert x["mean"] == pytest.approx(y["mean"], abs=mean_cm), key
        assert max(-x["min"], x["max"]) == pytest.approx(max(-y["min"], y["max"]), abs=max_cm)


def test_the_receiver_through_nmea_bytes_gives_the_direct_figures(example):
    direct, d = _run(example)
    nmea, n = _run(example, gnss_nmea=True)
    again, _ = _run(example, gnss_nmea=True)
    assert n["settings"]["gnss_nmea"] and n["passes_completed"] == 1 == d["passes_completed"]
    assert nmea.samples.est_x == again.samples.est_x  # same seed, same run
    assert nmea.samples.x == again.samples.x
    _close(n["passes"][0], d["passes"][0], std_cm=0.1, mean_cm=0.1, max_cm=0.6)
    # Same readings, to the sentences' resolution (0.2 mm, 0.001°): the first tick's pose.
    assert nmea.samples.est_x[0] == pytest.approx(direct.samples.est_x[0], abs=5e-4)
    assert nmea.samples.est_heading[0] == pytest.approx(direct.samples.est_heading[0], abs=1e-4)


def test_the_wheel_modules_over_the_virtual_bus_give_the_direct_figures(example):
    # 40 s of the first pass (the bus costs: python-can's virtual bus copies every frame).
    _, d = _run(example, max_time_s=40.0)
    can_a, c = _run(example, max_time_s=40.0, can=True, gnss_nmea=True)
    can_b, _ = _run(example, max_time_s=40.0, can=True, gnss_nmea=True)
    assert c["settings"]["can"]
    assert can_a.samples.x == can_b.samples.x and can_a.samples.y == can_b.samples.y
    _close(c["passes"][0], d["passes"][0], std_cm=0.2, mean_cm=0.2, max_cm=1.0)
    assert min(can_a.samples.speed[-50:]) > 0.28  # driving at its 0.3 m/s


def test_a_wheel_module_silent_on_the_bus_stops_the_robot(example):
    sim = Simulation(example, SimConfig(seed=2, passes=1, can=True))
    robot = sim.robot
    assert isinstance(robot, ProtocolSimRobot)
    node = robot.nodes.wheels[2]
    t_fault = t_zero = t_still = None
    try:
        while robot.now() < 13.0:
            if t_fault is None and robot.now() >= 10.0:
                assert sim.speed_mps > 0.28
                node.silent = True  # its last frame went out on the step before
                t_fault = robot.now()
            act = sim.tick()
            if t_fault is not None:
                if t_zero is None and not any(act.setpoints.speeds_mps):
                    t_zero = robot.now()
                speeds = [abs(m.ground_speed_mps) for m in robot.modules]
                if t_zero is not None and t_still is None and max(speeds) < 0.01:
                    t_still = robot.now()
            robot.advance_period()
    finally:
        sim.close()
    assert t_fault is not None and t_zero is not None and t_still is not None
    assert "can" in sim.navigator.stop_emergency.active
    assert "wheel module 2 silent" in sim.navigator.stop_emergency.active["can"]
    # Silent for more than 200 ms, seen at the next 10 Hz tick: zero setpoints within 300 ms;
    # the hydraulic drives (40 ms delay, 0.15 s lag) need some 0.6 s more to stand still.
    assert t_zero - t_fault <= 0.3 + 1e-9
    assert t_still - t_fault <= 1.0
    assert math.isclose(node.feedback_sent, round(10.04 / 0.02), abs_tol=2)
