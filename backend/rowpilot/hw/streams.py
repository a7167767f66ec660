"""Byte streams a receiver's NMEA arrives on: a serial port, a TCP client, a UDP socket, a file.

Every stream answers :meth:`ByteStream.read`, blocking for at most its timeout and returning
``b""`` when nothing came; a file raises :class:`EOFError` at its end. Connection-oriented
streams reconnect by themselves: a TCP client whose server went away, or a serial device that
was unplugged, is opened again on the next read (after ``retry_s``), so a reader thread only
has to keep calling ``read``.

URLs (:func:`parse_gnss_url`):

* ``serial:///dev/ttyUSB0?baud=115200`` — a serial device (baud defaults to 115200, the
  receiver's usual COM setting); ``serial://loop://`` or any other pyserial URL after
  ``serial://`` (``rfc2217://host:port``, ``socket://host:port``) through
  ``serial.serial_for_url``;
* ``tcp://HOST:PORT`` — a TCP client, e.g. to the receiver's NMEA port or Rowpilot's simulated
  receiver (:class:`rowpilot.sim.nmea_receiver.NmeaTcpServer`);
* ``udp://:PORT`` or ``udp://ADDRESS:PORT`` — datagrams received on that port;
* ``file:///path/log.nmea?pace=1`` — a log, replayed at the pace of its UTC times
  (``pace=0``: as fast as it reads).
"""

from __future__ import annotations

import contextlib
import socket
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Protocol
from urllib.parse import parse_qsl, urlsplit

import serial

#: Default serial speed (the Septentrio receivers' COM ports are usually set to 115200).
DEFAULT_BAUD = 115_200


class ByteStream(Protocol):
    """A source of bytes from a receiver."""

    def read(self) -> bytes:
        """The bytes that arrived, waiting at most the stream's timeout; ``b""`` if none.

        Raises:
            EOFError: the stream has ended for good (the end of a file).
        """
        ...

    def close(self) -> None:
        """Release the device or socket; a blocked ``read`` returns soon after."""
        ...


@dataclass(frozen=True, slots=True)
class GnssUrl:
    """A parsed GNSS URL.

    Attributes:
        scheme: ``serial``, ``tcp``, ``udp`` or ``file``.
        target: the device path or pyserial URL (serial), the host (tcp, udp: the bind
            address, empty for all), or the file path.
        port: the TCP or UDP port (0 otherwise).
        options: the query, e.g. ``{"baud": "115200"}`` or ``{"pace": "0"}``.
    """

    scheme: str
    target: str
    port: int = 0
    options: dict[str, str] = field(default_factory=dict)


def parse_gnss_url(url: str) -> GnssUrl:
    """Split a GNSS URL into its parts.

    Raises:
        ValueError: an unsupported scheme or a missing port or path, with the URL.
    """
    base, _, query = url.partition("?")
    options = dict(parse_qsl(query, keep_blank_values=True))
    scheme, sep, rest = base.partition("://")
    if not sep:
        raise ValueError(f"not a GNSS URL: {url!r} (serial://, tcp://, udp:// or file://)")
    scheme = scheme.lower()
    if scheme == "serial":
        if not rest:
            raise ValueError(f"no serial device in {url!r}")
        return GnssUrl("serial", rest, 0, options)
    if scheme == "file":
        if not rest:
            raise ValueError(f"no file path in {url!r}")
        return GnssUrl("file", rest, 0, options)
    if scheme in ("tcp", "udp"):
        parts = urlsplit(f"//{rest}")
        try:
            port = parts.port
        except ValueError:
            port = None
        if port is None:
            raise ValueError(f"no port in {url!r}")
        host = parts.hostname or ""
        if scheme == "tcp" and not host:
            raise ValueError(f"no host in {url!r}")
        return GnssUrl(scheme, host, port, options)
    raise ValueError(f"unsupported GNSS URL scheme {scheme!r} in {url!r}")


