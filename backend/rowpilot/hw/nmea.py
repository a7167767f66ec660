"""NMEA 0183 both ways: the sentences the dual-antenna receiver sends (paper §2.2) and a
streaming reader that turns bytes back into epochs. Pure: no I/O, no clock.

Sentences (``GP`` talker by default; any talker is read):

* ``GGA`` — time, position, fix quality, satellites, HDOP, altitude and geoid separation;
* ``RMC`` — time, status, position, speed and course over ground, date, FAA mode;
* ``VTG`` — course and speed over ground, FAA mode;
* ``GST`` — position error statistics: σ of latitude, longitude and altitude;
* ``HDT`` — true heading of the antenna baseline (the dual-antenna heading);
* ``PSSN,HRP`` — Septentrio's proprietary attitude: heading, roll, pitch and their σ, satellites,
  attitude mode. Field order as Septentrio documents it:
  ``$PSSN,HRP,hhmmss.ss,ddmmyy,heading,roll,pitch,heading_sd,roll_sd,pitch_sd,sats,mode,
  magvar,E|W``; mode 0 no attitude, 1 float, 2 fixed ambiguities (two antennas), 3/4 the same
  with three antennas (roll too). Rowpilot writes roll although a two-antenna receiver leaves it
  empty, since the IMU/roll-compensation work needs it in the simulator. Sign convention
  assumed for HRP (the aeronautical one, to be checked against the receiver's manual): roll
  positive right side down, pitch positive nose UP. :class:`NmeaEpoch` holds Rowpilot's
  convention (``sensors/gnss.py``): roll positive left side up (the same sign), pitch positive
  nose DOWN (the opposite sign); the codec converts.

Reading rules (:class:`NmeaReader`): a sentence is ``$``, printable ASCII, ``*`` and two hex
digits. Each non-blank line — or each ``$``-fragment of a line, so two sentences glued together
or a truncated one followed by a whole one are told apart — counts once in ``sentences`` and
then exactly once in ``valid``, ``bad_checksum`` or ``unparsed``:

* ``bad_checksum``: complete (``*hh`` present) but the checksum does not match;
* ``unparsed``: garbage, binary, truncated (no ``*hh``: the checksum cannot be verified), fields
  that do not convert, and types Rowpilot does not read (GSV, GSA, ZDA, …: listed by type in
  ``NmeaStats.other_types``);
* ``valid``: one of the six types above, checksum verified by pynmea2, fields converted.

Nothing raises on bad input: a bad sentence is counted and skipped.

Epochs: sentences with a UTC time (GGA, RMC, GST, HRP) open or join the epoch of that time;
VTG and HDT, which carry none, join the open epoch (or the next one if it already has them).
The reader learns which types the receiver sends per epoch from the first epoch that a newer
one closes, and from then on emits an epoch as soon as it has them all (no one-epoch delay).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from datetime import UTC, date, datetime, timedelta
from typing import Any

import pynmea2

from rowpilot.sensors.fix import FixQuality

#: Metres per second in one knot.
KNOT_MPS = 1852.0 / 3600.0

#: The sentence types the encoder writes and the reader reads ("HRP" is ``$PSSN,HRP``).
SENTENCE_TYPES = ("GGA", "RMC", "VTG", "GST", "HDT", "HRP")

#: The GGA quality indicator written for each fix quality.
GGA_INDICATOR = {
    FixQuality.NONE: 0,
    FixQuality.GPS: 1,
    FixQuality.DGPS: 2,
    FixQuality.RTK_FIXED: 4,
    FixQuality.RTK_FLOAT: 5,
}

# Read side: 3 (PPS) is a stand-alone fix, 9 (SBAS, some receivers) differential; 6 (dead
# reckoning), 7 (manual input) and 8 (simulator) are not GNSS fixes.
_FROM_GGA = {
    0: FixQuality.NONE,
    1: FixQuality.GPS,
    2: FixQuality.DGPS,
    3: FixQuality.GPS,
    4: FixQuality.RTK_FIXED,
    5: FixQuality.RTK_FLOAT,
    9: FixQuality.DGPS,
}

#: FAA mode indicator of RMC and VTG (NMEA 2.3) per quality.
FAA_MODE = {
    FixQuality.RTK_FIXED: "R",
    FixQuality.RTK_FLOAT: "F",
    FixQuality.DGPS: "D",
    FixQuality.GPS: "A",
    FixQuality.NONE: "N",
}
_FROM_FAA = {"R": FixQuality.RTK_FIXED, "F": FixQuality.RTK_FLOAT, "D": FixQuality.DGPS}
_FROM_FAA |= {"A": FixQuality.GPS, "P": FixQuality.GPS}

#: Attitude mode of ``$PSSN,HRP`` per quality (two antennas: heading and pitch only).
HRP_MODE = {FixQuality.RTK_FIXED: 2, FixQuality.RTK_FLOAT: 1}

_NAN = math.nan
_SENTENCE_RE = re.compile(r"\$[\x20-\x7e]*\*[0-9A-Fa-f]{2}")
_TIME_RE = re.compile(r"(\d{2})(\d{2})(\d{2}(?:\.\d+)?)")
_DATE_RE = re.compile(r"(\d{2})(\d{2})(\d{2})")
_DAY_S = 86_400.0


def fix_quality_from_gga(indicator: int) -> FixQuality:
    """The fix quality a GGA quality indicator means (unknown indicators: NONE)."""
    return _FROM_GGA.get(indicator, FixQuality.NONE)


@dataclass(frozen=True, slots=True)
class NmeaEpoch:
    """One receiver epoch: what the encoder writes and what the reader assembles.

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
    def has_position(self) -> bool:
        """Whether the epoch carries a position fix."""
        return (
            self.quality is not FixQuality.NONE
            and math.isfinite(self.lat_deg)
            and math.isfinite(self.lon_deg)
        )

    @property
    def has_heading(self) -> bool:
        """Whether the epoch carries a heading."""
        return math.isfinite(self.heading_deg)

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


