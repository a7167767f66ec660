"""NMEA over real transports: pyserial's loop://, TCP on loopback (with reconnection), UDP, a
file; the source's times and staleness; the simulator's receiver round trip."""

from __future__ import annotations

import math
import random
import socket
import time
from dataclasses import replace
from datetime import date

import pytest

from rowpilot.geometry import FieldFrame, Pose
from rowpilot.hw.gnss import NmeaGnssSource, open_gnss
from rowpilot.hw.nmea import NmeaEpoch, encode_epoch, to_bytes
from rowpilot.hw.streams import GnssUrl, SerialStream, UdpStream, parse_gnss_url
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import (
    Dropout,
    GnssReading,
    GnssSim,
    GnssSimParams,
    GnssSource,
    pose_from_reading,
)
from rowpilot.sim.nmea_receiver import Attitude, NmeaLoopbackSource, NmeaTcpServer, SimNmeaReceiver
from rowpilot.vehicle.params import VehicleParams

EPOCH = NmeaEpoch(
    time_s=36000.0,
    date=date(2008, 1, 14),
    quality=FixQuality.RTK_FIXED,
    lat_deg=51.9876543,
    lon_deg=5.6612345,
    height_m=2.0,
    satellites=11,
    hdop=0.9,
    heading_deg=17.0,
    speed_mps=0.3,
    course_deg=17.0,
)


def wire(k: int, **kw) -> bytes:
    return to_bytes(encode_epoch(replace(EPOCH, time_s=EPOCH.time_s + 0.1 * k, **kw)))


def collect(source: GnssSource, n: int, timeout_s: float = 5.0) -> list[GnssReading]:
    """Poll a threaded source until n readings with a position have come (or time is up)."""
    out: list[GnssReading] = []
    end = time.monotonic() + timeout_s
    while sum(r.has_position for r in out) < n and time.monotonic() < end:
        out += source.poll(time.monotonic())
        time.sleep(0.005)
    return [r for r in out if r.has_position]


