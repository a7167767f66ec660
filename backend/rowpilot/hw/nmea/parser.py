"""The NMEA 0183 parser: the streaming reader, bytes in, counted sentences and assembled
epochs out. Pure: no I/O, no clock.

Reading rules (:class:`NmeaReader`): a sentence is ``$``, printable ASCII, ``*`` and two hex
digits. Each non-blank line — or each ``$``-fragment of a line, so two sentences glued together
or a truncated one followed by a whole one are told apart — counts once in ``sentences`` and
then exactly once in ``valid``, ``bad_checksum`` or ``unparsed``:

* ``bad_checksum``: complete (``*hh`` present) but the checksum does not match;
* ``unparsed``: garbage, binary, truncated (no ``*hh``: the checksum cannot be verified), fields
  that do not convert, and types Rowpilot does not read (GSV, GSA, ZDA, …: listed by type in
  ``NmeaStats.other_types``);
* ``valid``: one of the six ``SENTENCE_TYPES``, checksum verified by pynmea2, fields converted.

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
from dataclasses import dataclass, field
from datetime import date, timedelta
from typing import Any

import pynmea2

from rowpilot.hw.nmea.epoch import KNOT_MPS, SENTENCE_TYPES, NmeaEpoch
from rowpilot.sensors.fix import FixQuality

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

# RMC's FAA mode indicator (NMEA 2.3), read side.
_FROM_FAA = {"R": FixQuality.RTK_FIXED, "F": FixQuality.RTK_FLOAT, "D": FixQuality.DGPS}
_FROM_FAA |= {"A": FixQuality.GPS, "P": FixQuality.GPS}

_NAN = math.nan
_SENTENCE_RE = re.compile(r"\$[\x20-\x7e]*\*[0-9A-Fa-f]{2}")
_TIME_RE = re.compile(r"(\d{2})(\d{2})(\d{2}(?:\.\d+)?)")
_DATE_RE = re.compile(r"(\d{2})(\d{2})(\d{2})")
_DAY_S = 86_400.0


def fix_quality_from_gga(indicator: int) -> FixQuality:
    """The fix quality a GGA quality indicator means (unknown indicators: NONE)."""
    return _FROM_GGA.get(indicator, FixQuality.NONE)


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
