"""The receiver over NMEA as a :class:`~rowpilot.sensors.gnss.GnssSource`, and the simulated
receiver that emits the same sentences.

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

Simulator side: :class:`SimNmeaReceiver` writes a simulator reading as the sentences a
Septentrio would send; :class:`NmeaTcpServer` serves them to TCP clients on loopback (what
``rowpilot serve --gnss tcp://HOST:PORT`` reads); :class:`NmeaLoopbackSource` runs a simulator's
readings through the bytes and back in the same thread, deterministically.
"""

from __future__ import annotations

import contextlib
import logging
import math
import select
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from datetime import UTC, datetime, timedelta
from typing import Self

from rowpilot.clock import Clock, WallClock
from rowpilot.hw.nmea import (
    SENTENCE_TYPES,
    NmeaEpoch,
    NmeaReader,
    NmeaStats,
    encode_epoch,
    to_bytes,
)
from rowpilot.hw.streams import ByteStream, GnssUrl, open_stream, parse_gnss_url
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssReading, GnssSimParams, GnssSource

log = logging.getLogger("rowpilot.hw")

_NAN = math.nan
#: The paper's field trial (§3.1), the simulated receiver's default start: 14 January 2008.
PAPER_TRIAL_UTC = datetime(2008, 1, 14, 10, 0, 0, tzinfo=UTC)
_EARTH_RADIUS_M = 6_378_137.0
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


# --- the simulated receiver ----------------------------------------------------------------


class SimNmeaReceiver:
    """Writes the simulator's readings as the sentences a Septentrio receiver sends.

    UTC is ``start_utc + t_s`` (the simulated clock). σ in GST is the simulator's noise σ for
    the reading's quality (``vertical_factor`` times that for the height); the heading σ in
    HRP is ``heading_sigma_deg``. Speed and course are the truth when the simulator gives
    them, else the displacement since the previous reading.

    Args:
        params: the simulated receiver's settings (σ per quality).
        start_utc: the UTC instant of simulated time 0 (default: the paper's trial day).
        talker: NMEA talker of the standard sentences.
        types: the sentence types per epoch, in order.
        geoid_separation_m: geoid separation written in GGA.
    """

    def __init__(
        self,
        params: GnssSimParams | None = None,
        *,
        start_utc: datetime = PAPER_TRIAL_UTC,
        talker: str = "GP",
        types: Iterable[str] = SENTENCE_TYPES,
        geoid_separation_m: float = 0.0,
    ) -> None:
        self.params = params or GnssSimParams()
        self.start_utc = start_utc.astimezone(UTC)
        self.talker = talker
        self.types = tuple(types)
        self.geoid_separation_m = geoid_separation_m
        self._prev: GnssReading | None = None

    def epoch(
        self,
        reading: GnssReading,
        *,
        speed_mps: float | None = None,
        course_deg: float | None = None,
        roll_rad: float = 0.0,
        pitch_rad: float = 0.0,
    ) -> NmeaEpoch:
        """The epoch a reading becomes (roll positive left side up, pitch positive nose
        down, as in the simulator)."""
        utc = self.start_utc + timedelta(seconds=reading.t_s)
        midnight = utc.replace(hour=0, minute=0, second=0, microsecond=0)
        p = self.params
        q = reading.quality
        sigma = p.sigma_m(q)
        if speed_mps is None or course_deg is None:
            speed_mps, course_deg = self._displacement(reading)
        self._prev = reading
        return NmeaEpoch(
            time_s=(utc - midnight).total_seconds(),
            date=utc.date(),
            quality=q,
            lat_deg=reading.lat_deg,
            lon_deg=reading.lon_deg,
            height_m=reading.height_m,
            satellites=reading.satellites,
            hdop=reading.hdop,
            heading_deg=reading.heading_deg,
            roll_deg=math.degrees(roll_rad),
            pitch_deg=math.degrees(pitch_rad),
            speed_mps=speed_mps,
            course_deg=course_deg,
            sigma_lat_m=sigma,
            sigma_lon_m=sigma,
            sigma_height_m=sigma * p.vertical_factor,
            heading_sigma_deg=p.heading_sigma_deg if reading.has_heading else _NAN,
        )

    def _displacement(self, r: GnssReading) -> tuple[float, float]:
        prev = self._prev
        if prev is None or not (prev.has_position and r.has_position) or r.t_s <= prev.t_s:
            return (0.0, 0.0) if r.has_position else (_NAN, _NAN)
        dn = math.radians(r.lat_deg - prev.lat_deg) * _EARTH_RADIUS_M
        de = (
            math.radians(r.lon_deg - prev.lon_deg)
            * _EARTH_RADIUS_M
            * math.cos(math.radians(r.lat_deg))
        )
        dt = r.t_s - prev.t_s
        return math.hypot(de, dn) / dt, math.degrees(math.atan2(de, dn)) % 360.0

    def sentences(self, epoch: NmeaEpoch) -> list[str]:
        """The sentences of an epoch, as this receiver is configured."""
        return encode_epoch(
            epoch, talker=self.talker, types=self.types, geoid_separation_m=self.geoid_separation_m
        )

    def encode(
        self,
        reading: GnssReading,
        *,
        speed_mps: float | None = None,
        course_deg: float | None = None,
        roll_rad: float = 0.0,
        pitch_rad: float = 0.0,
    ) -> bytes:
        """The bytes of one reading on the wire (arguments as :meth:`epoch`)."""
        epoch = self.epoch(
            reading,
            speed_mps=speed_mps,
            course_deg=course_deg,
            roll_rad=roll_rad,
            pitch_rad=pitch_rad,
        )
        return to_bytes(self.sentences(epoch))


