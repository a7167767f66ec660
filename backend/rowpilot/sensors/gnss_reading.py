"""What the dual-antenna receiver reports and the interfaces it comes through
(``sensors/gnss.py``): :class:`GnssReading` (a :class:`PositionFix`, as a receiver's NMEA epoch
is), :class:`GnssSource` and :class:`EpochSource` (with
the attitude an epoch may carry), :func:`is_good`; and :func:`tilted`, the antenna lever arm
tilted by roll and pitch, which the simulator and
:func:`~rowpilot.sensors.gnss.pose_from_reading` both apply (conventions in ``sensors/gnss.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from rowpilot.sensors.fix import FixQuality


class PositionFix:
    """What a solution says of itself, whether a reading (:class:`GnssReading`) or a receiver's
    whole epoch (``hw.nmea.NmeaEpoch``): a position, a heading, or neither."""

    __slots__ = ()
    quality: FixQuality
    lat_deg: float
    lon_deg: float
    heading_deg: float

    @property
    def has_position(self) -> bool:
        """Whether it carries a position."""
        return (
            self.quality is not FixQuality.NONE
            and math.isfinite(self.lat_deg)
            and math.isfinite(self.lon_deg)
        )

    @property
    def has_heading(self) -> bool:
        """Whether it carries a heading."""
        return math.isfinite(self.heading_deg)


@dataclass(frozen=True, slots=True)
class GnssReading(PositionFix):
    """One position-and-heading solution, as the receiver reports it.

    Attributes:
        t_s: time of validity of the solution, seconds on the simulated (or receiver) clock.
        lat_deg: WGS84 latitude of antenna 1 (the position antenna); nan when quality is NONE.
        lon_deg: WGS84 longitude of antenna 1; nan when quality is NONE.
        height_m: height of antenna 1 above the WGS84 ellipsoid; nan when quality is NONE. The
            simulator's flat field lies at ``GnssSimParams.ground_height_m`` above the
            ellipsoid (default 0), so with the default it is the antenna's height above the
            ground. Navigation does not use it.
        heading_deg: true heading of the antenna baseline, the direction of antenna 2 (the
            auxiliary antenna) as seen from antenna 1 (the main one), antenna2 − antenna1, as
            dual-antenna receivers report it; degrees clockwise from north in [0, 360);
            nan when the heading solution is lost.
        quality: the fix quality.
        satellites: number of satellites used.
        hdop: horizontal dilution of precision; nan when there is no fix.
        received_s: when the reading reaches the navigation computer (``t_s`` + latency), on
            the same clock as ``t_s``.
    """

    t_s: float
    lat_deg: float
    lon_deg: float
    height_m: float
    heading_deg: float
    quality: FixQuality
    satellites: int
    hdop: float
    received_s: float


@runtime_checkable
class GnssSource(Protocol):
    """Where navigation gets its GNSS readings: the simulator or, later, a serial receiver."""

    def poll(self, now_s: float) -> list[GnssReading]:
        """The readings that have arrived by ``now_s`` since the last poll, oldest first.

        Args:
            now_s: the current time on the navigation clock.

        Returns:
            The newly arrived readings (possibly none).
        """
        ...


class EpochAttitude(Protocol):
    """What a receiver's epoch may say about the attitude (``hw.nmea.NmeaEpoch``: HRP)."""

    roll_deg: float
    pitch_deg: float


@runtime_checkable
class EpochSource(Protocol):
    """A :class:`GnssSource` that also hands over each reading's epoch (NMEA sources), so
    the attitude a receiver reports with it can be used."""

    def poll_epochs(self, now_s: float) -> list[tuple[EpochAttitude | None, GnssReading]]:
        """The newly arrived (epoch, reading) pairs, oldest first; epoch None for a reading
        that has none (the stale marker)."""
        ...


def is_good(reading: GnssReading) -> bool:
    """Whether a reading is good enough for path following: RTK fixed with position and heading.

    FollowPath trusts its errors only then; the paper sets the errors to zero when the quality
    decreases.
    """
    return reading.quality is FixQuality.RTK_FIXED and reading.has_position and reading.has_heading


def tilted(
    v: tuple[float, float, float], cr: float, sr: float, cp: float, sp: float
) -> tuple[float, float, float]:
    """Ry(pitch) · Rx(roll) · v (right-handed, vehicle frame x forward, y left, z up)."""
    x, y, z = v
    y1 = cr * y - sr * z
    z1 = sr * y + cr * z
    return (cp * x + sp * z1, y1, -sp * x + cp * z1)