# --- encoder ------------------------------------------------------------------------------


def checksum(body: str) -> int:
    """The NMEA checksum: XOR of the characters between ``$`` and ``*``."""
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return c


def sentence(body: str) -> str:
    """``$body*hh`` (without the line ending)."""
    return f"${body}*{checksum(body):02X}"


def _hhmmss(time_s: float) -> str:
    cs = round(time_s * 100.0) % 8_640_000
    h, rest = divmod(cs, 360_000)
    m, rest = divmod(rest, 6000)
    s, cs = divmod(rest, 100)
    return f"{h:02d}{m:02d}{s:02d}.{cs:02d}"


def _ddmmyy(d: date | None) -> str:
    return "" if d is None else f"{d.day:02d}{d.month:02d}{d.year % 100:02d}"


def _angle(value: float, deg_digits: int, hemis: str) -> tuple[str, str]:
    """Degrees as NMEA ``(d)ddmm.mmmmmmm`` (1e-7 minute: 0.2 mm) and the hemisphere."""
    if not math.isfinite(value):
        return "", ""
    units = round(abs(value) * 60.0 * 1e7)  # in 1e-7 minutes, so rounding never gives 60'
    deg, rest = divmod(units, 60 * 10**7)
    minutes, frac = divmod(rest, 10**7)
    return f"{deg:0{deg_digits}d}{minutes:02d}.{frac:07d}", hemis[0] if value >= 0 else hemis[1]


