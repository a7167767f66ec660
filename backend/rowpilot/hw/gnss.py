"""The receiver over NMEA as a :class:`~rowpilot.sensors.gnss.GnssSource`.

Reading side: :func:`open_gnss` (``serial://``, ``tcp://``, ``udp://``, ``file://``) builds an
:class:`NmeaGnssSource`: a reader thread feeds the bytes to an
:class:`~rowpilot.hw.nmea.NmeaReader`, and ``poll(now_s)`` hands navigation the same
:class:`~rowpilot.sensors.gnss.GnssReading` the simulator's :class:`GnssSim` does.

Times: a reading's ``received_s`` is its arrival on the navigation clock (the one injected;
the computer's monotonic clock for hardware). Its ``t_s``, the time of validity on that clock,
is the receiver's UTC plus an offset: the smallest (arrival − UTC) of the last 50 epochs, the
epoch that travelled fastest, minus an assumed minimum latency (``latency_s``). So ``t_s``
keeps the receiver's regular epoch spacing instead of the transport's jitter.

Staleness: when no epoch with a position has arrived for 0.5 s, ``poll`` returns one reading
with quality NONE (no position, no heading) at that moment, so whatever consumes readings sees
the loss of the receiver as poor quality without any change to the ``GnssSource`` protocol.
It comes once per loss, and not at all when the last reading handed out had no position.

The simulated receiver that writes the same sentences is ``sim/nmea_receiver.py``'s.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from dataclasses import replace
from typing import Self

from rowpilot.clock import Clock, WallClock
from rowpilot.hw.nmea import (
    NmeaEpoch,
    NmeaReader,
    NmeaStats,
)
from rowpilot.hw.streams import ByteStream, GnssUrl, open_stream, parse_gnss_url
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssReading

log = logging.getLogger("rowpilot.hw")

_NAN = math.nan
#: How many epochs the UTC-to-clock offset is the minimum of.
_OFFSET_WINDOW = 50
#: A change of (arrival − UTC) larger than this is a jump (receiver restart, log loop): the
#: offset is estimated anew.
_OFFSET_JUMP_S = 1.0


def reading_from_epoch(epoch: NmeaEpoch, t_s: float, received_s: float) -> GnssReading:
    """The core's reading of an epoch, at a time of validity on the navigation clock."""
    pos = epoch.has_position
    return GnssReading(
        t_s=t_s,
        lat_deg=epoch.lat_deg if pos else _NAN,
        lon_deg=epoch.lon_deg if pos else _NAN,
        height_m=epoch.height_m if pos else _NAN,
        heading_deg=epoch.heading_deg if pos else _NAN,
        quality=epoch.quality if pos else FixQuality.NONE,
        satellites=epoch.satellites if pos else 0,
        hdop=epoch.hdop if pos else _NAN,
        received_s=received_s,
    )


