"""Roll and pitch for roll compensation (paper §5: "roll compensation will be required").

The antennas sit about 2 m above the soil (§5), so a robot tilted by 5° on a side slope has its
position antenna 2 m · sin 5° = 17.4 cm away from the point above its ground reference. An
attitude sensor — an IMU on the CAN bus, or a receiver that reports roll and pitch in
``$PSSN,HRP`` — lets :func:`rowpilot.sensors.gnss.pose_from_reading` take the tilted lever arm
back down to the ground.

Conventions as in :mod:`rowpilot.sensors.gnss`: roll about the forward axis, positive = left side
up; pitch about the left axis, positive = nose down.

Every source answers :meth:`AttitudeSource.latest`; :class:`ImuSim` is the simulated IMU, with
a constant bias (what is left after the mounting calibration) and white noise per sample.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from typing import Protocol

#: An attitude older than this is not used (four missed 50 Hz samples and more).
MAX_ATTITUDE_AGE_S = 0.2


@dataclass(frozen=True, slots=True)
class AttitudeReading:
    """One attitude measurement.

    Attributes:
        t_s: time of the measurement on the navigation clock.
        roll_rad: roll, positive = left side up.
        pitch_rad: pitch, positive = nose down.
    """

    t_s: float
    roll_rad: float
    pitch_rad: float


class AttitudeSource(Protocol):
    """Where navigation gets roll and pitch: the simulated IMU, or the IMU on the CAN bus."""

    def latest(self, now_s: float) -> AttitudeReading | None:
        """The newest measurement taken by ``now_s``; None if there is none younger than
        :data:`MAX_ATTITUDE_AGE_S`."""
        ...


@dataclass(frozen=True, slots=True)
class ImuParams:
    """The simulated IMU (assumptions: the paper's robot had none; figures of a MEMS attitude
    sensor after a mounting calibration on level ground).

    Attributes:
        rate_hz: samples per second.
        roll_sigma_deg, pitch_sigma_deg: white noise σ per sample.
        roll_bias_deg, pitch_bias_deg: constant bias (0.03° is 1 mm at the 2 m antenna height).
    """

    rate_hz: float = 50.0
    roll_sigma_deg: float = 0.05
    pitch_sigma_deg: float = 0.05
    roll_bias_deg: float = 0.03
    pitch_bias_deg: float = -0.03

    def __post_init__(self) -> None:
        if not self.rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        if not (self.roll_sigma_deg >= 0.0 and self.pitch_sigma_deg >= 0.0):
            raise ValueError("IMU noise sigmas must be >= 0")


class ImuSim:
    """A simulated IMU; implements :class:`AttitudeSource`.

    The simulator calls :meth:`sample` with the true attitude whenever :attr:`next_sample_s` has
    come; two normal draws per sample, from ``rng`` only, so the same seed gives the same run.
    """

    __slots__ = ("_k_next", "_params", "_rad", "_rate", "_recent", "_rng", "samples")

    def __init__(self, params: ImuParams, rng: random.Random) -> None:
        self._params = params
        self._rng = rng
        self._rate = params.rate_hz
        # bias and σ of roll and pitch, radians
        self._rad = tuple(
            math.radians(v)
            for v in (
                params.roll_bias_deg,
                params.roll_sigma_deg,
                params.pitch_bias_deg,
                params.pitch_sigma_deg,
            )
        )
        self._k_next = 0
        self._recent: deque[AttitudeReading] = deque(maxlen=64)
        self.samples = 0

    @property
    def params(self) -> ImuParams:
        """The IMU's settings."""
        return self._params

    @property
    def next_sample_s(self) -> float:
        """When the next sample is due (k / rate)."""
        return self._k_next / self._params.rate_hz

    def sample(self, t_s: float, roll_rad: float, pitch_rad: float) -> AttitudeReading:
        """Measure the true attitude at ``t_s`` (bias plus noise); returns the measurement."""
        g = self._rng.gauss
        rb, rs, pb, ps = self._rad
        reading = AttitudeReading(
            t_s, roll_rad + rb + rs * g(0.0, 1.0), pitch_rad + pb + ps * g(0.0, 1.0)
        )
        self._recent.append(reading)
        self._k_next = math.floor(t_s * self._rate + 1e-9) + 1
        self.samples += 1
        return reading

    def latest(self, now_s: float) -> AttitudeReading | None:
        """The newest sample taken by ``now_s`` (within 1 ns), if younger than the limit."""
        for r in reversed(self._recent):
            if r.t_s <= now_s + 1e-9:
                return r if now_s - r.t_s <= MAX_ATTITUDE_AGE_S else None
        return None

    def since(self, t_s: float) -> list[AttitudeReading]:
        """The samples taken after ``t_s``, oldest first (what an IMU node sends next)."""
        out = [r for r in reversed(self._recent) if r.t_s > t_s + 1e-9]
        out.reverse()
        return out
