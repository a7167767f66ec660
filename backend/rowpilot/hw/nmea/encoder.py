"""The NMEA 0183 encoder: an epoch into the sentences the receiver sends, checksummed (the
simulated receiver, ``sim/nmea_receiver.py``, writes them). Pure: no I/O, no clock."""

from __future__ import annotations

import math
from collections.abc import Iterable
from datetime import date

from rowpilot.hw.nmea.epoch import KNOT_MPS, SENTENCE_TYPES, NmeaEpoch
from rowpilot.sensors.fix import FixQuality

#: The GGA quality indicator written for each fix quality.
GGA_INDICATOR = {
    FixQuality.NONE: 0,
    FixQuality.GPS: 1,
    FixQuality.DGPS: 2,
    FixQuality.RTK_FIXED: 4,
    FixQuality.RTK_FLOAT: 5,
}

#: FAA mode indicator of RMC and VTG (NMEA 2.3) per quality.
FAA_MODE = {
    FixQuality.RTK_FIXED: "R",
    FixQuality.RTK_FLOAT: "F",
    FixQuality.DGPS: "D",
    FixQuality.GPS: "A",
    FixQuality.NONE: "N",
}

#: Attitude mode of ``$PSSN,HRP`` per quality (two antennas: heading and pitch only).
HRP_MODE = {FixQuality.RTK_FIXED: 2, FixQuality.RTK_FLOAT: 1}

_NAN = math.nan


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
    """Septentrio's ``$PSSN,HRP`` attitude sentence of an epoch (see the package docstring)."""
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
