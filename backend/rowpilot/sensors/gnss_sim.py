"""The simulated dual-antenna RTK receiver (``sensors/gnss.py``): its settings, scripted fix
dropouts, and the error models of its readings (white or Gauss–Markov noise per fix quality,
latency, the tilted lever arm).

Simulator design (sampling): the simulator owns the truth. At every GNSS epoch ``k / rate_hz``
(:attr:`GnssSim.next_epoch_s` tells it when the next one is due) it calls
:meth:`GnssSim.sample` with the true pose of the robot middle and the vehicle's roll and pitch
at that instant; the reading is queued and becomes available to :meth:`GnssSim.poll` once the
simulated clock reaches ``t_s + latency_s``.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from rowpilot.geometry.frame import FieldFrame
from rowpilot.geometry.pose import Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss_reading import GnssReading, tilted
from rowpilot.vehicle.params import VehicleParams

#: Tolerance when comparing a reading's arrival with the polling time: simulated clocks built
#: by adding steps drift by a few ulps, and a reading must not arrive one step late for that.
_ARRIVAL_TOLERANCE_S = 1e-9


@dataclass(frozen=True, slots=True)
class Dropout:
    """A scripted change of fix quality: during [start_s, end_s) the quality is ``quality``.

    Attributes:
        start_s: first instant of the degradation (inclusive).
        end_s: end of the degradation (exclusive).
        quality: the quality meanwhile; NONE means no position and no heading.
    """

    start_s: float
    end_s: float
    quality: FixQuality

    def __post_init__(self) -> None:
        if not self.end_s >= self.start_s:
            raise ValueError(f"dropout ends before it starts: [{self.start_s}, {self.end_s})")


@dataclass(frozen=True, slots=True)
class GnssSimParams:
    """Settings of the simulated receiver.

    Attributes:
        rate_hz: solution rate; the PolARx2eH delivers 10 or 20 Hz.
        latency_s: delay from a solution's time of validity to its arrival at the navigation
            computer (computation plus RS232 transfer).
        nominal_quality: the quality outside the scripted dropouts.
        sigma_rtk_fixed_m: horizontal position noise σ per axis with an RTK fixed solution
            (the paper's receiver: 1–2 cm).
        sigma_rtk_float_m: the same with an RTK float solution.
        sigma_dgps_m: the same with DGPS.
        sigma_gps_m: the same with a stand-alone GPS solution.
        vertical_factor: vertical σ as a multiple of the horizontal one.
        heading_sigma_deg: heading noise σ whenever a heading is available (0.3°, §2.2).
        noise_correlation_s: 0 for white noise; > 0 for first-order Gauss–Markov noise on each
            axis (east, north, up, heading) with this time constant and the same stationary σ,
            since real RTK errors are strongly time-correlated.
        correlated_fraction: the share of the noise variance that is correlated (the rest is
            white, the receiver's epoch-to-epoch scatter); 1.0 is all correlated. The total σ
            stays the one given per quality.
        dropouts: scripted fix degradations; where several overlap the worst quality wins.
        heading_lost_below: the worst quality that still has a heading solution: a moving
            baseline attitude needs carrier-phase ambiguities, so by default only RTK fixed and
            RTK float give a heading; worse qualities report nan.
        satellites: satellites reported with a fix (the simulator models no constellation);
            0 without one.
        hdop: HDOP reported with a fix; nan without one.
        ground_height_m: ellipsoidal height of the simulated flat field's ground.
    """

    rate_hz: float = 10.0
    latency_s: float = 0.03
    nominal_quality: FixQuality = FixQuality.RTK_FIXED
    sigma_rtk_fixed_m: float = 0.015
    sigma_rtk_float_m: float = 0.15
    sigma_dgps_m: float = 0.5
    sigma_gps_m: float = 2.0
    vertical_factor: float = 2.0
    heading_sigma_deg: float = 0.3
    noise_correlation_s: float = 0.0
    correlated_fraction: float = 1.0
    dropouts: tuple[Dropout, ...] = ()
    heading_lost_below: FixQuality = FixQuality.RTK_FLOAT
    satellites: int = 10
    hdop: float = 0.8
    ground_height_m: float = 0.0

    def __post_init__(self) -> None:
        if not self.rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        if not self.latency_s >= 0.0:
            raise ValueError(f"latency_s must be >= 0, got {self.latency_s}")
        if not self.noise_correlation_s >= 0.0:
            raise ValueError(f"noise_correlation_s must be >= 0, got {self.noise_correlation_s}")
        if not 0.0 <= self.correlated_fraction <= 1.0:
            raise ValueError(
                f"correlated_fraction must be in [0, 1], got {self.correlated_fraction}"
            )
        sigmas = (
            self.sigma_rtk_fixed_m,
            self.sigma_rtk_float_m,
            self.sigma_dgps_m,
            self.sigma_gps_m,
            self.vertical_factor,
            self.heading_sigma_deg,
        )
        if not all(s >= 0.0 for s in sigmas):
            raise ValueError("noise sigmas and vertical_factor must be >= 0")

    def sigma_m(self, quality: FixQuality) -> float:
        """Horizontal position σ per axis for a fix quality (nan for NONE)."""
        if quality is FixQuality.RTK_FIXED:
            return self.sigma_rtk_fixed_m
        if quality is FixQuality.RTK_FLOAT:
            return self.sigma_rtk_float_m
        if quality is FixQuality.DGPS:
            return self.sigma_dgps_m
        if quality is FixQuality.GPS:
            return self.sigma_gps_m
        return math.nan

    def quality_at(self, t_s: float) -> FixQuality:
        """The scripted fix quality at ``t_s``."""
        quality = self.nominal_quality
        for d in self.dropouts:
            if d.start_s <= t_s < d.end_s and d.quality.rank > quality.rank:
                quality = d.quality
        return quality


def default_gnss(**changes: object) -> GnssSimParams:
    """The simulated receiver's defaults: 10 Hz, 40 ms latency, RTK σ 1.5 cm of which 60 % of
    the variance is time-correlated (Gauss–Markov, τ = 5 s) and 40 % white epoch-to-epoch
    scatter — RTK errors wander slowly (multipath, residual atmosphere); purely white noise
    would be both pessimistic for the measured errors and optimistic for the true ones."""
    base: dict[str, object] = {
        "rate_hz": 10.0,
        "latency_s": 0.04,
        "noise_correlation_s": 5.0,
        "correlated_fraction": 0.6,
    }
    base.update(changes)
    return GnssSimParams(**base)  # type: ignore[arg-type]


class GnssSim:
    """A simulated dual-antenna RTK receiver; implements :class:`GnssSource`.

    Call :meth:`sample` at each GNSS epoch (see :attr:`next_epoch_s`) with the true state and
    :meth:`poll` whenever navigation wants its readings. Noise is added in the field frame
    (east, north, up) and to the heading; all randomness comes from ``rng``, four normal draws
    per epoch whatever the quality, so the same seed gives the same readings.

    The heading is the bearing of the horizontal projection of antenna2 − antenna1 after
    tilting, so roll and pitch can bias it a little when the baseline is not along x. It is
    reported as a true heading although computed from field-frame (grid) directions: the
    local transverse Mercator frame's grid north equals true north on its central meridian and
    differs by ≈ 0.01° per km east or west of it, the same approximation
    :func:`pose_from_reading` makes.
    """

    __slots__ = (
        "_arm1",
        "_baseline",
        "_decay",
        "_frame",
        "_k_next",
        "_last_t_s",
        "_params",
        "_queue",
        "_rng",
        "_state",
        "_wc",
        "_white",
        "_ww",
    )

    def __init__(
        self,
        params: GnssSimParams,
        vehicle: VehicleParams,
        frame: FieldFrame,
        rng: random.Random,
    ) -> None:
        """Set up a receiver that has not yet sampled.

        Args:
            params: the receiver's rate, latency, noise and scripted dropouts.
            vehicle: where the antennas sit on the robot.
            frame: the field frame the truth is given in.
            rng: the only source of randomness.
        """
        self._params = params
        self._frame = frame
        self._rng = rng
        self._arm1 = vehicle.antenna1
        a1, a2 = vehicle.antenna1, vehicle.antenna2
        self._baseline = (a2[0] - a1[0], a2[1] - a1[1], a2[2] - a1[2])
        self._queue: deque[GnssReading] = deque()
        self._k_next = 0
        self._last_t_s = -math.inf
        # Unit-variance noise state per axis (east, north, up, heading), scaled by the σ of
        # the quality at each epoch; drawn from the stationary distribution at the start.
        self._state = [rng.gauss(0.0, 1.0) for _ in range(4)]
        self._decay = 0.0
        # Mixing weights of the correlated and the white part (all white when tau is 0).
        frac = params.correlated_fraction if params.noise_correlation_s > 0.0 else 0.0
        self._wc = math.sqrt(frac)
        self._ww = math.sqrt(1.0 - frac)
        self._white = [0.0] * 4

    @property
    def next_epoch_s(self) -> float:
        """The next epoch ``k / rate_hz`` after the last sample (0.0 before the first)."""
        return self._k_next / self._params.rate_hz

    def sample(self, t_s: float, pose: Pose, roll_rad: float = 0.0, pitch_rad: float = 0.0) -> None:
        """Measure the true state at ``t_s`` and queue the reading until ``t_s + latency_s``.

        Args:
            t_s: the epoch, normally :attr:`next_epoch_s`; must increase from call to call.
            pose: true pose of the robot middle on the ground, field frame.
            roll_rad: roll about the forward axis, positive = left side up.
            pitch_rad: pitch about the left axis, positive = nose down.

        Raises:
            ValueError: if ``t_s`` does not come after the previous sample's.
        """
        if not t_s > self._last_t_s:
            raise ValueError(f"GNSS epochs must increase: {t_s} after {self._last_t_s}")
        p = self._params
        rng = self._rng
        u = self._state
        tau = p.noise_correlation_s
        if tau > 0.0 and math.isfinite(self._last_t_s):
            a = math.exp(-(t_s - self._last_t_s) / tau)
            b = math.sqrt(1.0 - a * a)
            u[0] = a * u[0] + b * rng.gauss(0.0, 1.0)
            u[1] = a * u[1] + b * rng.gauss(0.0, 1.0)
            u[2] = a * u[2] + b * rng.gauss(0.0, 1.0)
            u[3] = a * u[3] + b * rng.gauss(0.0, 1.0)
        elif tau == 0.0 and math.isfinite(self._last_t_s):
            u[0] = rng.gauss(0.0, 1.0)
            u[1] = rng.gauss(0.0, 1.0)
            u[2] = rng.gauss(0.0, 1.0)
            u[3] = rng.gauss(0.0, 1.0)
        wc, ww = self._wc, self._ww
        if 0.0 < wc < 1.0:
            w = self._white
            for i in range(4):
                w[i] = wc * u[i] + ww * rng.gauss(0.0, 1.0)
        else:
            w = u
        self._last_t_s = t_s
        self._k_next = math.floor(t_s * p.rate_hz + 1e-9) + 1

        quality = p.quality_at(t_s)
        received_s = t_s + p.latency_s
        if quality is FixQuality.NONE:
            nan = math.nan
            self._queue.append(GnssReading(t_s, nan, nan, nan, nan, quality, 0, nan, received_s))
            return

        cr, sr = math.cos(roll_rad), math.sin(roll_rad)
        cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
        ch, sh = math.cos(pose.heading), math.sin(pose.heading)
        x1, y1, z1 = tilted(self._arm1, cr, sr, cp, sp)
        sigma = p.sigma_m(quality)
        east = pose.x + ch * x1 - sh * y1 + sigma * w[0]
        north = pose.y + sh * x1 + ch * y1 + sigma * w[1]
        height = p.ground_height_m + z1 + p.vertical_factor * sigma * w[2]
        geo = self._frame.point_to_wgs84(east, north)
        lat, lon = geo.lat, geo.lon

        if quality.rank <= p.heading_lost_below.rank:
            bx, by, _ = tilted(self._baseline, cr, sr, cp, sp)
            heading_field = pose.heading + math.atan2(by, bx)
            heading_deg = (90.0 - math.degrees(heading_field) + p.heading_sigma_deg * w[3]) % 360.0
            if heading_deg >= 360.0:  # -tiny % 360 rounds to 360.0
                heading_deg = 0.0
        else:
            heading_deg = math.nan

        self._queue.append(
            GnssReading(
                t_s,
                float(lat),
                float(lon),
                height,
                heading_deg,
                quality,
                p.satellites,
                p.hdop,
                received_s,
            )
        )

    def poll(self, now_s: float) -> list[GnssReading]:
        """The queued readings whose arrival time has come by ``now_s``, oldest first.

        Args:
            now_s: the current simulated time.

        Returns:
            The readings with ``received_s <= now_s`` (within 1 ns), removed from the queue.
        """
        queue = self._queue
        out: list[GnssReading] = []
        limit = now_s + _ARRIVAL_TOLERANCE_S
        while queue and queue[0].received_s <= limit:
            out.append(queue.popleft())
        return out

    def discard_queued(self) -> None:
        """Drop the readings measured but not yet arrived: the robot was put somewhere else
        (the simulator's stand-in for driving it there), and they tell of where it was."""
        self._queue.clear()
