"""The summary of a whole NMEA log (``rowpilot gnss read``): counts, epochs, time span."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from datetime import timedelta
from typing import Any

from rowpilot.hw.nmea.epoch import SENTENCE_TYPES, NmeaEpoch
from rowpilot.hw.nmea.parser import NmeaReader, NmeaStats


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
