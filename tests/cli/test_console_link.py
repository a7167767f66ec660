"""The console's log-in link that ``rowpilot serve`` prints: its URLs, the addresses it lists
on a wildcard, the hint on loopback, and the QR code read back from the terminal's characters
the way a phone camera would read the screen."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

import cv2
import httpx
import numpy as np

from rowpilot.cli import console_link
from rowpilot.cli.console_link import console_hosts, console_lines, console_url, lan_addresses

ROWPILOT = Path(sys.executable).with_name("rowpilot")
REPO = Path(__file__).resolve().parents[2]
ANSI = re.compile(r"\033\[[0-9;]*m")
#: Which of a cell's two modules (top, bottom) are dark, by its character.
CELLS = {" ": (0, 0), "▀": (1, 0), "▄": (0, 1), "█": (1, 1)}


def decode_qr(lines: list[str], scale: int = 8) -> str:
    """The text of a QR code drawn in half blocks: each character two modules high, scaled up
    and decoded by OpenCV."""
    rows = [ANSI.sub("", ln) for ln in lines]
    assert len({len(r) for r in rows}) == 1, "the QR's lines differ in width"
    dark = np.array(
        [[CELLS[ch][half] for ch in row] for row in rows for half in (0, 1)], dtype=np.uint8
    )
    image = np.where(dark == 1, 0, 255).astype(np.uint8)
    image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    text, _, _ = cv2.QRCodeDetector().detectAndDecode(image)
    return str(text)


def _qr_part(lines: list[str]) -> list[str]:
    return [ln for ln in lines if ln and set(ANSI.sub("", ln)) <= set(CELLS)]


# --- the links -------------------------------------------------------------------------------


def test_the_token_is_in_the_fragment_percent_encoded_only_where_needed():
    assert console_url("127.0.0.1", 8000, "Ab_-9z") == "http://127.0.0.1:8000/#token=Ab_-9z"
    assert console_url("10.0.0.7", 80, "a b+c/d&e=#") == (
        "http://10.0.0.7:80/#token=a%20b%2Bc%2Fd%26e%3D%23"
    )
    assert console_url("::1", 8000, "t") == "http://[::1]:8000/#token=t"


def test_a_wildcard_lists_each_lan_address_once_and_loopback_last():
    found = ["192.168.4.1", "127.0.1.1", "10.0.0.7", "192.168.4.1", "0.0.0.0", "fe80::1", "x"]
    for wildcard in ("0.0.0.0", "::"):
        assert console_hosts(wildcard, found) == ["192.168.4.1", "10.0.0.7", "127.0.0.1"]
    assert console_hosts("127.0.0.1", found) == ["127.0.0.1"]
    assert console_hosts("192.168.4.1", found) == ["192.168.4.1"]


def test_this_machines_own_addresses():
    hosts = console_hosts("0.0.0.0")
    assert hosts[-1] == "127.0.0.1"
    assert len(hosts) == len(set(hosts))
    assert not any(h.startswith("127.") for h in hosts[:-1])


def test_a_machine_without_a_network_lists_loopback_alone(monkeypatch):
    def unreachable(*args: object) -> None:
        raise OSError(101, "Network is unreachable")

    monkeypatch.setattr(console_link.socket.socket, "connect", unreachable)
    monkeypatch.setattr(console_link, "_interface_addresses", lambda: iter(["127.0.0.1"]))
    monkeypatch.setattr(console_link.socket, "getaddrinfo", unreachable)
    assert lan_addresses() == []
    assert console_hosts("0.0.0.0") == ["127.0.0.1"]
    # The host name is asked only when the routes and the interfaces gave nothing.
    monkeypatch.setattr(
        console_link, "_hostname_addresses", lambda: iter(["127.0.1.1", "192.168.4.1"])
    )
    assert lan_addresses() == ["192.168.4.1"]


def test_the_wildcards_qr_is_the_lan_link_and_loopback_gets_a_hint():
    lines = console_lines("0.0.0.0", 8000, "tok", qr=True, colour=False)
    links = [ln for ln in lines if ln.startswith("console: ")]
    assert links[-1] == "console: http://127.0.0.1:8000/#token=tok"
    assert decode_qr(_qr_part(lines)) == links[0].removeprefix("console: ")
    assert not any("only from this machine" in ln for ln in lines)
    lines = console_lines("127.0.0.1", 8000, "tok", qr=False, colour=False)
    assert lines[0] == "console: http://127.0.0.1:8000/#token=tok"
    assert lines[1].startswith("  reachable only from this machine: --host 0.0.0.0 makes it")
    assert len(lines) == 2  # no QR


def test_the_coloured_qr_is_dark_on_light_whatever_the_terminals_theme():
    url = "http://192.168.4.1:8000/#token=" + "x" * 32
    lines = console_link.qr_lines(url, colour=True)
    assert all(ln.startswith("\033[30;107m") and ln.endswith("\033[0m") for ln in lines)
    assert decode_qr(lines) == url
    plain = console_link.qr_lines(url, colour=False)
    assert [ANSI.sub("", ln) for ln in lines] == plain
    # The quiet zone: four light modules round the code (two lines, four columns).
    assert plain[0].strip() == plain[1].strip() == ""
    assert all(ln[:4] == ln[-4:] == "    " for ln in plain)


# --- the real command ------------------------------------------------------------------------


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serve_output(tmp_path: Path, *extra: str) -> list[str]:
    """Start ``rowpilot serve`` on a free loopback port; its stdout once it answers."""
    port = _free_port()
    args = [
        *("serve", "--port", str(port), "--viewer-port", "0", "--db", str(tmp_path / "r.sqlite")),
        *("--fields", str(REPO / "fields"), "--surveys", str(tmp_path / "surveys"), *extra),
    ]
    # Output to files: a worker process the server starts may hold a pipe open after it exits.
    out_path, err_path = tmp_path / "out.txt", tmp_path / "err.txt"
    with out_path.open("w") as out, err_path.open("w") as err:
        proc = subprocess.Popen([str(ROWPILOT), *args], stdout=out, stderr=err)
    try:
        deadline = time.monotonic() + 30
        # Everything is printed (and flushed) before uvicorn binds: once it answers, it is there.
        while True:
            try:
                httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1)
                break
            except httpx.TransportError:
                assert time.monotonic() < deadline and proc.poll() is None, err_path.read_text()
                time.sleep(0.05)
        return out_path.read_text(encoding="utf-8").splitlines()
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_serve_prints_the_console_link_and_its_qr_code(tmp_path):
    lines = _serve_output(tmp_path)
    (token_line,) = [ln for ln in lines if ln.startswith("operator token: ")]
    token = token_line.removeprefix("operator token: ").split()[0]
    (rowpilot_line,) = [ln for ln in lines if ln.startswith("Rowpilot on http://127.0.0.1:")]
    links = [ln.removeprefix("console: ") for ln in lines if ln.startswith("console: ")]
    assert len(links) == 1
    # After every line printed before, in order: the link, the hint, then the QR.
    at = lines.index(f"console: {links[0]}")
    assert at > lines.index(token_line) > lines.index(rowpilot_line)
    assert "reachable only from this machine" in lines[at + 1]
    parts = urlsplit(links[0])
    port = rowpilot_line.split(":")[2].split("/")[0]
    assert (parts.scheme, parts.hostname, str(parts.port), parts.path) == (
        "http",
        "127.0.0.1",
        port,
        "/",
    )
    assert parts.query == "" and parts.fragment == f"token={token}"
    qr = lines[at + 2 :]
    assert qr and _qr_part(qr) == qr, "\n".join(lines)
    assert decode_qr(qr) == links[0]


def test_serve_no_qr_prints_the_link_without_the_code(tmp_path):
    lines = _serve_output(tmp_path, "--no-qr", "--token", "given+token")
    assert lines[-2:] == [
        f"console: http://127.0.0.1:{lines[0].split(':')[2].split('/')[0]}/#token=given%2Btoken",
        "  reachable only from this machine: --host 0.0.0.0 makes it reachable from a phone "
        "or tablet on the robot's network (see docs/server.md)",
    ]
    assert not _qr_part(lines)
