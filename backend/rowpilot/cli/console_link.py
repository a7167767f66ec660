"""The console's log-in link that ``rowpilot serve`` prints: ``http://HOST:PORT/#token=TOKEN``
for each address a browser can reach, a hint when only this machine can, and the first link as
a QR code drawn with Unicode half blocks.

The token rides in the URL fragment, which a browser never sends in a request line; the console
reads it and removes it from the address bar.
"""

from __future__ import annotations

import ipaddress
import socket
import struct
import sys
from collections.abc import Iterable, Iterator
from urllib.parse import quote

#: Listen addresses that mean "every address of this machine".
WILDCARDS = ("0.0.0.0", "::", "")
#: Targets of the UDP-connect trick: connecting a datagram socket picks the source address the
#: routing table would use and sends nothing. A documentation address (a default route reaches
#: it), then private ones (a robot's own network without a default route), none a broadcast.
_ROUTE_PROBES = ("192.0.2.1", "10.254.254.254", "172.31.254.254", "192.168.254.254")
#: ioctl(2) SIOCGIFADDR: an interface's IPv4 address (Linux).
_SIOCGIFADDR = 0x8915
#: A terminal's black text on a bright white background, whatever its theme, and the reset.
_DARK_ON_LIGHT, _RESET = "\033[30;107m", "\033[0m"
#: Two modules, top and bottom, in one character cell; the ink draws the dark modules.
_HALF_BLOCKS = {(False, False): " ", (True, False): "▀", (False, True): "▄", (True, True): "█"}


def _usable(address: str) -> bool:
    try:
        ip = ipaddress.IPv4Address(address)
    except ValueError:
        return False
    return not (ip.is_loopback or ip.is_unspecified or ip.is_multicast)


def _routed_addresses() -> Iterator[str]:
    """The source address this machine would use towards each probe (nothing sent)."""
    for target in _ROUTE_PROBES:
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.connect((target, 9))
                yield str(s.getsockname()[0])
        except OSError:  # no route there (no network at all: every probe)
            continue


def _interface_addresses() -> Iterator[str]:
    """Every interface's IPv4 address, read from the kernel (Linux; elsewhere none)."""
    if not sys.platform.startswith("linux"):
        return
    import fcntl

    try:
        names = [name for _, name in socket.if_nameindex()]
    except OSError:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for name in names:
            request = struct.pack("256s", name.encode()[:15])
            try:
                answer = fcntl.ioctl(s.fileno(), _SIOCGIFADDR, request)
            except OSError:  # an interface without an IPv4 address
                continue
            yield socket.inet_ntoa(answer[20:24])


def _hostname_addresses() -> Iterator[str]:
    """The addresses the host name resolves to (``/etc/hosts`` first; often loopback only)."""
    try:
        infos = socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)
    except OSError:
        return
    for info in infos:
        yield str(info[4][0])


def lan_addresses(found: Iterable[str] | None = None) -> list[str]:
    """This machine's non-loopback IPv4 addresses, the default route's first, each once.

    Found without the internet: the routing table (UDP connect), the interfaces, and — only if
    those gave nothing — the host name (which may ask a DNS server). ``found`` replaces the
    look-ups (tests).
    """
    if found is None:
        found = [*_routed_addresses(), *_interface_addresses()]
        if not any(_usable(a) for a in found):
            found = list(_hostname_addresses())
    return list(dict.fromkeys(a for a in found if _usable(a)))


def console_hosts(listen_host: str, found: Iterable[str] | None = None) -> list[str]:
    """The hosts of the console's links: the listen address, or for a wildcard every LAN
    address of this machine and then 127.0.0.1 (``found``: as for :func:`lan_addresses`)."""
    if listen_host in WILDCARDS:
        return [*lan_addresses(found), "127.0.0.1"]
    return [listen_host]


def is_loopback(host: str) -> bool:
    """Whether only this machine reaches ``host``."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def http_url(host: str, port: int) -> str:
    """``http://HOST:PORT`` (an IPv6 address in brackets)."""
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def console_url(host: str, port: int, token: str) -> str:
    """The console's log-in link: the token in the fragment, percent-encoded beyond the
    unreserved characters (a generated token, URL-safe base64, stays as it is)."""
    return f"{http_url(host, port)}/#token={quote(token, safe='')}"


def qr_lines(text: str, *, colour: bool) -> list[str]:
    """``text`` as a QR code in half blocks, two modules a line, with a 4-module quiet zone.

    The ink is the dark modules. With ``colour`` every line is black on bright white, so the
    code reads the same on a light and a dark terminal; without, plain characters (for a file:
    dark modules on whatever the background is).
    """
    import segno

    qr = segno.make_qr(text)  # never a Micro QR: phone cameras do not read those
    rows = [[bool(m) for m in row] for row in qr.matrix_iter(scale=1, border=4)]
    if len(rows) % 2:
        rows.append([False] * len(rows[0]))
    lines = []
    for top, bottom in zip(rows[::2], rows[1::2], strict=True):
        line = "".join(_HALF_BLOCKS[pair] for pair in zip(top, bottom, strict=True))
        lines.append(f"{_DARK_ON_LIGHT}{line}{_RESET}" if colour else line)
    return lines


def console_lines(listen_host: str, port: int, token: str, *, qr: bool, colour: bool) -> list[str]:
    """What ``serve`` prints after its token: one ``console:`` line per link, a hint when only
    this machine can open them, and (``qr``) the first link as a QR code."""
    urls = [console_url(h, port, token) for h in console_hosts(listen_host)]
    lines = [f"console: {url}" for url in urls]
    if is_loopback(listen_host):
        lines.append(
            "  reachable only from this machine: --host 0.0.0.0 makes it reachable from a phone "
            "or tablet on the robot's network (see docs/server.md)"
        )
    if qr:
        lines.extend(qr_lines(urls[0], colour=colour))
    return lines
