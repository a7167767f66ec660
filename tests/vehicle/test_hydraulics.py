"""The hydraulic wheel module simulator: delays, rate limit, lag, stops, encoder, angle sensor."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import pytest

from rowpilot.vehicle.hydraulics import (
    WheelMeasurement,
    WheelModuleFaults,
    WheelModuleParams,
    WheelModuleSim,
)
from rowpilot.vehicle.params import VehicleParams

P = VehicleParams()
DT = 0.01


def sim(
    seed: int = 0,
    params: VehicleParams = P,
    initial_angle_rad: float = 0.0,
    module: WheelModuleParams | None = None,
) -> WheelModuleSim:
    return WheelModuleSim(params, DT, random.Random(seed), initial_angle_rad, module=module)


def run(m: WheelModuleSim, steps: int, steer: float = 0.0, drive: float = 0.0) -> None:
    for _ in range(steps):
        m.step(steer, drive)


def measure(m: WheelModuleSim) -> WheelMeasurement:
    meas = m.measurement()
    assert meas is not None
    return meas


def test_steering_delay_really_delays() -> None:
    m = sim()
    d = round(P.steering_delay_s / DT)
    angles = []
    for _ in range(d + 3):
        m.step(1.0, 0.0)
        angles.append(m.angle_rad)
    assert angles[:d] == [0.0] * d  # nothing moves for the whole delay
    assert angles[d] == pytest.approx(P.steering_rate_max_rad_s * DT, rel=1e-12)


def test_drive_delay_really_delays() -> None:
    m = sim()
    d = round(P.drive_delay_s / DT)
    speeds = []
    for _ in range(d + 2):
        m.step(0.0, 1.0)
        speeds.append(m.speed_mps)
    assert speeds[:d] == [0.0] * d
    assert speeds[d] > 0.0


def test_zero_delay_acts_at_once() -> None:
    m = sim(params=replace(P, steering_delay_s=0.0, drive_delay_s=0.0))
    m.step(0.5, 0.5)
    assert m.angle_rad == pytest.approx(0.5 * P.steering_rate_max_rad_s * DT)
    assert m.speed_mps > 0.0


def test_steering_rate_is_limited_and_valves_clamped() -> None:
    m = sim()
    d = round(P.steering_delay_s / DT)
    run(m, d, steer=7.0)  # clamped to 1
    a0 = m.angle_rad
    run(m, 100, steer=7.0)
    assert m.angle_rad - a0 == pytest.approx(P.steering_rate_max_rad_s * 1.0, rel=1e-9)
    m2 = sim()
    run(m2, d + 100, steer=-0.5)
    assert m2.angle_rad == pytest.approx(-0.5 * P.steering_rate_max_rad_s * 1.0, rel=1e-9)


def test_drive_lag_matches_exponential() -> None:
    m = sim()
    d = round(P.drive_delay_s / DT)
    target = 0.4 * P.max_wheel_speed_mps
    for k in range(1, 200):
        m.step(0.0, 0.4)
        n_active = max(0, k - d)
        expected = target * (1.0 - math.exp(-n_active * DT / P.drive_time_constant_s))
        assert m.speed_mps == pytest.approx(expected, rel=1e-9, abs=1e-12)
    m.step(0.0, 9.0)  # clamped to 1
    run(m, 300, drive=9.0)
    assert m.speed_mps == pytest.approx(P.max_wheel_speed_mps, rel=1e-6)


def test_mechanical_limit() -> None:
    limit = P.max_wheel_angle_rad + math.radians(5.0)
    m = sim()
    run(m, 400, steer=1.0)  # 60°/s for 4 s would be 240°
    assert m.angle_rad == pytest.approx(limit)
    run(m, 800, steer=-1.0)
    assert m.angle_rad == pytest.approx(-limit)
    assert sim(initial_angle_rad=4.0).angle_rad == pytest.approx(limit)
    m3 = sim(module=WheelModuleParams(mechanical_margin_rad=0.0))
    run(m3, 400, steer=1.0)
    assert m3.angle_rad == pytest.approx(P.max_wheel_angle_rad)


@pytest.mark.parametrize("valve", [0.15, -0.15, 0.7, 1.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pulse_count_matches_distance(valve: float, seed: int) -> None:
    m = sim(seed)
    steps = 1234
    run(m, steps, drive=valve)
    v = valve * P.max_wheel_speed_mps
    t = steps * DT - P.drive_delay_s
    tau = P.drive_time_constant_s
    distance = v * t - v * tau * (1.0 - math.exp(-t / tau))
    expected = distance / (2.0 * math.pi * P.wheel_radius_m) * P.encoder_ppr
    assert abs(m.pulses - expected) <= 1.0
    assert measure(m).pulses == m.pulses


@pytest.mark.parametrize("valve", [0.03, 0.05, 0.15, 0.5, 1.0, -0.15, -1.0])
def test_speed_estimate_within_one_percent_at_constant_speed(valve: float) -> None:
    m = sim(3)
    run(m, 300, drive=valve)
    v = m.speed_mps
    for _ in range(50):
        run(m, 7, drive=valve)
        assert measure(m).speed_mps == pytest.approx(v, rel=0.01)


def test_speed_reads_zero_before_two_pulses() -> None:
    m = sim(4)
    assert measure(m).speed_mps == 0.0
    while m.pulses < 1:
        m.step(0.0, 0.1)
    assert measure(m).speed_mps == 0.0  # one edge gives no period yet
    while m.pulses < 2:
        m.step(0.0, 0.1)
    assert measure(m).speed_mps > 0.0


@pytest.mark.parametrize(("valve", "max_delay_s"), [(0.15, 1.0), (0.025, 0.6), (-0.15, 1.0)])
def test_speed_reads_zero_after_stopping(valve: float, max_delay_s: float) -> None:
    m = sim(5)
    run(m, 300, drive=valve)
    assert abs(measure(m).speed_mps) > 0.0
    readings = []
    for _ in range(300):
        m.step(0.0, 0.0)
        readings.append(measure(m).speed_mps)
    first_zero = next(k for k, x in enumerate(readings) if x == 0.0)
    assert first_zero * DT <= max_delay_s
    assert all(x == 0.0 for x in readings[first_zero:])
    # while it decays the estimate never claims more than it read at speed
    assert all(abs(x) <= abs(valve) * P.max_wheel_speed_mps * 1.01 for x in readings)


def test_speed_estimate_decays_when_pulses_stop() -> None:
    # no lag and no delay: the wheel stops dead when the valve closes
    m = sim(6, params=replace(P, drive_time_constant_s=0.0, drive_delay_s=0.0))
    run(m, 300, drive=0.1)
    v = measure(m).speed_mps
    assert v == pytest.approx(0.2, rel=0.01)
    readings = []
    for _ in range(60):
        m.step(0.0, 0.0)
        readings.append(measure(m).speed_mps)
    nonzero = [x for x in readings if x != 0.0]
    assert nonzero[0] == pytest.approx(v)
    assert nonzero == sorted(nonzero, reverse=True)  # held, then decaying, then 0
    assert nonzero[-1] < v
    assert readings[-1] == 0.0


def test_speed_sign_follows_direction_after_reversal() -> None:
    m = sim(7)
    run(m, 200, drive=0.2)
    assert measure(m).speed_mps > 0.0
    run(m, 200, drive=-0.2)
    assert measure(m).speed_mps == pytest.approx(-0.4, rel=0.01)


@pytest.mark.parametrize("seed", range(8))
def test_angle_measurement_error_within_one_degree(seed: int) -> None:
    m = sim(seed, initial_angle_rad=-2.0)
    errors = []
    q = 0.25 * P.wheel_angle_accuracy_rad
    for k in range(900):
        m.step(0.5 if k < 800 else 0.0, 0.0)
        a = measure(m).angle_rad
        assert a / q == pytest.approx(round(a / q), abs=1e-6)  # on the 0.25° grid
        errors.append(a - m.angle_rad)
    assert max(abs(e) for e in errors) <= P.wheel_angle_accuracy_rad
    assert m.angle_rad > 2.0  # the sweep covered both sides of the range
    assert max(errors) - min(errors) > 0.0


def test_angle_offsets_differ_between_sensors() -> None:
    means = []
    for seed in range(20):
        m = sim(seed, initial_angle_rad=0.3)
        means.append(sum(measure(m).angle_rad - 0.3 for _ in range(200)) / 200)
    assert max(means) - min(means) > math.radians(0.4)
    assert max(abs(x) for x in means) <= math.radians(0.75)


def _trace(seed: int) -> list[WheelMeasurement | None]:
    m = sim(seed)
    out = []
    for k in range(500):
        m.step(math.sin(k * 0.01), 0.3 * math.cos(k * 0.02))
        if k % 5 == 0:
            out.append(m.measurement())
    return out


def test_deterministic_for_a_seed() -> None:
    assert _trace(42) == _trace(42)
    assert _trace(42) != _trace(43)


def test_silent_module_returns_none() -> None:
    m = sim()
    run(m, 100, steer=0.5, drive=0.2)
    m.faults = WheelModuleFaults(silent=True)
    assert m.measurement() is None
    run(m, 10, steer=0.5, drive=0.2)
    assert m.angle_rad > 0.0  # the wheel still moves
    m.faults = WheelModuleFaults()
    assert m.measurement() is not None


def test_slip_reduces_ground_speed_but_not_the_encoder() -> None:
    clean, slipping = sim(9), sim(9)
    slipping.faults = WheelModuleFaults(slip=0.25)
    run(clean, 500, drive=0.2)
    run(slipping, 500, drive=0.2)
    assert slipping.speed_mps == clean.speed_mps
    assert slipping.ground_speed_mps == pytest.approx(0.75 * clean.speed_mps)
    assert clean.ground_speed_mps == clean.speed_mps
    assert slipping.pulses == clean.pulses
    assert measure(slipping).speed_mps == measure(clean).speed_mps


def test_stuck_steering_does_not_move() -> None:
    m = sim(initial_angle_rad=0.2)
    m.faults = WheelModuleFaults(steering_stuck=True)
    run(m, 200, steer=1.0, drive=0.2)
    assert m.angle_rad == 0.2
    assert m.speed_mps > 0.0
    m.faults = WheelModuleFaults()
    run(m, 20, steer=1.0)
    assert m.angle_rad > 0.2


def test_time_is_steps_times_dt() -> None:
    m = sim()
    run(m, 1000)
    assert m.time_s == pytest.approx(10.0)
    with pytest.raises(ValueError):
        WheelModuleSim(P, 0.0, random.Random(0))
