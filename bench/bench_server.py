"""Server latencies on loopback: e-stop (POST until the first telemetry frame showing it),
telemetry latency with 50 WebSocket clients (the loop's publish until each client has the
frame), and the control loop's period jitter.

Run: make bench  (or .venv/bin/python bench/bench_server.py). Starts a real uvicorn server on a
free loopback port with the embedded simulator (its wheel modules on python-can's virtual bus,
the default robot); prints figures, asserts nothing. Then the control loop's tick and jitter per
robot (``--can direct``, ``--can sim``, and ``--can sim`` reading its own NMEA over TCP), 20 s of
a run each; ``--robots`` runs only that part.
"""

from __future__ import annotations

import asyncio
import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

import httpx
import uvicorn
import websockets

REPO = Path(__file__).resolve().parents[1]

from rowpilot.api.app import create_app  # noqa: E402
from rowpilot.api.settings import ServerSettings  # noqa: E402
from rowpilot.api.system import build_system  # noqa: E402

TOKEN = "bench"
CLIENTS = 50


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loop_figures(label: str, seconds: float = 20.0, **overrides: object) -> None:
    """One run on a robot, a heartbeat, and the loop's jitter and tick work."""
    port = free_port()
    tmp = Path(tempfile.mkdtemp())
    settings = ServerSettings(
        port=port,
        db_path=tmp / "b.sqlite",
        token=TOKEN,
        fields_dir=REPO / "fields",
        surveys_dir=tmp / "surveys",
        viewer_port=None,
        **overrides,  # type: ignore[arg-type]
    )
    system = build_system(settings)
    server = uvicorn.Server(
        uvicorn.Config(create_app(system), host="127.0.0.1", port=port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.02)
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", headers=auth) as http:
        assert http.post("/api/runs", json={"field_id": 1}).status_code == 201
        system.loop.jitter_s.clear()
        system.loop.tick_s.clear()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            http.post("/api/heartbeat")
            time.sleep(0.2)
        frame = http.get("/api/state").json()
    jitter = [abs(j) * 1e3 for j in list(system.loop.jitter_s)[5:]]
    ticks = [t * 1e3 for t in list(system.loop.tick_s)[5:]]
    print(
        f"{label}: {len(jitter)} periods, jitter p50 {pct(jitter, 0.5):.2f} ms, "
        f"p99 {pct(jitter, 0.99):.2f} ms; tick p50 {pct(ticks, 0.5):.2f} ms, "
        f"p99 {pct(ticks, 0.99):.2f} ms; speed {frame['speed_mps']:.2f} m/s, "
        f"estop {frame['estop']}"
    )
    server.should_exit = True
    thread.join(timeout=10)


def robots() -> None:
    loop_figures("--can direct (no bus)         ", can="direct")
    loop_figures("--can sim (virtual bus)       ", can="sim")
    port = free_port()
    loop_figures(
        "--can sim, own NMEA over TCP  ",
        gnss_sim_port=port,
        gnss_url=f"tcp://127.0.0.1:{port}",
    )


def main() -> None:
    import logging
    import sys

    logging.getLogger("rowpilot").setLevel(logging.ERROR)  # the e-stops are logged as warnings
    if "--robots" in sys.argv:
        robots()
        return

    port = free_port()
    tmp = Path(tempfile.mkdtemp())
    settings = ServerSettings(
        port=port,
        db_path=tmp / "b.sqlite",
        token=TOKEN,
        fields_dir=REPO / "fields",
        surveys_dir=tmp / "surveys",
    )
    system = build_system(settings)
    # Stamp every frame with the wall time it was published, for the latency measurement.
    publish = system.hub.publish

    def stamped(frame: dict) -> None:
        frame["_pub"] = time.perf_counter()
        publish(frame)

    system.loop.publish = stamped
    server = uvicorn.Server(
        uvicorn.Config(create_app(system), host="127.0.0.1", port=port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.02)
    url = f"http://127.0.0.1:{port}"
    ws_url = f"ws://127.0.0.1:{port}/ws/telemetry?token={TOKEN}"
    auth = {"Authorization": f"Bearer {TOKEN}"}

    async def run() -> None:
        latencies: list[float] = []
        async with httpx.AsyncClient(base_url=url, headers=auth) as http:
            r = await http.post("/api/runs", json={"field_id": 1})
            assert r.status_code == 201, r.text
            clients = [await websockets.connect(ws_url) for _ in range(CLIENTS)]

            async def heartbeat() -> None:
                while True:
                    await clients[0].send(json.dumps({"type": "heartbeat"}))
                    await asyncio.sleep(0.2)

            async def listen(ws: websockets.ClientConnection, until: float) -> None:
                while time.perf_counter() < until:
                    msg = json.loads(await ws.recv())
                    if msg.get("type") == "telemetry" and "_pub" in msg:
                        latencies.append(time.perf_counter() - msg["_pub"])

            hb = asyncio.create_task(heartbeat())
            until = time.perf_counter() + 10.0
            await asyncio.gather(*(listen(ws, until) for ws in clients))
            print(
                f"telemetry latency, {CLIENTS} clients, {len(latencies)} frames: "
                f"p50 {pct(latencies, 0.5) * 1e3:.2f} ms, p99 {pct(latencies, 0.99) * 1e3:.2f} ms"
            )

            estop_ms = []
            for _ in range(20):
                ws = clients[1]
                t0 = time.perf_counter()
                await http.post("/api/estop", json={"source": "console"})
                while True:
                    msg = json.loads(await ws.recv())
                    if msg.get("type") == "telemetry" and msg.get("estop"):
                        estop_ms.append((time.perf_counter() - t0) * 1e3)
                        break
                await http.post("/api/estop/reset")
                # drain until frames show the reset
                while True:
                    msg = json.loads(await ws.recv())
                    if msg.get("type") == "telemetry" and not msg.get("estop"):
                        break
            print(
                f"e-stop latency (POST until the first frame showing it), 20 trials: "
                f"p50 {statistics.median(estop_ms):.2f} ms, p99 {pct(estop_ms, 0.99):.2f} ms, "
                f"max {max(estop_ms):.2f} ms"
            )
            hb.cancel()
            for ws in clients:
                await ws.close()

    asyncio.run(run())
    jitter = [abs(j) * 1e3 for j in list(system.loop.jitter_s)[5:]]
    ticks = [t * 1e3 for t in list(system.loop.tick_s)[5:]]
    print(
        f"control loop: {len(jitter)} periods, jitter p50 {pct(jitter, 0.5):.2f} ms, "
        f"p99 {pct(jitter, 0.99):.2f} ms; tick work p50 {pct(ticks, 0.5):.2f} ms, "
        f"p99 {pct(ticks, 0.99):.2f} ms"
    )
    server.should_exit = True
    thread.join(timeout=10)
    robots()


if __name__ == "__main__":
    main()
