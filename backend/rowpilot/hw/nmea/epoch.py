"""One receiver epoch, :class:`NmeaEpoch`: what the encoder writes and what the reader
assembles, with what both sides share (the sentence types, the knot). Pure."""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta

from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss_reading import PositionFix

#: Metres per second in one knot.
KNOT_MPS = 1852.0 / 3600.0

#: The sentence types the encoder writes and the reader reads ("HRP" is ``$PSSN,HRP``).
SENTENCE_TYPES = ("GGA", "RMC", "VTG", "GST", "HDT", "HRP")

_NAN = math.nan


@dataclass(frozen=True, slots=True)
class NmeaEpoch(PositionFix):
    """One receiver epoch: what the encoder writes and what the reader assembles — the
    solution a :class:`~rowpilot.sensors.gnss_reading.GnssReading` carries (``hw.gnss`` makes
    one of it) and everything else the sentences say.

    Attributes:
        time_s: UTC time of the epoch, seconds since midnight.
        date: UTC date (from RMC or HRP, or carried on from an earlier epoch), None if unknown.
        quality: fix quality (GGA indicator, or RMC's FAA mode without a GGA).
        lat_deg, lon_deg: WGS84 position of the main antenna; nan without a position.
        height_m: ellipsoidal height (GGA altitude + geoid separation); nan if none.
        satellites: satellites used.
        hdop: horizontal dilution of precision; nan if none.
        heading_deg: true heading of the antenna baseline, [0, 360); nan if none (HDT, or
            HRP's heading when HDT has none).
        roll_deg: roll, positive left side up (HRP); nan if none.
        pitch_deg: pitch, positive nose down (HRP, whose sign is the opposite); nan if none.
        speed_mps: speed over ground (RMC or VTG); nan if none.
        course_deg: course over ground, degrees true; nan if none.
        sigma_lat_m, sigma_lon_m, sigma_height_m: 1σ position errors (GST); nan if none.
        heading_sigma_deg: 1σ heading error (HRP); nan if none.
        diff_age_s: age of the differential corrections (GGA); nan if none.
        station_id: differential reference station (GGA); None if none.
        day: days since the reader's first epoch (UTC midnight crossings), 0 for the encoder.
        sentences: the sentence types the epoch was assembled from (reader side).
        received_s: when its last sentence arrived, on the reader's clock (reader side).
    """

    time_s: float
    date: date | None = None
    quality: FixQuality = FixQuality.NONE
    lat_deg: float = _NAN
    lon_deg: float = _NAN
    height_m: float = _NAN
    satellites: int = 0
    hdop: float = _NAN
    heading_deg: float = _NAN
    roll_deg: float = _NAN
    pitch_deg: float = _NAN
    speed_mps: float = _NAN
    course_deg: float = _NAN
    sigma_lat_m: float = _NAN
    sigma_lon_m: float = _NAN
    sigma_height_m: float = _NAN
    heading_sigma_deg: float = _NAN
    diff_age_s: float = _NAN
    station_id: int | None = None
    day: int = 0
    sentences: tuple[str, ...] = ()
    received_s: float = _NAN

    @property
    def utc(self) -> datetime | None:
        """The UTC instant, when the date is known."""
        if self.date is None:
            return None
        midnight = datetime(self.date.year, self.date.month, self.date.day, tzinfo=UTC)
        return midnight + timedelta(seconds=self.time_s)

    @property
    def iso_time(self) -> str:
        """ISO 8601 in milliseconds: ``2008-01-14T10:00:00.100Z``, or ``10:00:00.100`` (the
        time of day) when the date is unknown."""
        ms = min(round(self.time_s * 1000.0), 86_399_999)
        h, rest = divmod(ms, 3_600_000)
        m, rest = divmod(rest, 60_000)
        s, ms = divmod(rest, 1000)
        tod = f"{h:02d}:{m:02d}:{s:02d}.{ms:03d}"
        return tod if self.date is None else f"{self.date.isoformat()}T{tod}Z"