class NmeaTcpServer:
    """Serves NMEA to every TCP client connected (the simulated receiver's NMEA port).

    ``send`` never blocks the simulator: each client has a buffer of what it has not taken
    yet, written without blocking; a client that falls more than ``max_backlog`` bytes behind
    is dropped (a receiver does the same with a stalled port).

    Args:
        host: address to listen on (loopback by default).
        port: port; 0 picks a free one (see :attr:`address`).
        max_backlog: bytes a client may lag before it is dropped.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, max_backlog: int = 65536):
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(8)
        self._max_backlog = max_backlog
        self._clients: dict[socket.socket, bytearray] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.accepted = 0
        self.dropped = 0

    @property
    def address(self) -> tuple[str, int]:
        """The listening address and port."""
        host, port = self._listener.getsockname()[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        """``tcp://HOST:PORT`` for :func:`open_gnss`."""
        host, port = self.address
        return f"tcp://{host}:{port}"

    @property
    def clients(self) -> int:
        """Clients connected."""
        with self._lock:
            return len(self._clients)

    def start(self) -> Self:
        """Start accepting clients (in a thread)."""
        self._thread = threading.Thread(target=self._accept, name="nmea-server", daemon=True)
        self._thread.start()
        return self

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._listener], [], [], 0.05)
                if not ready:
                    continue
                conn, _ = self._listener.accept()
            except OSError:
                return
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._clients[conn] = bytearray()
                self.accepted += 1

    def wait_for_clients(self, n: int = 1, timeout_s: float = 5.0) -> bool:
        """Wait until at least ``n`` clients are connected (e.g. before a simulation starts)."""
        end = time.monotonic() + timeout_s
        while self.clients < n:
            if time.monotonic() >= end:
                return False
            self._stop.wait(0.01)
        return True

    def send(self, data: bytes | str | Iterable[str]) -> int:
        """Send bytes, a sentence, or sentences (CR LF added) to every client; returns how
        many clients are still connected."""
        if isinstance(data, str):
            data = to_bytes([data])
        elif not isinstance(data, bytes | bytearray):
            data = to_bytes(data)
        with self._lock:
            for conn, backlog in list(self._clients.items()):
                backlog += data
                try:
                    sent = conn.send(backlog)
                    del backlog[:sent]
                except BlockingIOError:
                    pass
                except OSError:
                    self._drop(conn)
                    continue
                if len(backlog) > self._max_backlog:
                    self._drop(conn)
            return len(self._clients)

    def _drop(self, conn: socket.socket) -> None:
        self._clients.pop(conn, None)
        self.dropped += 1
        with contextlib.suppress(OSError):
            conn.close()

    def close(self) -> None:
        """Stop listening and disconnect every client."""
        self._stop.set()
        with contextlib.suppress(OSError):
            self._listener.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            for conn in list(self._clients):
                with contextlib.suppress(OSError):
                    conn.close()
            self._clients.clear()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True, slots=True)
class Attitude:
    """The simulator's tilt at an epoch (for HRP): radians, roll positive left side up, pitch
    positive nose down."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0


class NmeaLoopbackSource:
    """A simulator's :class:`GnssSource` run through NMEA bytes and back, in one thread.

    Every reading of ``inner`` is encoded by ``receiver`` and parsed by an
    :class:`NmeaGnssSource` at its arrival time, so navigation gets exactly what a real
    receiver's sentences would give (resolution, empty fields, quality mapping) and the run
    stays deterministic. ``on_bytes`` sees the bytes too (e.g. :meth:`NmeaTcpServer.send`).

    Args:
        inner: the simulator's source (a :class:`GnssSim`).
        receiver: the sentence writer.
        attitude: the simulator's tilt at an epoch time, for HRP; none: level.
        on_bytes: called with each epoch's bytes.
    """

    def __init__(
        self,
        inner: GnssSource,
        receiver: SimNmeaReceiver,
        *,
        attitude: Callable[[float], Attitude] | None = None,
        on_bytes: Callable[[bytes], object] | None = None,
    ) -> None:
        self.inner = inner
        self.receiver = receiver
        self.attitude = attitude
        self.on_bytes = on_bytes
        self.source: NmeaGnssSource | None = None

    def poll(self, now_s: float) -> list[GnssReading]:
        """The inner source's readings since the last poll, after the NMEA round trip."""
        if self.source is None:  # staleness counts from the first poll, on the sim clock
            self.source = NmeaGnssSource(
                None, latency_s=self.receiver.params.latency_s, start_s=now_s
            )
        for r in self.inner.poll(now_s):
            att = self.attitude(r.t_s) if self.attitude is not None else Attitude()
            data = self.receiver.encode(r, roll_rad=att.roll_rad, pitch_rad=att.pitch_rad)
            if self.on_bytes is not None:
                self.on_bytes(data)
            self.source.feed(data, r.received_s, end_of_epoch=True)
        return self.source.poll(now_s)
