"""Closed-loop wheel control against the hydraulic module: step responses at 10 and 20 Hz."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

import pytest

from rowpilot.vehicle.hydraulics import WheelMeasurement, WheelModuleParams, WheelModuleSim
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vehicle.wheel_control import WheelAnglePSmith, WheelSpeedPI

P = VehicleParams()
DT = 0.01  # dynamics step
RATES = [0.05, 0.1]  # control periods: 20 Hz and 10 Hz
SEEDS = range(8)


@dataclass
class StepResponse:
    settle_s: float  # last time the true value was outside the band
    overshoot: float  # furthest excursion beyond the setpoint in the step's direction (≥ 0)
    mean_error: float  # mean of true − setpoint over the last `tail_s`
    valves: list[float]


def measure(m: WheelModuleSim) -> WheelMeasurement:
    meas = m.measurement()
    assert meas is not None
    return meas


def steer_step(
    step_rad: float,
    control_dt: float,
    seed: int,
    *,
    model: VehicleParams = P,
    kp: float | None = None,
    duration_s: float = 4.0,
    band_rad: float = math.radians(1.0),
) -> StepResponse:
    m = WheelModuleSim(P, DT, random.Random(seed))
    c = (
        WheelAnglePSmith(model, control_dt)
        if kp is None
        else WheelAnglePSmith(model, control_dt, kp)
    )
    n = round(control_dt / DT)
    settle, over, valves, tail = 0.0, 0.0, [], []
    sign = 1.0 if step_rad >= 0.0 else -1.0
    target = max(-P.max_wheel_angle_rad, min(P.max_wheel_angle_rad, step_rad))
    k = 0
    while k * DT < duration_s - 1e-9:
        u = c.update(step_rad, measure(m).angle_rad)
        valves.append(u)
        for _ in range(n):
            m.step(u, 0.0)
            k += 1
            e = m.angle_rad - target
            if abs(e) > band_rad:
                settle = k * DT
            over = max(over, sign * e)
            if k * DT > duration_s - 1.0:
                tail.append(e)
    return StepResponse(settle, over, sum(tail) / len(tail), valves)


def speed_step(
    setpoint_mps: float,
    control_dt: float,
    seed: int,
    *,
    flow_gain: float = 1.0,
    duration_s: float = 6.0,
    tail_s: float = 5.0,
    band_mps: float = 0.01,
) -> StepResponse:
    m = WheelModuleSim(
        P, DT, random.Random(seed), module=WheelModuleParams(drive_flow_gain=flow_gain)
    )
    c = WheelSpeedPI(P, control_dt)
    n = round(control_dt / DT)
    settle, over, valves, tail = 0.0, 0.0, [], []
    k = 0
    while k * DT < duration_s - 1e-9:
        u = c.update(setpoint_mps, measure(m).speed_mps)
        valves.append(u)
        for _ in range(n):
            m.step(0.0, u)
            k += 1
            e = m.speed_mps - setpoint_mps
            if abs(e) > band_mps:
                settle = k * DT
            over = max(over, e)
            if k * DT > duration_s - tail_s:
                tail.append(e)
    return StepResponse(settle, over, sum(tail) / len(tail), valves)


# --- wheel angle: P + Smith predictor ---------------------------------------------------------


@pytest.mark.parametrize("control_dt", RATES)
@pytest.mark.parametrize("step_deg", [20.0, -20.0])
def test_steering_step_20deg(control_dt: float, step_deg: float) -> None:
    for seed in SEEDS:
        r = steer_step(math.radians(step_deg), control_dt, seed)
        assert r.settle_s <= 1.0, seed
        assert r.overshoot <= math.radians(1.5), seed
        assert abs(r.mean_error) <= math.radians(1.0), seed
        assert all(-1.0 <= u <= 1.0 for u in r.valves)


@pytest.mark.parametrize("control_dt", RATES)
@pytest.mark.parametrize("step_deg", [90.0, -90.0])
def test_steering_step_90deg(control_dt: float, step_deg: float) -> None:
    for seed in SEEDS:
        r = steer_step(math.radians(step_deg), control_dt, seed)
        assert r.settle_s <= 2.5, seed
        assert r.overshoot <= math.radians(1.5), seed


@pytest.mark.parametrize("control_dt", RATES)
def test_smith_predictor_beats_plain_p_with_the_same_gain(control_dt: float) -> None:
    # the plain P controller is the same controller whose model has no delay
    plain = replace(P, steering_delay_s=0.0)
    smith_over, p_over = [], []
    for seed in SEEDS:
        s = steer_step(math.radians(20.0), control_dt, seed)
        p = steer_step(math.radians(20.0), control_dt, seed, model=plain)
        assert s.overshoot < p.overshoot, seed
        smith_over.append(s.overshoot)
        p_over.append(p.overshoot)
    # the offset of the angle sensor (≤ 0.5°) is common to both; the rest is the delay
    assert sum(p_over) / len(p_over) - sum(smith_over) / len(smith_over) > math.radians(0.25)
    assert max(p_over) > math.radians(1.0)
    assert max(smith_over) < math.radians(0.75)


def test_angle_setpoint_is_clamped_to_the_control_limit() -> None:
    r = steer_step(math.radians(150.0), 0.05, 0, duration_s=5.0)
    assert r.settle_s <= 3.0  # settles at 111°, the mechanical stop (116°) is never reached
    assert abs(r.mean_error) <= math.radians(1.0)
    c = WheelAnglePSmith(P, 0.05)
    assert c.update(-10.0, -P.max_wheel_angle_rad) == 0.0


def test_smith_model_and_reset() -> None:
    rate = P.steering_rate_max_rad_s
    c = WheelAnglePSmith(P, 0.05, kp=2.0)
    u1 = c.update(0.5, 0.0)
    assert u1 == 1.0  # 2 × 0.5 clamped
    assert c.model_rad == pytest.approx(rate * 0.05)
    # the delay is 0.06 s = 1.2 periods; the prediction adds what is commanded but not arrived:
    # at t = 0.05 all of u1 (it acts over 0.06–0.11 s)
    u2 = c.update(0.5, 0.0)
    assert u2 == pytest.approx(2.0 * (0.5 - rate * 0.05 * u1))
    # at t = 0.1 the last 0.01 s of u1 and all of u2
    u3 = c.update(0.2, 0.0)
    assert u3 == pytest.approx(2.0 * (0.2 - rate * (0.01 * u1 + 0.05 * u2)))
    c.reset(0.3)
    assert c.model_rad == 0.3
    assert c.update(0.4, 0.3) == pytest.approx(2.0 * 0.1)
    # with the delay a whole number of periods the model is a plain delay of that many steps
    c = WheelAnglePSmith(replace(P, steering_delay_s=0.1), 0.05, kp=2.0)
    v1 = c.update(0.5, 0.0)
    v2 = c.update(0.5, 0.0)
    v3 = c.update(0.5, 0.0)
    assert v3 == pytest.approx(2.0 * (0.5 - rate * 0.05 * (v1 + v2)))


# --- wheel speed: PI --------------------------------------------------------------------------


@pytest.mark.parametrize("control_dt", RATES)
def test_speed_step_to_0_3(control_dt: float) -> None:
    for seed in SEEDS:
        r = speed_step(0.3, control_dt, seed)
        assert r.settle_s <= 1.0, seed
        assert abs(r.mean_error) <= 0.005, seed
        assert r.overshoot <= 0.01, seed


@pytest.mark.parametrize("control_dt", RATES)
@pytest.mark.parametrize("flow_gain", [0.85, 1.15])
def test_integral_action_removes_a_valve_mismatch(control_dt: float, flow_gain: float) -> None:
    for seed in SEEDS[:4]:
        # the feed-forward alone would be 15 % (0.045 m/s) off
        r = speed_step(0.3, control_dt, seed, flow_gain=flow_gain, duration_s=6.0, tail_s=3.0)
        assert r.settle_s <= 2.0, seed
        assert abs(r.mean_error) <= 0.002, seed


@pytest.mark.parametrize("setpoint", [-0.3, 0.06, 0.1, 1.0])
def test_speed_other_setpoints(setpoint: float) -> None:
    for control_dt in RATES:
        r = speed_step(setpoint, control_dt, 1, flow_gain=0.9, duration_s=8.0, tail_s=4.0)
        assert abs(r.mean_error) <= 0.002 + 0.01 * abs(setpoint)


def test_zero_setpoint_is_neutral_and_clears_the_integral() -> None:
    c = WheelSpeedPI(P, 0.05)
    for _ in range(40):
        c.update(0.3, 0.25)
    assert c.integral > 0.0
    assert c.update(0.0, 0.2) == 0.0
    assert c.integral == 0.0


def test_speed_anti_windup() -> None:
    c = WheelSpeedPI(P, 0.05)
    # unreachable setpoint: the valve saturates and the integrator must not wind up
    for _ in range(400):
        assert c.update(3.0, 1.9) == 1.0
    assert c.integral <= 0.1
    for _ in range(400):
        assert c.update(-3.0, -1.9) == -1.0
    assert c.integral >= -0.1
    c.reset()
    assert c.integral == 0.0
    assert c.reference_mps == 0.0


def test_speed_correction_frozen_while_measurement_reads_zero() -> None:
    c = WheelSpeedPI(P, 0.05)
    valves = [c.update(0.3, 0.0) for _ in range(40)]
    assert valves == [pytest.approx(0.3 / P.max_wheel_speed_mps)] * 40
    assert c.integral == 0.0