def _num(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else ""


def encode_gga(epoch: NmeaEpoch, talker: str = "GP", geoid_separation_m: float = 0.0) -> str:
    """The GGA sentence of an epoch; altitude = ellipsoidal height − geoid separation."""
    fix = epoch.has_position
    lat, ns = _angle(epoch.lat_deg, 2, "NS") if fix else ("", "")
    lon, ew = _angle(epoch.lon_deg, 3, "EW") if fix else ("", "")
    alt = epoch.height_m - geoid_separation_m if fix else _NAN
    station = "" if epoch.station_id is None or not fix else f"{epoch.station_id:04d}"
    fields = (
        _hhmmss(epoch.time_s),
        lat,
        ns,
        lon,
        ew,
        str(GGA_INDICATOR[epoch.quality] if fix else 0),
        f"{epoch.satellites if fix else 0:02d}",
        _num(epoch.hdop, 2) if fix else "",
        _num(alt, 3),
        "M",
        _num(geoid_separation_m, 3) if fix else "",
        "M",
        _num(epoch.diff_age_s, 1) if fix else "",
        station,
    )
    return sentence(f"{talker}GGA," + ",".join(fields))


def _speed_course(epoch: NmeaEpoch) -> tuple[str, str, str]:
    """Course (degrees true), speed in knots and in km/h, or empty fields."""
    if not math.isfinite(epoch.speed_mps):
        return "", "", ""
    return (
        _num(epoch.course_deg, 2),
        _num(epoch.speed_mps / KNOT_MPS, 3),
        _num(epoch.speed_mps * 3.6, 3),
    )


def encode_rmc(epoch: NmeaEpoch, talker: str = "GP") -> str:
    """The RMC sentence of an epoch (NMEA 2.3, with the FAA mode indicator)."""
    fix = epoch.has_position
    lat, ns = _angle(epoch.lat_deg, 2, "NS") if fix else ("", "")
    lon, ew = _angle(epoch.lon_deg, 3, "EW") if fix else ("", "")
    course, knots, _ = _speed_course(epoch)
    fields = (
        _hhmmss(epoch.time_s),
        "A" if fix else "V",
        lat,
        ns,
        lon,
        ew,
        knots,
        course,
        _ddmmyy(epoch.date),
        "",
        "",
        FAA_MODE[epoch.quality] if fix else "N",
    )
    return sentence(f"{talker}RMC," + ",".join(fields))


def encode_vtg(epoch: NmeaEpoch, talker: str = "GP") -> str:
    """The VTG sentence of an epoch (course true, no magnetic course)."""
    course, knots, kmh = _speed_course(epoch)
    mode = FAA_MODE[epoch.quality] if epoch.has_position else "N"
    return sentence(f"{talker}VTG,{course},T,,M,{knots},N,{kmh},K,{mode}")


def encode_gst(epoch: NmeaEpoch, talker: str = "GP") -> str:
    """The GST sentence of an epoch: the ellipse is the σ of latitude and longitude (no RMS)."""
    sl, so = epoch.sigma_lat_m, epoch.sigma_lon_m
    if math.isfinite(sl) and math.isfinite(so):
        major, minor, orient = (sl, so, 0.0) if sl >= so else (so, sl, 90.0)
    else:
        major = minor = orient = _NAN
    fields = (
        _hhmmss(epoch.time_s),
        "",
        _num(major, 3),
        _num(minor, 3),
        _num(orient, 1),
        _num(sl, 3),
        _num(so, 3),
        _num(epoch.sigma_height_m, 3),
    )
    return sentence(f"{talker}GST," + ",".join(fields))


def encode_hdt(epoch: NmeaEpoch, talker: str = "GP") -> str:
    """The HDT sentence of an epoch (empty heading when it has none)."""
    return sentence(f"{talker}HDT,{_num(epoch.heading_deg, 3)},T")


def encode_hrp(epoch: NmeaEpoch) -> str:
    """Septentrio's ``$PSSN,HRP`` attitude sentence of an epoch (see the module docstring)."""
    has = epoch.has_heading
    mode = HRP_MODE.get(epoch.quality, 0) if has else 0
    pitch = -epoch.pitch_deg  # HRP: positive nose up
    fields = (
        _hhmmss(epoch.time_s),
        _ddmmyy(epoch.date),
        _num(epoch.heading_deg, 3) if has else "",
        _num(epoch.roll_deg, 3) if has else "",
        _num(pitch, 3) if has else "",
        _num(epoch.heading_sigma_deg, 3) if has else "",
        "",
        "",
        f"{epoch.satellites:02d}",
        str(mode),
        "",
        "",
    )
    return sentence("PSSN,HRP," + ",".join(fields))


def encode_epoch(
    epoch: NmeaEpoch,
    *,
    talker: str = "GP",
    types: Iterable[str] = SENTENCE_TYPES,
    geoid_separation_m: float = 0.0,
) -> list[str]:
    """The sentences of an epoch, in the order given (without line endings).

    Raises:
        ValueError: for a type not in SENTENCE_TYPES.
    """
    out = []
    for t in types:
        if t == "GGA":
            out.append(encode_gga(epoch, talker, geoid_separation_m))
        elif t == "RMC":
            out.append(encode_rmc(epoch, talker))
        elif t == "VTG":
            out.append(encode_vtg(epoch, talker))
        elif t == "GST":
            out.append(encode_gst(epoch, talker))
        elif t == "HDT":
            out.append(encode_hdt(epoch, talker))
        elif t == "HRP":
            out.append(encode_hrp(epoch))
        else:
            raise ValueError(f"unknown NMEA sentence type {t!r} (known: {SENTENCE_TYPES})")
    return out


def to_bytes(sentences: Iterable[str]) -> bytes:
    """Sentences as they go on the wire: ASCII, each ended by CR LF."""
    return "".join(s + "\r\n" for s in sentences).encode("ascii")


# --- field conversion (raises ValueError on malformed fields) -----------------------------


class _Bad(ValueError):
    """A field that does not convert."""


def _f(s: str) -> float:
    if s == "":
        return _NAN
    v = float(s)
    if not math.isfinite(v):
        raise _Bad(f"not a finite number: {s!r}")
    return v


def _i(s: str) -> int | None:
    return None if s == "" else int(s)


def _tod(s: str) -> float | None:
    if s == "":
        return None
    m = _TIME_RE.fullmatch(s)
    if m is None:
        raise _Bad(f"bad time {s!r}")
    h, mi, sec = int(m[1]), int(m[2]), float(m[3])
    if h > 23 or mi > 59 or sec >= 61.0:
        raise _Bad(f"bad time {s!r}")
    return h * 3600.0 + mi * 60.0 + sec


def _date(s: str) -> date | None:
    if s == "":
        return None
    m = _DATE_RE.fullmatch(s)
    if m is None:
        raise _Bad(f"bad date {s!r}")
    return date(2000 + int(m[3]), int(m[2]), int(m[1]))


def _coord(value: str, hemi: str, deg_digits: int, limit: float, signs: str) -> float:
    if value == "" and hemi == "":
        return _NAN
    if hemi not in signs or len(value) < deg_digits + 2:
        raise _Bad(f"bad coordinate {value!r} {hemi!r}")
    deg = int(value[:deg_digits])
    minutes = float(value[deg_digits:])
    v = deg + minutes / 60.0
    if not (0.0 <= minutes < 60.0 and v <= limit):
        raise _Bad(f"bad coordinate {value!r}")
    return v if hemi == signs[0] else -v


def _field(data: list[str], i: int) -> str:
    return data[i].strip() if i < len(data) else ""


def _gga(d: list[str]) -> dict[str, Any]:
    indicator = _i(_field(d, 5))
    alt, sep = _f(_field(d, 8)), _f(_field(d, 10))
    sats = _i(_field(d, 6))
    return {
        "indicator": 0 if indicator is None else indicator,
        "quality": fix_quality_from_gga(0 if indicator is None else indicator),
        "lat_deg": _coord(_field(d, 1), _field(d, 2), 2, 90.0, "NS"),
        "lon_deg": _coord(_field(d, 3), _field(d, 4), 3, 180.0, "EW"),
        "satellites": 0 if sats is None else sats,
        "hdop": _f(_field(d, 7)),
        "height_m": alt + (0.0 if math.isnan(sep) else sep),
        "diff_age_s": _f(_field(d, 12)),
        "station_id": _i(_field(d, 13)),
    }


def _rmc(d: list[str]) -> dict[str, Any]:
    valid = _field(d, 1) == "A"
    mode = _field(d, 11)
    quality = _FROM_FAA.get(mode, FixQuality.NONE) if mode else FixQuality.GPS
    knots = _f(_field(d, 6))
    return {
        "quality": quality if valid else FixQuality.NONE,
        "lat_deg": _coord(_field(d, 2), _field(d, 3), 2, 90.0, "NS"),
        "lon_deg": _coord(_field(d, 4), _field(d, 5), 3, 180.0, "EW"),
        "speed_mps": knots * KNOT_MPS,
        "course_deg": _f(_field(d, 7)),
        "date": _date(_field(d, 8)),
    }


def _vtg(d: list[str]) -> dict[str, Any]:
    kmh, knots = _f(_field(d, 6)), _f(_field(d, 4))
    return {
        "course_deg": _f(_field(d, 0)),
        "speed_mps": kmh / 3.6 if math.isfinite(kmh) else knots * KNOT_MPS,
    }


def _gst(d: list[str]) -> dict[str, Any]:
    return {
        "sigma_lat_m": _f(_field(d, 5)),
        "sigma_lon_m": _f(_field(d, 6)),
        "sigma_height_m": _f(_field(d, 7)),
    }


def _hdt(d: list[str]) -> dict[str, Any]:
    return {"heading_deg": _f(_field(d, 0)) % 360.0}


def _hrp(d: list[str]) -> dict[str, Any]:
    # data[0] is empty and data[1] is "HRP": pynmea2 keeps the manufacturer's sub-type.
    mode = _i(_field(d, 11)) or 0
    heading = _f(_field(d, 4)) if mode > 0 else _NAN
    sats = _i(_field(d, 10))
    return {
        "date": _date(_field(d, 3)),
        "heading_deg": heading % 360.0,
        "roll_deg": _f(_field(d, 5)) if mode > 0 else _NAN,
        "pitch_deg": -_f(_field(d, 6)) if mode > 0 else _NAN,
        "heading_sigma_deg": _f(_field(d, 7)) if mode > 0 else _NAN,
        "hrp_satellites": 0 if sats is None else sats,
    }


def _classify(msg: Any) -> tuple[str, float | None, dict[str, Any]] | None:
    """(type, UTC time of day or None, fields) of a parsed sentence; None for other types."""
    d: list[str] = list(msg.data)
    if isinstance(msg, pynmea2.ProprietarySentence):
        if msg.manufacturer == "SSN" and _field(d, 1) == "HRP":
            return "HRP", _tod(_field(d, 2)), _hrp(d)
        return None
    if isinstance(msg, pynmea2.GGA):
        return "GGA", _tod(_field(d, 0)), _gga(d)
    if isinstance(msg, pynmea2.RMC):
        return "RMC", _tod(_field(d, 0)), _rmc(d)
    if isinstance(msg, pynmea2.VTG):
        return "VTG", None, _vtg(d)
    if isinstance(msg, pynmea2.GST):
        return "GST", _tod(_field(d, 0)), _gst(d)
    if isinstance(msg, pynmea2.HDT):
        return "HDT", None, _hdt(d)
    return None


# --- reader -------------------------------------------------------------------------------


@dataclass(slots=True)
class NmeaStats:
    """What a reader has seen. ``sentences == valid + bad_checksum + unparsed`` always.

    Attributes:
        sentences: candidate sentences (non-blank lines, or ``$``-fragments of a line).
        valid: sentences read (checksum verified, a type Rowpilot reads, fields converted).
        bad_checksum: complete sentences whose checksum does not match.
        unparsed: garbage, truncated lines, malformed fields, types not read.
        by_type: valid sentences per type (GGA, RMC, VTG, GST, HDT, HRP).
        other_types: well-formed sentences of types Rowpilot does not read, per type (counted
            in ``unparsed``), e.g. ``GPGSV``.
        gga_indicators: valid GGA sentences per quality indicator.
    """

    sentences: int = 0
    valid: int = 0
    bad_checksum: int = 0
    unparsed: int = 0
    by_type: Counter[str] = field(default_factory=Counter)
    other_types: Counter[str] = field(default_factory=Counter)
    gga_indicators: Counter[int] = field(default_factory=Counter)

    @property
    def fixes(self) -> int:
        """GGA sentences with a quality indicator above 0."""
        return sum(n for q, n in self.gga_indicators.items() if q > 0)

    @property
    def rtk_fixed(self) -> int:
        """GGA sentences with quality 4 (RTK fixed)."""
        return self.gga_indicators[4]

    @property
    def rtk_float(self) -> int:
        """GGA sentences with quality 5 (RTK float)."""
        return self.gga_indicators[5]


class _Open:
    """The epoch being assembled."""

    __slots__ = ("emitted", "key", "parts", "received_s", "time_s")

    def __init__(self, key: int, time_s: float) -> None:
        self.key = key
        self.time_s = time_s
        self.parts: dict[str, dict[str, Any]] = {}
        self.received_s = _NAN
        self.emitted = False


# Lowest priority first: later parts overwrite earlier ones where they have a value.
_MERGE_ORDER = ("HRP", "VTG", "RMC", "GST", "HDT", "GGA")
_EPOCH_FIELDS = frozenset(NmeaEpoch.__dataclass_fields__)
#: A VTG or HDT waiting for the next epoch is dropped if that epoch opens later than this.
_PENDING_MAX_AGE_S = 1.0


class NmeaReader:
    """Streaming NMEA 0183 reader: bytes in, counted sentences and assembled epochs out.

    Feed it whatever arrives (partial lines are kept until their end comes); it never raises
    on bad input. Time is injected: ``feed`` takes the arrival time on the caller's clock, and
    the staleness checks take the current time.

    Args:
        stale_after_s: without an epoch with a position fix for longer than this, the data is
            stale and :meth:`quality` reports NONE (the issue's 0.5 s).
        max_line_bytes: a line longer than this without a line end is discarded as garbage
            (NMEA allows 82 characters; proprietary sentences are longer).
    """

    def __init__(self, *, stale_after_s: float = 0.5, max_line_bytes: int = 1024) -> None:
        self.stale_after_s = stale_after_s
        self.max_line_bytes = max_line_bytes
        self.stats = NmeaStats()
        self.last_epoch: NmeaEpoch | None = None
        self.last_fix_s = -math.inf
        self._buf = bytearray()
        self._discarding = False
        self._open: _Open | None = None
        self._expected: frozenset[str] | None = None
        self._incomplete = 0
        self._pending: dict[str, tuple[dict[str, Any], float]] = {}
        self._date: date | None = None
        self._day = 0
        self._last_time_s: float | None = None
        self._out: list[NmeaEpoch] = []

    # -- input --

    def feed(self, data: bytes | str, now_s: float = _NAN) -> list[NmeaEpoch]:
        """Take received bytes; returns the epochs they completed, oldest first.

        Args:
            data: any bytes (or text) from the receiver, not necessarily whole lines.
            now_s: their arrival time on the caller's clock (nan if unknown, e.g. a log).
        """
        if isinstance(data, str):
            data = data.encode("ascii", "replace")
        buf = self._buf
        buf += data
        start = 0
        n = len(buf)
        while start < n:
            cr = buf.find(b"\r", start)
            lf = buf.find(b"\n", start)
            ends = [i for i in (cr, lf) if i >= 0]
            if not ends:
                break
            end = min(ends)
            self._line(bytes(buf[start:end]), now_s)
            start = end + 1
        del buf[:start]
        if len(buf) > self.max_line_bytes:
            self._overflow(now_s)
        out, self._out = self._out, []
        return out

    def flush(self) -> list[NmeaEpoch]:
        """End of input: the last line even without its line end, and the epoch still being
        assembled."""
        if self._buf.strip() and not self._discarding:
            self._line(bytes(self._buf), _NAN)
        self._buf.clear()
        o = self._open
        if o is not None and not o.emitted:
            self._emit(o)
        out, self._out = self._out, []
        return out

    def _overflow(self, now_s: float) -> None:
        """A line too long: count it once and resynchronise at its last ``$``."""
        buf = self._buf
        cut = buf.rfind(b"$")
        if not self._discarding:
            self.stats.sentences += 1
            self.stats.unparsed += 1
        if cut > 0 and len(buf) - cut <= self.max_line_bytes:
            del buf[:cut]
            self._discarding = False
        else:
            buf.clear()
            self._discarding = True

    def _line(self, raw: bytes, now_s: float) -> None:
        discarding, self._discarding = self._discarding, False
        text = raw.decode("ascii", "replace").strip()
        if not text:
            return
        pieces = text.split("$")
        head = pieces[0].strip()
        if head and not discarding:
            self._count_unparsed()
        for piece in pieces[1:]:
            self._sentence("$" + piece.strip(), now_s)

    def _count_unparsed(self, other_type: str | None = None) -> None:
        self.stats.sentences += 1
        self.stats.unparsed += 1
        if other_type is not None:
            self.stats.other_types[other_type] += 1

    def _sentence(self, s: str, now_s: float) -> None:
        st = self.stats
        if _SENTENCE_RE.fullmatch(s) is None:
            self._count_unparsed()
            return
        try:
            msg = pynmea2.parse(s, check=True)
        except pynmea2.ChecksumError:
            st.sentences += 1
            st.bad_checksum += 1
            return
        except Exception:  # any failure of the third-party parser on hostile bytes
            self._count_unparsed()
            return
        try:
            found = _classify(msg)
        except Exception:  # a field that does not convert
            self._count_unparsed()
            return
        if found is None:
            self._count_unparsed(s[1 : s.find(",")] if "," in s else s[1:-3])
            return
        kind, tod, values = found
        st.sentences += 1
        st.valid += 1
        st.by_type[kind] += 1
        if kind == "GGA":
            st.gga_indicators[values["indicator"]] += 1
        self._add(kind, tod, values, now_s)

    # -- epochs --

    def _add(self, kind: str, tod: float | None, values: dict[str, Any], now_s: float) -> None:
        o = self._open
        if tod is None:
            if o is not None and kind not in o.parts:
                if not o.emitted:
                    o.parts[kind] = values
                    o.received_s = now_s
                    self._maybe_complete(o)
                elif self._expected is not None:
                    self._expected |= {kind}  # late for its epoch: wait for it next time
            else:  # the open epoch has one already: this one starts the next epoch
                self._pending[kind] = (values, now_s)
            return
        key = round(tod * 1000.0)
        if o is not None and o.key == key:
            if o.emitted:
                if self._expected is not None:
                    self._expected |= {kind}  # it comes after the rest: wait for it next time
            elif kind not in o.parts:
                o.parts[kind] = values
                o.received_s = now_s
                self._maybe_complete(o)
            return
        if o is not None and not o.emitted:
            # Closed by a newer epoch. The first time, that teaches what an epoch holds; later
            # a sentence was lost, or the receiver stopped sending a type: relearn only when
            # it happens three epochs in a row.
            self._incomplete += 1
            if self._expected is None or self._incomplete >= 3:
                self._expected = frozenset(o.parts)
                self._incomplete = 0
            self._emit(o)
        if self._last_time_s is not None and tod < self._last_time_s - _DAY_S / 2.0:
            self._day += 1
            if self._date is not None:
                self._date += timedelta(days=1)
        self._last_time_s = tod
        o = self._open = _Open(key, tod)
        o.parts[kind] = values
        o.received_s = now_s
        for k, (v, t) in self._pending.items():
            if k not in o.parts and not now_s - t > _PENDING_MAX_AGE_S:
                o.parts[k] = v
        self._pending.clear()
        self._maybe_complete(o)

    def _maybe_complete(self, o: _Open) -> None:
        if self._expected is not None and o.parts.keys() >= self._expected:
            self._incomplete = 0
            self._emit(o)

    def _emit(self, o: _Open) -> None:
        o.emitted = True
        kw: dict[str, Any] = {}
        for kind in _MERGE_ORDER:
            part = o.parts.get(kind)
            if part is None:
                continue
            for k, v in part.items():
                if v is None or (isinstance(v, float) and math.isnan(v)):
                    continue
                kw[k] = v
        if "date" in kw:
            self._date = kw["date"]
        if "satellites" not in kw and "hrp_satellites" in kw:
            kw["satellites"] = kw["hrp_satellites"]
        fields = {k: v for k, v in kw.items() if k in _EPOCH_FIELDS}
        fields["date"] = self._date
        epoch = NmeaEpoch(
            time_s=o.time_s,
            day=self._day,
            sentences=tuple(k for k in SENTENCE_TYPES if k in o.parts),
            received_s=o.received_s,
            **fields,
        )
        self.last_epoch = epoch
        if epoch.has_position:
            self.last_fix_s = epoch.received_s
        self._out.append(epoch)

    # -- staleness --

    def is_stale(self, now_s: float) -> bool:
        """Whether no epoch with a position fix has arrived for longer than stale_after_s."""
        return not now_s - self.last_fix_s <= self.stale_after_s

    def quality(self, now_s: float) -> FixQuality:
        """The latest epoch's fix quality, or NONE when the data is stale."""
        if self.last_epoch is None or self.is_stale(now_s):
            return FixQuality.NONE
        return self.last_epoch.quality


# --- log summary --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class NmeaSummary:
    """What an NMEA log holds (``rowpilot gnss read``).

    Attributes:
        stats: the reader's counts.
        epochs: epochs assembled.
        first_time, last_time: ISO 8601 UTC of the first and last epoch
            (``2008-01-14T10:00:00.100Z``; the time of day alone when the log has no date:
            no RMC or HRP), None for a log without a valid timed sentence. A date seen later
            in the log is carried back to the epochs before it.
    """

    stats: NmeaStats
    epochs: int
    first_time: str | None
    last_time: str | None

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``rowpilot gnss read --json``: exactly these nine keys."""
        s = self.stats
        return {
            "sentences": s.sentences,
            "valid": s.valid,
            "bad_checksum": s.bad_checksum,
            "unparsed": s.unparsed,
            "fixes": s.fixes,
            "rtk_fixed": s.rtk_fixed,
            "rtk_float": s.rtk_float,
            "first_time": self.first_time,
            "last_time": self.last_time,
        }

    def lines(self) -> list[str]:
        """The human-readable summary."""
        s = self.stats
        types = ", ".join(f"{t} {s.by_type[t]}" for t in SENTENCE_TYPES if s.by_type[t])
        other = ", ".join(f"{t} {n}" for t, n in sorted(s.other_types.items()))
        span = "none" if self.first_time is None else f"{self.first_time} to {self.last_time}"
        return [
            f"sentences: {s.sentences} (valid {s.valid}, bad checksum {s.bad_checksum}, "
            f"unparsed {s.unparsed})",
            f"valid by type: {types or 'none'}",
            f"types not read: {other or 'none'}",
            f"fixes: {s.fixes} (RTK fixed {s.rtk_fixed}, RTK float {s.rtk_float})",
            f"epochs: {self.epochs}",
            f"time: {span}",
        ]


def summarize_nmea(chunks: Iterable[bytes]) -> NmeaSummary:
    """Read a whole log (as chunks of bytes) and summarise it."""
    reader = NmeaReader()
    first: NmeaEpoch | None = None
    last: NmeaEpoch | None = None
    n = 0
    for chunk in chunks:
        for e in reader.feed(chunk):
            first = first or e
            last = e
            n += 1
    for e in reader.flush():
        first = first or e
        last = e
        n += 1
    if first is not None and first.date is None and last is not None and last.date is not None:
        first = replace(first, date=last.date - timedelta(days=last.day - first.day))
    return NmeaSummary(
        reader.stats,
        n,
        None if first is None else first.iso_time,
        None if last is None else last.iso_time,
    )
