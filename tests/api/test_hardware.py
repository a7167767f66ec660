"""The server on the hardware robot's paths, end to end with real bytes: a GNSS stream over a
real TCP socket degrading from RTK fixed to float to none (errors zeroed, then a stop after the
configured time), a wheel module going silent on the virtual CAN bus (stopped within 300 ms),
and the embedded simulator reading its own NMEA back over TCP."""

from __future__ import annotations

import itertools
import math
import re
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from rowpilot.geometry import Pose
from rowpilot.hw.nmea import NmeaReader
from rowpilot.planning.mission import Mission
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss import GnssReading, GnssSimParams
from rowpilot.sim.nmea_receiver import NmeaTcpServer, SimNmeaReceiver
from rowpilot.sim.protocol_robot import ProtocolSimRobot
from rowpilot.vehicle.params import VehicleParams

from .conftest import Heartbeat, Server, free_port, running_server


class Receiver:
    """A receiver standing still with its position antenna ``offset_m`` left of the first
    pass: NMEA epochs at 10 Hz on a TCP port, of the quality the test sets."""

    def __init__(self, tcp: NmeaTcpServer, pose: Pose, offset_m: float) -> None:
        v = VehicleParams()
        ax, ay = pose.transform(v.antenna1[0], v.antenna1[1] + offset_m)
        self.xy = (ax, ay)
        self.heading_deg = (90.0 - math.degrees(pose.heading)) % 360.0
        self.tcp = tcp
        self.quality = FixQuality.RTK_FIXED
        self.frame = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._nmea = SimNmeaReceiver(GnssSimParams())

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            t = 0.1 * k
            q = self.quality
            if q is FixQuality.NONE:
                nan = math.nan
                r = GnssReading(t, nan, nan, nan, nan, q, 0, nan, t)
            else:
                geo = self.frame.point_to_wgs84(*self.xy)
                r = GnssReading(t, geo.lat, geo.lon, 2.0, self.heading_deg, q, 12, 0.8, t)
            self.tcp.send(self._nmea.encode(r, speed_mps=0.0, course_deg=0.0))
            k += 1
            self._stop.wait(0.1)

    def __enter__(self) -> Receiver:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


@contextmanager
def _receiver_server(tmp_path) -> Iterator[tuple[Server, Receiver]]:  # type: ignore[no-untyped-def]
    with (
        NmeaTcpServer() as tcp,
        running_server(tmp_path, gnss_url=tcp.url, gnss_timeout_s=2.5) as s,
    ):
        field = s.system.field(s.system.default_field_id)
        assert field is not None
        start = Mission.for_run(field, None, None).start_pose(VehicleParams())
        rx = Receiver(tcp, start, offset_m=0.05)
        rx.frame = field.frame
        with rx:
            yield s, rx


