"""The simulated receiver (the far side of ``hw/gnss.py``): :class:`SimNmeaReceiver` writes a
simulator reading as the sentences a Septentrio would send; :class:`NmeaTcpServer` serves them to
TCP clients on loopback (what ``rowpilot serve --gnss tcp://HOST:PORT`` reads);
:class:`NmeaLoopbackSource` runs a simulator's readings through the bytes and back in the same
thread, deterministically.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Self

from rowpilot.hw.gnss import NmeaGnssSource
from rowpilot.hw.nmea import SENTENCE_TYPES, NmeaEpoch, encode_epoch, to_bytes
from rowpilot.sensors.gnss import GnssReading, GnssSimParams, GnssSource

_NAN = math.nan
#: The paper's field trial (§3.1), the simulated receiver's default start: 14 January 2008.
PAPER_TRIAL_UTC = datetime(2008, 1, 14, 10, 0, 0, tzinfo=UTC)
_EARTH_RADIUS_M = 6_378_137.0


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
        return self.round_trip(now_s).poll(now_s)

    def round_trip(self, now_s: float) -> NmeaGnssSource:
        """Write the inner source's readings since the last poll as NMEA bytes and feed them to
        the reading side, which it returns (made at the first call: staleness counts from
        then, on the sim clock)."""
        if self.source is None:
            self.source = NmeaGnssSource(
                None, latency_s=self.receiver.params.latency_s, start_s=now_s
            )
        for r in self.inner.poll(now_s):
            att = self.attitude(r.t_s) if self.attitude is not None else Attitude()
            data = self.receiver.encode(r, roll_rad=att.roll_rad, pitch_rad=att.pitch_rad)
            if self.on_bytes is not None:
                self.on_bytes(data)
            self.source.feed(data, r.received_s, end_of_epoch=True)
        return self.source
