"""Low-level wheel control (paper §3.6, WheelSpeedControl and WheelAngleControl).

"Wheel speed control was carried out by one PI controller per wheel. Wheel angle control was
carried out by a P controller combined with a Smith predictor to compensate for time delays."

Both controllers run at the control rate ``dt_s`` and return a valve opening in [−1, 1] that
is held until the next update (zero-order hold).
"""

from __future__ import annotations

import math
from collections import deque

from rowpilot.vehicle.params import VehicleParams


class WheelSpeedPI:
    """PI speed controller of one wheel, with feed-forward, a reference model and anti-windup.

    The load-sensing hydraulics make the valve opening set the speed nearly on its own, so the
    valve is the feed-forward setpoint / max_wheel_speed plus a PI correction that removes what
    the feed-forward gets wrong (valve and pump tolerances). The correction is shaped around
    the pulse-period speed measurement, which is stale by up to a pulse period (0.08 s at
    0.3 m/s, 0.4 s at 0.06 m/s) and reads exactly 0 until the second pulse after a start:

    * the error is e = r − measured, where r is the speed the wheel is expected to have (the
      setpoint through a first-order reference model with the drive's time constant plus
      delay), so a setpoint step gives no proportional kick;
    * kp and ki are scaled by min(1, |setpoint| / full_gain_speed_mps): the measurement's
      update rate is proportional to the speed, and so must the loop's bandwidth be;
    * a reading of exactly 0 while the setpoint is not 0 carries no information (the wheel is
      slower than the sensor resolves, or has not passed two pulses yet): the correction is
      then frozen at its integral;
    * anti-windup by conditional integration: the integrator runs only while the reference has
      settled (|setpoint − r| ≤ integrate_band·|setpoint| + 0.005 m/s), never while the output
      is saturated in the direction of the error, and is itself bounded to ±1.

    A zero setpoint puts the valve in neutral and clears the integrator (the motor holds with
    a neutral valve).

    Args:
        params: vehicle figures (max wheel speed for the feed-forward, drive lag and delay for
            the reference model).
        dt_s: control period.
        kp: proportional gain, valve per m/s (at or above full_gain_speed_mps).
        ki: integral gain, valve per metre (at or above full_gain_speed_mps).
        integrate_band: relative band around the setpoint the reference must be in for the
            integrator to run.
        full_gain_speed_mps: below this setpoint speed the gains shrink proportionally.
    """

    __slots__ = ("_band", "_ff", "_full", "_i", "_ki_dt", "_r", "_ref", "kp")

    def __init__(
        self,
        params: VehicleParams,
        dt_s: float,
        kp: float = 0.1,
        ki: float = 2.0,
        *,
        integrate_band: float = 0.02,
        full_gain_speed_mps: float = 0.3,
    ) -> None:
        if dt_s <= 0.0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        if full_gain_speed_mps <= 0.0:
            raise ValueError(f"full_gain_speed_mps must be positive, got {full_gain_speed_mps}")
        self._ff = 1.0 / params.max_wheel_speed_mps
        self.kp = kp
        self._ki_dt = ki * dt_s
        self._band = integrate_band
        self._full = full_gain_speed_mps
        tau = params.drive_time_constant_s + params.drive_delay_s
        self._ref = math.exp(-dt_s / tau) if tau > 0.0 else 0.0
        self._r = 0.0
        self._i = 0.0

    @property
    def integral(self) -> float:
        """The integrator's contribution to the valve."""
        return self._i

    @property
    def reference_mps(self) -> float:
        """The speed the reference model expects the wheel to have now."""
        return self._r

    def reset(self, speed_mps: float = 0.0) -> None:
        """Clear the integrator; the reference model restarts at ``speed_mps``."""
        self._i = 0.0
        self._r = speed_mps

    def update(self, setpoint_mps: float, measured_mps: float) -> float:
        """One control step.

        Args:
            setpoint_mps: wheel speed setpoint (signed).
            measured_mps: measured wheel speed (signed).

        Returns:
            The drive valve opening in [−1, 1].
        """
        r = self._r
        self._r = setpoint_mps + (r - setpoint_mps) * self._ref
        if setpoint_mps == 0.0:
            self._i = 0.0
            return 0.0
        i = self._i
        u = setpoint_mps * self._ff + i
        if measured_mps != 0.0:
            mag = setpoint_mps if setpoint_mps > 0.0 else -setpoint_mps
            scale = mag / self._full if mag < self._full else 1.0
            e = r - measured_mps
            u += scale * self.kp * e
            gap = setpoint_mps - r
            band = self._band * mag + 0.005
            if -band <= gap <= band and (u < 1.0 or e < 0.0) and (u > -1.0 or e > 0.0):
                di = scale * self._ki_dt * e
                i += di
                if i > 1.0:
                    di -= i - 1.0
                    i = 1.0
                elif i < -1.0:
                    di -= i + 1.0
                    i = -1.0
                self._i = i
                u += di
        if u > 1.0:
            return 1.0
        if u < -1.0:
            return -1.0
        return u