def test_a_degrading_gnss_stream_over_tcp_zeroes_the_errors_then_stops_the_robot(tmp_path):
    with _receiver_server(tmp_path) as (server, rx), Heartbeat(server), server.ws() as ws:
        server.frames_until(ws, lambda f: f["gps_quality"] == "rtk_fixed" and f["pose"])
        # The paper's policy for a degraded fix (drive on, the errors zeroed); the default holds.
        body = {"field_id": 1, "gnss_degraded": "drive"}
        r = server.http.post("/api/runs", json=body, headers=server.auth)
        assert r.status_code == 201, r.text
        frames = server.frames_until(ws, lambda f: f["transmitted"] == "FollowPath")
        # The run begins standing until the hoe is down (4 s), then drives.
        server.frames_until(ws, lambda f: f["speed_setpoint_mps"] > 0.2, timeout=8.0)
        fixed = server.frames(ws, 5)
        # RTK fixed: the fix puts the hoe 5 cm left of the path, FollowPath crabs right (Kc = −2).
        # It steers on the fixes fused with the wheels, which drive while this receiver stands
        # still: the fused pose lies a little right of the fix.
        for f in fixed:
            e = f["lateral_error_m"]
            assert 0.03 < e <= 0.05 + 0.002, e
            assert all(-0.12 < w["angle_setpoint_rad"] < -0.05 for w in f["wheels"])
            assert all(abs(w["angle_setpoint_rad"] + 2.0 * e) < 0.02 for w in f["wheels"])
        rx.quality = FixQuality.RTK_FLOAT
        frames = server.frames_until(ws, lambda f: f["gps_quality"] == "rtk_float")
        float_frames = server.frames(ws, 6)
        # RTK float: the errors are measured (and reported) but zeroed for control (§3.3).
        for f in float_frames:
            assert f["gps_quality"] == "rtk_float" and f["transmitted"] == "FollowPath"
            assert 0.02 < f["lateral_error_m"] <= 0.05 + 0.002 and not f["estop"]
            assert all(abs(w["angle_setpoint_rad"]) < 0.01 for w in f["wheels"])
            assert f["speed_setpoint_mps"] > 0.2
        rx.quality = FixQuality.NONE
        frames = server.frames_until(ws, lambda f: f["gps_quality"] == "none")
        t_last_fix = max(f["t"] for f in float_frames + frames if f["pose"] is not None)
        assert frames[-1]["pose"] is None
        frames = server.frames_until(ws, lambda f: "gnss" in f["emergency_sources"])
        stop = frames[-1]
        # No position for 1 s: from the last tick with a position (the fix's time of
        # validity lies a little before it) to the tick that stops.
        assert 0.8 - 1e-9 <= stop["t"] - t_last_fix <= 1.2, stop["t"] - t_last_fix
        reason = stop["emergency_sources"]["gnss"]
        assert reason.startswith("no GNSS position for") and float(reason.split()[4]) >= 1.0
        assert stop["speed_setpoint_mps"] == 0.0

        # Again, on RTK float for longer than --gnss-timeout-s (2.5 s here): stopped.
        run_id = r.json()["id"]
        server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
        rx.quality = FixQuality.RTK_FIXED
        server.frames_until(ws, lambda f: f["gps_quality"] == "rtk_fixed")
        assert server.http.post("/api/estop/reset", headers=server.auth).json()["sources"] == []
        r = server.http.post("/api/runs", json=body, headers=server.auth)
        assert r.status_code == 201, r.text
        server.frames_until(ws, lambda f: f["transmitted"] == "FollowPath")
        rx.quality = FixQuality.RTK_FLOAT
        frames = server.frames_until(ws, lambda f: f["gps_quality"] == "rtk_float")
        t_float = frames[-1]["t"]
        frames = server.frames_until(ws, lambda f: "gnss" in f["emergency_sources"])
        assert 2.4 <= frames[-1]["t"] - t_float <= 2.7
        # The reason says how long the fix was degraded when it stopped (a tick late under load).
        assert re.search(
            r"GNSS fix rtk_float for 2\.[4-7] s", frames[-1]["emergency_sources"]["gnss"]
        )


def test_a_silent_wheel_module_on_the_bus_stops_the_robot_within_300_ms(tmp_path):
    with running_server(tmp_path) as server, Heartbeat(server), server.ws() as ws:
        robot = server.system.loop.robot
        assert isinstance(robot, ProtocolSimRobot)  # the default: the simulator on the bus
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201, r.text
        server.frames_until(ws, lambda f: f["speed_mps"] > 0.28)
        with server.system.loop.lock:  # between two ticks
            robot.nodes.wheels[1].silent = True
            t_fault = robot.now()
        zero = server.frames_until(ws, lambda f: f["speed_setpoint_mps"] == 0.0)[-1]
        still = server.frames_until(ws, lambda f: f["speed_mps"] < 0.01)[-1]
        assert "wheel module 1 silent" in zero["emergency_sources"]["can"]
        assert all(w["speed_setpoint_mps"] == 0.0 for w in zero["wheels"])
        assert zero["wheels"][1]["speed_mps"] is None  # nothing heard from it
        assert zero["t"] - t_fault <= 0.3 + 1e-9, zero["t"] - t_fault
        assert still["t"] - t_fault <= 1.0, still["t"] - t_fault
        # The modules' pulse-period speed reads 0 once no edge has come for 0.5 s.
        quiet = server.frames_until(
            ws, lambda f: all(not w["speed_mps"] for w in f["wheels"]), timeout=3.0
        )[-1]
        assert quiet["t"] - t_fault <= 2.0, quiet["t"] - t_fault
        assert quiet["estop"] and quiet["emergency_sources"].keys() == {"can"}