class SerialStream:
    """A serial port (RS232 as on the paper's PXI, or USB), or any pyserial URL.

    Args:
        port: a device path or pyserial URL (``loop://``), or an open ``serial.Serial``-like
            object (then it is not reopened after an error).
        baud: line speed.
        timeout_s: how long one read waits.
        retry_s: after an error, how long to wait before reopening.
    """

    def __init__(
        self,
        port: str | Any,
        baud: int = DEFAULT_BAUD,
        *,
        timeout_s: float = 0.1,
        retry_s: float = 1.0,
    ) -> None:
        self._url = port if isinstance(port, str) else None
        self._baud = baud
        self._timeout = timeout_s
        self._retry = retry_s
        self._closed = threading.Event()
        self.errors = 0
        self.port: Any = self._open() if isinstance(port, str) else port

    def _open(self) -> Any:
        return serial.serial_for_url(self._url, baudrate=self._baud, timeout=self._timeout)

    def read(self) -> bytes:
        """Whatever is waiting (at least one byte or the timeout)."""
        if self._closed.is_set():
            return b""
        try:
            if self.port is None:
                self.port = self._open()
            data: bytes = self.port.read(max(1, self.port.in_waiting))
            return data
        except (serial.SerialException, OSError):
            self.errors += 1
            if self._url is None:
                raise EOFError("serial port closed") from None
            with contextlib.suppress(Exception):
                self.port.close()
            self.port = None
            self._closed.wait(self._retry)
            return b""

    def close(self) -> None:
        """Close the port."""
        self._closed.set()
        if self.port is not None:
            with contextlib.suppress(Exception):
                self.port.close()


class TcpClientStream:
    """A TCP client that reconnects whenever the connection is lost or refused.

    Args:
        host, port: the server (a receiver's NMEA port, or the simulated receiver).
        timeout_s: how long one read waits.
        retry_s: wait between connection attempts.
    """

    def __init__(
        self, host: str, port: int, *, timeout_s: float = 0.1, retry_s: float = 0.2
    ) -> None:
        self.host = host
        self.port = port
        self._timeout = timeout_s
        self._retry = retry_s
        self._sock: socket.socket | None = None
        self._closed = threading.Event()
        self.connects = 0
        self.disconnects = 0

    @property
    def connected(self) -> bool:
        """Whether a connection is up."""
        return self._sock is not None

    def _drop(self) -> None:
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None
            self.disconnects += 1

    def read(self) -> bytes:
        """Bytes from the server; reconnects (and returns ``b""``) after a loss."""
        if self._closed.is_set():
            return b""
        if self._sock is None:
            try:
                sock = socket.create_connection((self.host, self.port), timeout=1.0)
            except OSError:
                self._closed.wait(self._retry)
                return b""
            sock.settimeout(self._timeout)
            self._sock = sock
            self.connects += 1
        try:
            data = self._sock.recv(65536)
        except TimeoutError:
            return b""
        except OSError:
            self._drop()
            return b""
        if not data:  # the server closed the connection
            self._drop()
        return data

    def close(self) -> None:
        """Close the connection and stop reconnecting."""
        self._closed.set()
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()


class UdpStream:
    """Datagrams on a UDP port (receivers can stream NMEA to a broadcast or unicast port).

    Args:
        host: the address to bind ("" for all).
        port: the port (0: any; see :attr:`address`).
        timeout_s: how long one read waits.
    """

    def __init__(self, host: str, port: int, *, timeout_s: float = 0.1) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        self._sock.settimeout(timeout_s)
        self._closed = False

    @property
    def address(self) -> tuple[str, int]:
        """The bound address and port."""
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def read(self) -> bytes:
        """One datagram, or ``b""``. Every datagram ends a line: receivers send whole
        sentences, and a lost datagram must not glue two half sentences together."""
        if self._closed:
            return b""
        try:
            data = self._sock.recv(65536)
        except (TimeoutError, OSError):
            return b""
        return data if data.endswith(b"\n") else data + b"\n"

    def close(self) -> None:
        """Close the socket."""
        self._closed = True
        self._sock.close()


class FileStream:
    """A log file, one line per read; :class:`EOFError` at its end.

    Pacing (replaying at the receiver's rate) is the reader's job
    (:class:`rowpilot.hw.gnss.NmeaGnssSource` with ``pace``): it knows the epochs' times.
    """

    def __init__(self, path: str | Path) -> None:
        self._file: BinaryIO = Path(path).open("rb")  # noqa: SIM115 - closed by close()

    def read(self) -> bytes:
        """The next line (at most 4 KiB)."""
        line = self._file.readline(4096)
        if not line:
            raise EOFError("end of the log")
        return line

    def close(self) -> None:
        """Close the file."""
        self._file.close()


def open_stream(url: str | GnssUrl) -> tuple[ByteStream, GnssUrl]:
    """Open the stream a GNSS URL names (a serial port or file is opened at once; a TCP client
    connects on its first read).

    Raises:
        ValueError: a malformed URL.
        OSError, serial.SerialException: the device or file cannot be opened.
    """
    u = parse_gnss_url(url) if isinstance(url, str) else url
    stream: ByteStream
    if u.scheme == "serial":
        stream = SerialStream(u.target, int(u.options.get("baud", DEFAULT_BAUD)))
    elif u.scheme == "tcp":
        stream = TcpClientStream(u.target, u.port)
    elif u.scheme == "udp":
        stream = UdpStream(u.target, u.port)
    else:
        stream = FileStream(u.target)
    return stream, u
