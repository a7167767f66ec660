"""One hydraulic wheel module of the weeding robot (paper §2.1, §2.2), simulated per time step.

Each of the four modules has a fixed-displacement drive motor fed by a proportional valve and a
steering motor that turns the wheel through a 1:73.56 planetary reduction. The load-sensing
pump keeps the pressure drop over the valves constant, so a valve opening sets an oil flow and
therefore a speed regardless of load:

* steering: the valve sets the steering *rate*, ``steer_valve × steering_rate_max``, after a
  transport delay; the angle integrates it. The paper limits the angle to ±111° in the control
  software only; the simulator adds a hard stop a few degrees beyond that so a runaway
  controller cannot wind the wheel round.
* drive: the valve sets a target wheel speed, ``drive_valve × max_wheel_speed``, after a
  transport delay; the wheel follows with a first-order lag (exact discrete form).

Sensors (§2.2): a cogwheel in the rim with two magneto-resistive sensors gives 100 pulses per
revolution with the direction resolved; the module's micro-controller timestamps every pulse
edge (as a capture timer would) and reports the speed as pulse distance over the time between
the last two edges. The wheel angle sensor is accurate to 1°.

Time passes only through :meth:`WheelModuleSim.step`; the only randomness (encoder phase,
angle sensor offset and noise) comes from the ``random.Random`` handed in.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from rowpilot.vehicle.params import VehicleParams

_INF = math.inf


@dataclass(frozen=True, slots=True)
class WheelModuleFaults:
    """Faults that can be injected into a wheel module.

    Attributes:
        silent: the module stops reporting (its CAN node is silent): ``measurement()`` returns
            None while the wheel itself keeps obeying its valves.
        slip: fraction of the wheel surface speed lost to ground slip; the module's contribution
            to the body motion is ``(1 − slip)·speed`` while the encoder still counts the full
            wheel rotation.
        steering_stuck: the steering motor does not move, whatever the valve says.
    """

    silent: bool = False
    slip: float = 0.0
    steering_stuck: bool = False


NO_FAULTS = WheelModuleFaults()


@dataclass(frozen=True, slots=True)
class WheelModuleParams:
    """Simulator figures for a wheel module that VehicleParams does not hold (all assumptions).

    The angle sensor model: reading = quantise(true + offset + noise), with a fixed per-sensor
    offset drawn once uniformly in ±``angle_offset_frac``·accuracy, fresh uniform noise in
    ±``angle_noise_frac``·accuracy per reading and quantisation to ``angle_quantum_frac``·accuracy.
    With the defaults the worst-case error is (0.5 + 0.25 + 0.125)·1° = 0.875°, inside the 1°
    accuracy of §2.2.

    Attributes:
        mechanical_margin_rad: hard stop beyond the ±111° control limit (the paper has no
            mechanical stop; this keeps a runaway controller from winding the wheel round).
        angle_offset_frac: fixed offset bound of the angle sensor, as a fraction of its accuracy.
        angle_noise_frac: per-reading uniform noise bound, as a fraction of the accuracy.
        angle_quantum_frac: quantisation step of the reading, as a fraction of the accuracy.
        speed_timeout_s: without a pulse edge for this long the speed reads 0; the lowest speed
            that reads non-zero is one pulse distance over this time (about 0.047 m/s).
        drive_flow_gain: actual speed per valve opening relative to max_wheel_speed (1.0 is the
            nominal valve the controllers' feed-forward assumes; a worn pump or leaky motor
            gives less, which the speed controller's integral action has to remove).
    """

    mechanical_margin_rad: float = math.radians(5.0)
    angle_offset_frac: float = 0.5
    angle_noise_frac: float = 0.25
    angle_quantum_frac: float = 0.25
    speed_timeout_s: float = 0.5
    drive_flow_gain: float = 1.0


@dataclass(frozen=True, slots=True)
class WheelMeasurement:
    """What a wheel module's micro-controller reports on the CAN bus.

    Attributes:
        angle_rad: measured wheel angle (1° accuracy).
        speed_mps: wheel surface speed from the pulse period, signed by the direction.
        pulses: signed cumulative pulse count since start (100 per revolution).
    """

    angle_rad: float
    speed_mps: float
    pulses: int


class WheelModuleSim:
    """A hydraulic wheel module: steering and drive valves in, wheel motion and sensors out.

    Args:
        params: vehicle figures (delays, rates, limits, encoder, wheel radius).
        dt_s: the fixed time step of :meth:`step`.
        rng: source of the encoder's initial phase and the angle sensor's offset and noise.
        initial_angle_rad: the wheel angle at start.
        module: simulator figures not in VehicleParams; defaults if None.
    """

    __slots__ = (
        "_angle",
        "_angle_lim",
        "_angle_noise",
        "_angle_offset",
        "_angle_q",
        "_dbuf",
        "_dist_dt",
        "_dist_tau",
        "_dt",
        "_faults",
        "_inv_pd",
        "_lag",
        "_last_dir",
        "_last_edge_s",
        "_n",
        "_pd",
        "_period_s",
        "_phase",
        "_pulses",
        "_rate_dt",
        "_rng",
        "_sbuf",
        "_slip",
        "_speed",
        "_stuck",
        "_timeout",
        "_vmax",
    )

    def __init__(
        self,
        params: VehicleParams,
        dt_s: float,
        rng: random.Random,
        initial_angle_rad: float = 0.0,
        *,
        module: WheelModuleParams | None = None,
    ) -> None:
        if dt_s <= 0.0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        mp = module if module is not None else WheelModuleParams()
        self._dt = dt_s
        self._rng = rng
        # Steering: rate per step, a delay line of round(delay / dt) steps.
        self._rate_dt = params.steering_rate_max_rad_s * dt_s
        self._angle_lim = params.max_wheel_angle_rad + mp.mechanical_margin_rad
        self._angle = max(-self._angle_lim, min(self._angle_lim, initial_angle_rad))
        self._sbuf: deque[float] = deque([0.0] * max(0, round(params.steering_delay_s / dt_s)))
        # Drive: target speed per valve, delay buffer, exact first-order lag and its integral.
        self._vmax = params.max_wheel_speed_mps * mp.drive_flow_gain
        self._dbuf: deque[float] = deque([0.0] * max(0, round(params.drive_delay_s / dt_s)))
        tau = params.drive_time_constant_s
        if tau > 0.0:
            self._lag = math.exp(-dt_s / tau)
            self._dist_tau = tau * (1.0 - self._lag)
        else:
            self._lag = 0.0
            self._dist_tau = 0.0
        self._dist_dt = dt_s
        self._speed = 0.0
        # Encoder: phase within the current pulse in [0, 1), cumulative count, edge timing.
        self._pd = 2.0 * math.pi * params.wheel_radius_m / params.encoder_ppr
        self._inv_pd = 1.0 / self._pd
        self._phase = rng.random()
        self._pulses = 0
        self._n = 0
        self._last_edge_s = -_INF
        self._period_s = _INF
        self._last_dir = 0
        self._timeout = mp.speed_timeout_s
        # Angle sensor.
        acc = params.wheel_angle_accuracy_rad
        self._angle_offset = rng.uniform(-mp.angle_offset_frac, mp.angle_offset_frac) * acc
        self._angle_noise = mp.angle_noise_frac * acc
        self._angle_q = mp.angle_quantum_frac * acc
        self._faults = NO_FAULTS
        self._slip = 0.0
        self._stuck = False

    @property
    def faults(self) -> WheelModuleFaults:
        """The injected faults; assign a new WheelModuleFaults to change them."""
        return self._faults

    @faults.setter
    def faults(self, value: WheelModuleFaults) -> None:
        self._faults = value
        self._slip = value.slip
        self._stuck = value.steering_stuck

    @property
    def angle_rad(self) -> float:
        """True wheel angle."""
        return self._angle

    @property
    def speed_mps(self) -> float:
        """True wheel surface speed (what the encoder sees)."""
        return self._speed

    @property
    def ground_speed_mps(self) -> float:
        """The wheel's speed over the ground, (1 − slip)·speed."""
        return (1.0 - self._slip) * self._speed

    @property
    def time_s(self) -> float:
        """Simulated time since start (steps × dt)."""
        return self._n * self._dt

    @property
    def pulses(self) -> int:
        """Signed cumulative encoder pulse count."""
        return self._pulses

    @property
    def pulse_distance_m(self) -> float:
        """Wheel surface distance per encoder pulse."""
        return self._pd

    def step(self, steer_valve: float, drive_valve: float) -> None:
        """Advance one time step with both valves held.

        Args:
            steer_valve: steering valve opening in [−1, 1] (clamped); sets the steering rate.
            drive_valve: drive valve opening in [−1, 1] (clamped); sets the target speed.
        """
        if steer_valve > 1.0:
            steer_valve = 1.0
        elif steer_valve < -1.0:
            steer_valve = -1.0
        if drive_valve > 1.0:
            drive_valve = 1.0
        elif drive_valve < -1.0:
            drive_valve = -1.0
        # Delay lines: deques holding the last d inputs (append the new, pop the one d steps
        # old; measured faster than a list ring buffer with an index).
        q = self._sbuf
        q.append(steer_valve)
        u = q.popleft()
        q = self._dbuf
        q.append(drive_valve)
        w = q.popleft()
        # Steering: integrate the rate, hard stop.
        if u != 0.0 and not self._stuck:
            a = self._angle + u * self._rate_dt
            lim = self._angle_lim
            if a > lim:
                a = lim
            elif a < -lim:
                a = -lim
            self._angle = a
        # Drive: exact first-order lag towards the target; distance is its exact integral.
        target = w * self._vmax
        dv = self._speed - target
        self._speed = target + dv * self._lag
        ph0 = self._phase
        ph1 = ph0 + (target * self._dist_dt + dv * self._dist_tau) * self._inv_pd
        self._n += 1
        if 0.0 <= ph1 < 1.0:
            self._phase = ph1
        else:
            self._edges(ph0, ph1)

    def _edges(self, ph0: float, ph1: float) -> None:
        """Count the pulse edges crossed in the step just taken and time the last of them.

        ph0 in [0, 1) is the phase at the start of the step, ph1 outside [0, 1) at its end;
        the edge time is interpolated linearly within the step, as a capture timer records it.
        """
        k = math.floor(ph1)
        dph = ph1 - ph0
        if k > 0:  # forward: edges at 1..k, the last at k
            n_edges = k
            direction = 1
            frac = (k - ph0) / dph
        else:  # backward: edges at 0..k+1, the last at k+1
            n_edges = -k
            direction = -1
            frac = (k + 1 - ph0) / dph
        t_edge = (self._n - 1 + frac) * self._dt
        if n_edges >= 2:
            self._period_s = self._dt / abs(dph)
        elif direction == self._last_dir:
            self._period_s = t_edge - self._last_edge_s
        else:  # first edge, or the wheel reversed: no valid period yet
            self._period_s = _INF
        self._last_edge_s = t_edge
        self._last_dir = direction
        self._pulses += k
        self._phase = ph1 - k

    def measured_speed_mps(self) -> float:
        """The pulse-period speed estimate now.

        Pulse distance over the time between the last two edges, signed by the direction of
        the last edge. When the next edge is overdue (longer than the last period) the estimate
        decays as pulse distance over the time since the last edge, an upper bound of the
        average speed since then, and reads 0 after ``speed_timeout_s`` without an edge or
        until two edges in the same direction have been seen after a reversal.
        """
        period = self._period_s
        if period == _INF:
            return 0.0
        since = self._n * self._dt - self._last_edge_s
        if since > self._timeout:
            return 0.0
        v = self._pd / (period if since <= period else since)
        return v if self._last_dir > 0 else -v

    def measured_angle_rad(self) -> float:
        """One reading of the angle sensor: true angle plus offset and noise, quantised."""
        x = self._angle + self._angle_offset
        if self._angle_noise > 0.0:
            x += self._rng.uniform(-self._angle_noise, self._angle_noise)
        q = self._angle_q
        return math.floor(x / q + 0.5) * q if q > 0.0 else x

    def measurement(self) -> WheelMeasurement | None:
        """What the module reports now, or None if it is silent (CAN fault).

        Returns:
            Measured angle, pulse-period speed and cumulative pulse count.
        """
        if self._faults.silent:
            return None
        return WheelMeasurement(self.measured_angle_rad(), self.measured_speed_mps(), self._pulses)