class WheelAnglePSmith:
    """P controller of one wheel angle with a Smith predictor for the steering delay.

    The internal model of a steering module is the transport delay D = steering_delay_s
    followed by an integrator of rate valve × steering_rate_max (the valve being clamped, the
    rate is limited). ``model_now`` integrates the commands undelayed, ``model_delayed`` is the
    same signal D earlier, and the controller acts on the predicted undelayed angle
    ``measured + (model_now − model_delayed)``, i.e. the measurement plus the steering already
    commanded but not yet arrived. With the valve held between updates ``model_now`` is
    piecewise linear, so reading it D back by linear interpolation between stored samples is
    exact also when D is not a whole number of control periods (for D a multiple of dt this is
    the plain delay of round(D/dt) steps).

    The setpoint is clamped to ±max_wheel_angle_rad: the 111° control limit that keeps the
    sensor cables from twisting (§2.1) lives here.

    Args:
        params: vehicle figures (steering rate, delay, angle limit).
        dt_s: control period.
        kp: proportional gain, valve per radian.
    """

    __slots__ = ("_f", "_hist", "_lim", "_model", "_rate_dt", "kp")

    def __init__(self, params: VehicleParams, dt_s: float, kp: float = 6.0) -> None:
        if dt_s <= 0.0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.kp = kp
        self._lim = params.max_wheel_angle_rad
        self._rate_dt = params.steering_rate_max_rad_s * dt_s
        steps = max(0.0, params.steering_delay_s / dt_s)
        m = math.floor(steps + 1e-9)
        self._f = max(0.0, steps - m)
        # model_now at the last m + 2 updates, oldest first: [0] is m + 1 updates ago, [1] m.
        self._hist: deque[float] = deque([0.0] * (m + 2), maxlen=m + 2)
        self._model = 0.0

    @property
    def model_rad(self) -> float:
        """The undelayed model angle (``model_now``)."""
        return self._model

    def reset(self, angle_rad: float = 0.0) -> None:
        """Forget the command history: the model rests at ``angle_rad``."""
        self._model = angle_rad
        self._hist.extend([angle_rad] * len(self._hist))

    def update(self, setpoint_rad: float, measured_rad: float) -> float:
        """One control step.

        Args:
            setpoint_rad: wheel angle setpoint (clamped to ±max_wheel_angle_rad).
            measured_rad: measured wheel angle.

        Returns:
            The steering valve opening in [−1, 1].
        """
        lim = self._lim
        if setpoint_rad > lim:
            setpoint_rad = lim
        elif setpoint_rad < -lim:
            setpoint_rad = -lim
        hist = self._hist
        model = self._model
        hist.append(model)
        # model_delayed: model_now D = (m + f)·dt ago, interpolated between m and m + 1 back
        a = hist[1]
        delayed = a + self._f * (hist[0] - a)
        u = self.kp * (setpoint_rad - (measured_rad + model - delayed))
        if u > 1.0:
            u = 1.0
        elif u < -1.0:
            u = -1.0
        self._model = model + u * self._rate_dt
        return u