def eventually(predicate, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


@pytest.mark.parametrize(
    "url, expected",
    [
        (
            "serial:///dev/ttyUSB0?baud=115200",
            GnssUrl("serial", "/dev/ttyUSB0", 0, {"baud": "115200"}),
        ),
        ("serial://loop://", GnssUrl("serial", "loop://", 0, {})),
        ("tcp://192.168.3.1:28784", GnssUrl("tcp", "192.168.3.1", 28784, {})),
        ("udp://:5000", GnssUrl("udp", "", 5000, {})),
        ("udp://0.0.0.0:5000", GnssUrl("udp", "0.0.0.0", 5000, {})),
        ("file:///var/log/run.nmea?pace=0", GnssUrl("file", "/var/log/run.nmea", 0, {"pace": "0"})),
    ],
)
def test_urls(url, expected):
    assert parse_gnss_url(url) == expected


@pytest.mark.parametrize(
    "url, message",
    [
        ("/dev/ttyUSB0", "not a GNSS URL"),
        ("tcp://host", "no port"),
        ("tcp://:5000", "no host"),
        ("ntrip://caster:2101", "unsupported GNSS URL scheme 'ntrip'"),
        ("serial://", "no serial device"),
    ],
)
def test_bad_urls_are_refused_with_the_reason(url, message):
    with pytest.raises(ValueError, match=message):
        parse_gnss_url(url)


def test_serial_loop_port():
    stream = SerialStream("loop://", timeout_s=0.02)
    with NmeaGnssSource(stream).start() as source:
        for k in range(3):
            stream.port.write(wire(k))
            time.sleep(0.1)  # at the receiver's 10 Hz
        # The first epoch comes out with the second (it taught the reader what an epoch
        # holds); from then on each as soon as it is complete.
        got = collect(source, 3)
    assert len(got) == 3 and got[0].quality is FixQuality.RTK_FIXED
    assert got[0].lat_deg == pytest.approx(EPOCH.lat_deg, abs=1e-9)
    assert got[1].t_s - got[0].t_s == pytest.approx(0.1, abs=0.05)  # thread scheduling
    assert source.stats.valid == 18


def test_open_gnss_on_a_serial_url():
    source = open_gnss("serial://loop://?baud=115200")
    try:
        assert isinstance(source, GnssSource)
        port = source.stream.port  # type: ignore[union-attr]
        assert port.baudrate == 115200
        port.write(wire(0) + wire(1) + wire(2))
        assert len(collect(source, 3)) == 3
    finally:
        source.close()


def test_tcp_from_the_simulated_receiver_with_reconnection():
    server = NmeaTcpServer().start()
    host, port = server.address
    source = open_gnss(server.url)
    try:
        assert server.wait_for_clients(1)
        for k in range(3):
            server.send(wire(k))
        first = collect(source, 3)
        assert len(first) == 3
        assert all(r.lat_deg == pytest.approx(EPOCH.lat_deg, abs=1e-9) for r in first)
        server.close()  # the receiver goes away ...
        assert eventually(lambda: source.stream.disconnects == 1)  # type: ignore[union-attr]
        server = NmeaTcpServer(host, port).start()  # ... and comes back on the same port
        assert server.wait_for_clients(1)
        assert source.stream.connects == 2  # type: ignore[union-attr]
        for k in range(10, 13):
            server.send(wire(k))
        again = collect(source, 3)
        assert len(again) == 3 and again[-1].t_s > first[-1].t_s
    finally:
        source.close()
        server.close()


def test_tcp_server_serves_several_clients():
    with NmeaTcpServer() as server:
        readers = [open_gnss(server.url) for _ in range(2)]
        try:
            assert server.wait_for_clients(2)
            for k in range(5):
                assert server.send(wire(k)) == 2
            for r in readers:
                assert len(collect(r, 5)) == 5
        finally:
            for r in readers:
                r.close()


def test_tcp_server_drops_a_client_that_stopped_reading_without_blocking():
    with NmeaTcpServer(max_backlog=65536) as server:
        stalled = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stalled.connect(server.address)
        try:
            assert server.wait_for_clients(1)
            chunk = b"".join(wire(k) for k in range(150))  # about 64 KB
            t0 = time.monotonic()
            sends = 0
            while server.clients and sends < 1000:
                server.send(chunk)
                sends += 1
            assert server.clients == 0 and server.dropped == 1
            assert time.monotonic() - t0 < 2.0  # the simulator was never held up
        finally:
            stalled.close()


def test_udp_datagrams():
    stream = UdpStream("127.0.0.1", 0)
    with (
        NmeaGnssSource(stream).start() as source,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        for k in range(4):
            for line in encode_epoch(replace(EPOCH, time_s=EPOCH.time_s + 0.1 * k)):
                tx.sendto(line.encode(), stream.address)  # one sentence per datagram, no CR LF
        got = collect(source, 4)
    assert len(got) == 4 and source.stats.valid == 24 and source.stats.bad_checksum == 0


def test_file_log_read_to_its_end_and_paced(tmp_path):
    log = tmp_path / "run.nmea"
    log.write_bytes(b"".join(wire(k) for k in range(5)) + b"garbage\r\n")
    with open_gnss(f"file://{log}?pace=0") as source:
        assert eventually(lambda: source.ended)
        got = source.poll(time.monotonic())
    assert len(got) == 5 and source.stats.unparsed == 1
    t0 = time.monotonic()
    with open_gnss(f"file://{log}") as paced:  # at the log's own 10 Hz
        assert eventually(lambda: paced.ended)
    assert time.monotonic() - t0 >= 0.38


def test_an_unopenable_file_raises_at_once(tmp_path):
    with pytest.raises(OSError):
        open_gnss(f"file://{tmp_path / 'missing.nmea'}")


def test_times_follow_utc_not_the_arrival_jitter():
    source = NmeaGnssSource(latency_s=0.02)
    jitter = [0.031, 0.027, 0.045, 0.030, 0.038]
    for k, j in enumerate(jitter):
        source.feed(wire(k), 100.0 + 0.1 * k + j, end_of_epoch=True)
    readings = source.poll(101.0)
    assert [r.received_s for r in readings] == pytest.approx(
        [100.0 + 0.1 * k + j for k, j in enumerate(jitter)]
    )
    # Fastest arrival 27 ms, 20 ms of it assumed minimum latency: t_s = epoch + 7 ms (+ shift).
    offsets = [r.t_s - (100.0 + 0.1 * k) for k, r in enumerate(readings)]
    assert offsets[0] == pytest.approx(0.011)  # only the first epoch known then
    assert offsets[1:] == pytest.approx([0.007] * 4)
    assert all(r.t_s <= r.received_s for r in readings)


def test_staleness_gives_one_none_reading_after_half_a_second():
    source = NmeaGnssSource(start_s=0.0)
    source.feed(wire(0), 0.03, end_of_epoch=True)
    assert [r.quality for r in source.poll(0.05)] == [FixQuality.RTK_FIXED]
    assert source.poll(0.5) == [] and source.quality(0.5) is FixQuality.RTK_FIXED
    (stale,) = source.poll(0.531)
    assert stale.quality is FixQuality.NONE and not stale.has_position and stale.t_s == 0.531
    assert source.quality(0.531) is FixQuality.NONE and source.is_stale(0.531)
    assert source.poll(1.0) == []  # once per loss
    source.feed(wire(10), 1.03, end_of_epoch=True)
    assert [r.quality for r in source.poll(1.05)] == [FixQuality.RTK_FIXED]
    source.feed(wire(11, quality=FixQuality.NONE), 1.13, end_of_epoch=True)
    assert [r.quality for r in source.poll(1.2)] == [FixQuality.NONE]
    assert source.poll(2.0) == []  # the consumer knows already: no marker


def sim_pair(params: GnssSimParams) -> tuple[GnssSim, NmeaLoopbackSource, FieldFrame]:
    frame = FieldFrame(51.98, 5.66)
    v = VehicleParams()
    direct = GnssSim(params, v, frame, random.Random(7))
    looped = GnssSim(params, v, frame, random.Random(7))
    rx = SimNmeaReceiver(params)
    return direct, NmeaLoopbackSource(looped, rx, attitude=lambda t: Attitude(0.05, -0.02)), frame


def test_simulator_readings_survive_the_nmea_round_trip():
    params = GnssSimParams(
        dropouts=(
            Dropout(1.0, 1.5, FixQuality.RTK_FLOAT),
            Dropout(2.0, 2.4, FixQuality.DGPS),
            Dropout(3.0, 3.9, FixQuality.NONE),
        )
    )
    direct, looped, frame = sim_pair(params)
    v = VehicleParams()
    wire_bytes: list[bytes] = []
    looped.on_bytes = wire_bytes.append
    pairs = []
    for k in range(50):
        te = k / params.rate_hz
        pose = Pose(10.0 + 0.03 * k, 5.0 + 0.01 * k, 0.3)
        direct.sample(te, pose)
        looped.inner.sample(te, pose)  # type: ignore[attr-defined]
        for step in range(5):
            now = te + 0.02 * step
            a, b = direct.poll(now), looped.poll(now)
            assert len(a) == len(b), now
            pairs += zip(a, b, strict=True)
    assert len(pairs) == 50 and len(wire_bytes) == 50
    for a, b in pairs:
        assert b.quality is a.quality
        assert b.t_s == pytest.approx(a.t_s, abs=1e-6)
        assert b.received_s == a.received_s
        assert b.has_position == a.has_position and b.has_heading == a.has_heading
        if a.has_position and a.has_heading:
            pa, pb = pose_from_reading(a, frame, v), pose_from_reading(b, frame, v)
            assert pa is not None and pb is not None
            assert math.hypot(pa.x - pb.x, pa.y - pb.y) < 1e-3  # well under a millimetre
            assert abs(a.heading_deg - b.heading_deg) <= 5e-4
    text = b"".join(wire_bytes).decode()
    assert "$GPGGA,100000.00," in text and ",5,10,0.80," in text  # RTK float epochs: 5
    assert "$PSSN,HRP,100000.00,140108," in text and ",2.865,1.146," in text  # roll, pitch
    assert looped.source is not None and looped.source.stats.unparsed == 0