def test_the_simulator_reads_its_own_nmea_back_over_tcp(tmp_path):
    port = free_port()
    url = f"tcp://127.0.0.1:{port}"
    with running_server(tmp_path, gnss_sim_port=port, gnss_url=url) as server:
        robot = server.system.loop.robot
        assert isinstance(robot, ProtocolSimRobot) and robot.await_echo
        assert "its own NMEA over TCP" in server.system.robot_description
        with socket.create_connection(("127.0.0.1", port), timeout=5) as other:
            data = b""
            while data.count(b"\n") < 20:
                data += other.recv(4096)
        reader = NmeaReader()
        epochs = reader.feed(data)
        assert reader.stats.valid >= 12 and reader.stats.bad_checksum == 0
        assert epochs and all(e.quality is FixQuality.RTK_FIXED for e in epochs)
        with Heartbeat(server), server.ws() as ws:
            r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
            assert r.status_code == 201, r.text
            frames = server.frames_until(ws, lambda f: f["speed_mps"] > 0.28)
            frames = server.frames(ws, 10)
        for f in frames:
            p, t = f["pose"], f["true_pose"]
            assert f["gps_quality"] == "rtk_fixed" and f["transmitted"] == "FollowPath"
            assert math.hypot(p["x"] - t["x"], p["y"] - t["y"]) < 0.08
            assert not f["estop"]
        assert robot.echo_timeouts <= 2  # only while the reader learnt the epoch's sentences


def test_serve_prints_the_simulated_receivers_url_and_refuses_a_bus_without_a_receiver(
    tmp_path,
):
    import subprocess
    import sys

    from .conftest import REPO

    base = [sys.executable, "-m", "rowpilot", "serve", "--db", str(tmp_path / "d.sqlite")]
    base += ["--fields", str(REPO / "fields"), "--viewer-port", "0"]
    res = subprocess.run(
        [*base, "--port", str(free_port()), "--can", "socketcan:can0"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.strip() == (
        "error: the real robot on socketcan:can0 needs --gnss URL (its GNSS receiver)"
    )
    proc = subprocess.Popen(
        [*base, "--port", str(free_port()), "--gnss-sim-port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        assert proc.stdout is not None
        while not lines or not lines[-1].startswith("operator token"):
            line = proc.stdout.readline()
            assert line, "".join(lines)
            lines.append(line)
        url = next(ln for ln in lines if ln.startswith("simulated GNSS NMEA on ")).split()[-1]
        assert any(
            ln.startswith("robot: the embedded simulator on a private virtual") for ln in lines
        )
        host, port = url.removeprefix("tcp://").split(":")
        with socket.create_connection((host, int(port)), timeout=5) as client:
            data = b""
            while data.count(b"\n") < 12:
                data += client.recv(4096)
        assert b"$GPGGA," in data and b"$PSSN,HRP," in data
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_a_fix_flickering_over_tcp_holds_the_run_with_one_event_pair(tmp_path):
    """Rowpilot's default GNSS policy through the real NMEA path: a fix flickering between float
    and fixed at 1 Hz holds the robot, gives one event when it starts and one when RTK has been
    fixed for 3 s, and switches the GPS lamp off once and on once."""
    with _receiver_server(tmp_path) as (server, rx), Heartbeat(server), server.ws() as ws:
        server.frames_until(ws, lambda f: f["gps_quality"] == "rtk_fixed" and f["pose"])
        r = server.http.post("/api/runs", json={"field_id": 1}, headers=server.auth)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        frames = server.frames_until(ws, lambda f: f["speed_setpoint_mps"] > 0.2, timeout=8.0)
        frames = frames[-1:]  # working: RTK fixed, the lamp on
        assert frames[0]["lamps"]["gps_accurate"] is True
        for _ in range(8):
            for quality in (FixQuality.RTK_FLOAT, FixQuality.RTK_FIXED):
                rx.quality = quality
                deadline = time.monotonic() + 0.5
                while time.monotonic() < deadline:
                    frames += server.frames(ws, 1)
        held = [f for f in frames if f["t"] > frames[0]["t"] + 1.0]
        assert held and all(f["speed_setpoint_mps"] == 0.0 for f in held)
        assert not any(f["estop"] for f in frames)  # a hold, not a stop
        frames += server.frames_until(ws, lambda f: f["speed_setpoint_mps"] > 0.2, timeout=6.0)
        lamp = [f["lamps"]["gps_accurate"] for f in frames]
        changes = sum(1 for a, b in itertools.pairwise(lamp) if a != b)
        assert changes == 2 and lamp[-1] is True, lamp
        server.http.post(f"/api/runs/{run_id}/stop", headers=server.auth)
        events = server.http.get(f"/api/runs/{run_id}/events").json()
    policy = [e["data"]["gnss"] for e in events if (e.get("data") or {}).get("gnss")]
    assert policy == ["degraded", "working"]