class NmeaGnssSource:
    """A GNSS receiver behind a byte stream, as a :class:`GnssSource`.

    Build it with :func:`open_gnss`, or give it a stream (or none, and call :meth:`feed`).
    Thread-safe: the reader thread feeds, the control loop polls.

    Args:
        stream: where the bytes come from; None to feed them by hand.
        clock: the navigation clock arrivals are stamped with (default: monotonic).
        stale_after_s: no position fix for this long is stale (poor quality).
        latency_s: the assumed minimum delay from an epoch to its arrival.
        pace: replay at the epochs' UTC pace (for a log file).
        start_s: when staleness starts counting without any fix (default: the clock's now).
    """

    def __init__(
        self,
        stream: ByteStream | None = None,
        *,
        clock: Clock | None = None,
        stale_after_s: float = 0.5,
        latency_s: float = 0.0,
        pace: bool = False,
        start_s: float | None = None,
    ) -> None:
        self.stream = stream
        self.clock: Clock = clock or WallClock()
        self.reader = NmeaReader(stale_after_s=stale_after_s)
        self.latency_s = latency_s
        self.pace = pace
        self.ended = False
        self.last_epoch: NmeaEpoch | None = None
        self._lock = threading.Lock()
        self._queue: deque[tuple[NmeaEpoch | None, GnssReading]] = deque(maxlen=1000)
        self._offsets: deque[float] = deque(maxlen=_OFFSET_WINDOW)
        self._stale_reported = False
        self._started_s = self.clock.now() if start_s is None else start_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pace_origin: tuple[float, float] | None = None

    # -- life cycle --

    def start(self) -> Self:
        """Start the reader thread (needs a stream)."""
        if self.stream is None:
            raise ValueError("no stream to read: feed() the bytes instead")
        self._thread = threading.Thread(target=self._run, name="gnss-reader", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the reader thread and close the stream."""
        self._stop.set()
        if self.stream is not None:
            self.stream.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        assert self.stream is not None
        while not self._stop.is_set():
            try:
                data = self.stream.read()
            except EOFError:
                self.feed(b"", end_of_epoch=True)
                self.ended = True
                return
            except Exception:  # a broken device must not kill the reader: log, retry
                log.exception("GNSS stream read failed")
                self._stop.wait(1.0)
                continue
            if data:
                self.feed(data)

    # -- input --

    def feed(self, data: bytes, now_s: float | None = None, *, end_of_epoch: bool = False) -> int:
        """Parse received bytes; returns how many epochs they completed.

        Args:
            data: bytes as received.
            now_s: their arrival time (default: the clock's now).
            end_of_epoch: the bytes end an epoch (the simulator's own sentences, or the end of
                a log): emit it now instead of when the next one starts.
        """
        t = self.clock.now() if now_s is None else now_s
        with self._lock:
            epochs = self.reader.feed(data, t)
            if end_of_epoch:
                epochs += self.reader.flush()
        for e in epochs:
            if self.pace:
                e = self._paced(e)
            with self._lock:
                self._queue.append((e, self._reading(e)))
                self.last_epoch = e
                # A stale marker is due only while the consumer still holds a fix.
                self._stale_reported = not e.has_position
        return len(epochs)

    def _paced(self, e: NmeaEpoch) -> NmeaEpoch:
        """Wait until the epoch is due at its UTC pace, and stamp it then."""
        utc_s = e.day * 86_400.0 + e.time_s
        now = self.clock.now()
        if self._pace_origin is None or utc_s < self._pace_origin[1]:
            self._pace_origin = (now, utc_s)
        wait = self._pace_origin[0] + (utc_s - self._pace_origin[1]) - now
        if wait > 0.0:
            self._stop.wait(wait)
        t = self.clock.now()
        with self._lock:
            # The replayed fix is as fresh as its replay.
            self.reader.last_fix_s = t if e.has_position else self.reader.last_fix_s
        return replace(e, received_s=t)

    def _reading(self, e: NmeaEpoch) -> GnssReading:
        utc_s = e.day * 86_400.0 + e.time_s
        rx = e.received_s if math.isfinite(e.received_s) else self.clock.now()
        offset = rx - utc_s
        offsets = self._offsets
        if offsets and abs(offset - offsets[-1]) > _OFFSET_JUMP_S:
            offsets.clear()
        offsets.append(offset)
        t_s = min(rx, utc_s + min(offsets) - self.latency_s)
        return reading_from_epoch(e, t_s, rx)

    # -- GnssSource --

    def poll_epochs(self, now_s: float) -> list[tuple[NmeaEpoch | None, GnssReading]]:
        """The epochs that have arrived by ``now_s``, with their readings, oldest first; the
        stale marker (a NONE reading) comes with epoch None. Use this or :meth:`poll`."""
        out = []
        with self._lock:
            q = self._queue
            while q and q[0][1].received_s <= now_s + 1e-9:
                out.append(q.popleft())
            if (
                not out
                and not self._stale_reported
                and self.reader.is_stale(now_s)
                and now_s - self._started_s > self.reader.stale_after_s
            ):
                self._stale_reported = True
                out.append((None, _stale_reading(now_s)))
        return out

    def poll(self, now_s: float) -> list[GnssReading]:
        """The readings that have arrived by ``now_s``, oldest first (GnssSource)."""
        return [r for _, r in self.poll_epochs(now_s)]

    def quality(self, now_s: float) -> FixQuality:
        """The latest fix quality; NONE when stale (no fix for ``stale_after_s``)."""
        with self._lock:
            return self.reader.quality(now_s)

    def is_stale(self, now_s: float) -> bool:
        """Whether no fix has arrived for longer than ``stale_after_s``."""
        with self._lock:
            return self.reader.is_stale(now_s)

    @property
    def stats(self) -> NmeaStats:
        """The reader's sentence counts (a copy)."""
        with self._lock:
            s = self.reader.stats
            return NmeaStats(
                s.sentences,
                s.valid,
                s.bad_checksum,
                s.unparsed,
                s.by_type.copy(),
                s.other_types.copy(),
                s.gga_indicators.copy(),
            )


def _stale_reading(now_s: float) -> GnssReading:
    return GnssReading(now_s, _NAN, _NAN, _NAN, _NAN, FixQuality.NONE, 0, _NAN, now_s)


def open_gnss(
    url: str,
    *,
    clock: Clock | None = None,
    stale_after_s: float = 0.5,
    latency_s: float = 0.0,
    start: bool = True,
) -> NmeaGnssSource:
    """A :class:`GnssSource` reading NMEA from a URL (see :mod:`rowpilot.hw.streams`).

    ``serial:///dev/ttyUSB0?baud=115200``, ``serial://loop://``, ``tcp://HOST:PORT``,
    ``udp://:PORT``, ``file:///path.nmea?pace=0`` (a file is replayed at its UTC pace unless
    ``pace=0``).

    Raises:
        ValueError: a malformed or unsupported URL.
        OSError, serial.SerialException: the device or file cannot be opened.
    """
    u: GnssUrl = parse_gnss_url(url)
    stream, _ = open_stream(u)
    pace = u.scheme == "file" and u.options.get("pace", "1") not in ("0", "false", "no")
    source = NmeaGnssSource(
        stream, clock=clock, stale_after_s=stale_after_s, latency_s=latency_s, pace=pace
    )
    return source.start() if start else source
