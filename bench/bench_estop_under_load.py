"""The emergency stop and telemetry under load: a real ``rowpilot serve`` on loopback (its own
process, the embedded simulator driving a run), a console's WebSocket in this process, and load
from other processes.

For each phase it presses the e-stop over and over (POST /api/estop until the first telemetry
frame that shows it; then reset and resume) and records every gap between telemetry frames:

* ``idle``: no load;
* ``upload-1GB``: unauthenticated 1 GB uploads streaming in, one after the other (with a
  Content-Length, and chunked);
* ``import-4.5MB``: 4.5 MB field imports (a GeoJSON field with a 77 000-vertex boundary),
  one after the other, each deleted after;
* ``reads-20``: 20 clients reading every sample of a one-hour run (36 000 samples), page by
  page, over and over.

With each phase, how late the control loop started its ticks (``GET /api/health``, the last
30 s: the phase, when phases last 30 s).

Goals on loopback: e-stop p99 <= 50 ms, no telemetry gap over 200 ms, in every phase.

Run: make bench  (or .venv/bin/python bench/bench_estop_under_load.py [--seconds S]).
Prints figures, asserts nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import httpx
import websockets

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TOKEN = "bench-estop"


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))] if s else float("nan")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def big_field(path: Path, per_edge: int = 19_300) -> int:
    """The example field with its boundary densified to ``4 * per_edge`` vertices, as GeoJSON."""
    from rowpilot.field.geojson import to_geojson
    from rowpilot.field.io import read_definition
    from rowpilot.field.synthetic import densified

    d = read_definition(REPO / "fields" / "wageningen-2008")
    text = to_geojson(replace(densified(d, per_edge), name="big"))
    path.write_text(text)
    return len(text)


# --- load generators, each in a process of its own ----------------------------------------


def load_upload(url: str, stop: multiprocessing.synchronize.Event) -> None:  # type: ignore[name-defined]
    host, port = url.removeprefix("http://").split(":")
    chunk = b"\0" * 65536
    while not stop.is_set():
        for head in (
            b"POST /api/fields HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: multipart/form-data; boundary=x\r\nContent-Length: 1000000000\r\n\r\n",
            b"POST /api/fields HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: multipart/form-data; boundary=x\r\nTransfer-Encoding: chunked\r\n\r\n",
        ):
            try:
                with socket.create_connection((host, int(port)), timeout=5) as s:
                    s.sendall(head)
                    sent = 0
                    while sent < 1_000_000_000 and not stop.is_set():
                        s.sendall(chunk)
                        sent += len(chunk)
            except OSError:
                pass  # refused and closed by the server: the next one


def load_import(url: str, path: str, stop: multiprocessing.synchronize.Event) -> None:  # type: ignore[name-defined]
    data = Path(path).read_bytes()
    auth = {"Authorization": f"Bearer {TOKEN}"}
    k = 0
    with httpx.Client(base_url=url, headers=auth, timeout=60) as c:
        while not stop.is_set():
            k += 1
            r = c.post(
                "/api/fields",
                files={"files": ("big.geojson", data, "application/geo+json")},
                data={"name": f"big-{k}"},
            )
            if r.status_code == 201:
                c.delete(f"/api/fields/{r.json()['id']}")


def load_reads(url: str, run_id: int, stop: multiprocessing.synchronize.Event) -> None:  # type: ignore[name-defined]
    def reader() -> None:
        with httpx.Client(base_url=url, timeout=60) as c:
            while not stop.is_set():
                next_url: str | None = f"/api/runs/{run_id}/samples"
                while next_url and not stop.is_set():
                    r = c.get(next_url)
                    link = r.headers.get("link")
                    next_url = link.split(";")[0].strip("<>") if link else None

    threads = [threading.Thread(target=reader) for _ in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


# --- the measurement ----------------------------------------------------------------------


async def phase(url: str, name: str, seconds: float, run_field: int) -> dict[str, float]:
    ws_url = url.replace("http://", "ws://") + f"/ws/telemetry?token={TOKEN}"
    auth = {"Authorization": f"Bearer {TOKEN}"}
    estop_ms: list[float] = []
    gaps_ms: list[float] = []
    frames = 0
    async with (
        httpx.AsyncClient(base_url=url, headers=auth, timeout=30) as http,
        websockets.connect(ws_url, max_size=None) as ws,
    ):
        last = time.perf_counter()
        waiting: float | None = None
        end = time.perf_counter() + seconds
        next_press = time.perf_counter() + 0.5
        beat = 0.0

        async def ensure_run() -> None:
            state = (await http.get("/api/state")).json()
            if state.get("run_id") is None:
                await http.post("/api/runs", json={"field_id": run_field})
            elif state.get("run_status") == "paused" and not state.get("estop"):
                await http.post(f"/api/runs/{state['run_id']}/resume")

        await ensure_run()
        while time.perf_counter() < end:
            now = time.perf_counter()
            if now - beat > 0.2:
                await ws.send(json.dumps({"type": "heartbeat"}))
                beat = now
            if waiting is None and now >= next_press:
                waiting = time.perf_counter()
                # the press itself, not waiting for its answer: the frame is the measure
                press = asyncio.create_task(
                    http.post("/api/estop", json={"source": "console", "reason": "bench"})
                )
            try:
                msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=1.0))
            except TimeoutError:
                gaps_ms.append((time.perf_counter() - last) * 1e3)
                continue
            if msg.get("type") != "telemetry":
                continue
            t = time.perf_counter()
            gaps_ms.append((t - last) * 1e3)
            last = t
            frames += 1
            if waiting is not None and msg.get("estop"):
                estop_ms.append((t - waiting) * 1e3)
                waiting = None
                await press
                await http.post("/api/estop/reset")
                await ensure_run()
                next_press = time.perf_counter() + 0.4
        health = (await http.get("/api/health")).json()
    return {
        "trials": len(estop_ms),
        "estop_p50": statistics.median(estop_ms) if estop_ms else float("nan"),
        "estop_p99": pct(estop_ms, 0.99),
        "estop_max": max(estop_ms, default=float("nan")),
        "gap_p99": pct(gaps_ms, 0.99),
        "gap_max": max(gaps_ms, default=float("nan")),
        "rate_hz": frames / seconds,
        "late_p99": health.get("control_late_p99_ms") or float("nan"),
        "late_max": health.get("control_late_max_ms") or float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each phase (s)")
    ap.add_argument("--phases", nargs="*", help="run only these phases (default: all)")
    args = ap.parse_args()
    from make_long_run import build  # beside this script

    tmp = Path(tempfile.mkdtemp())
    db = tmp / "runs.sqlite"
    long_run = build(db)
    big = tmp / "big.geojson"
    size = big_field(big)
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    server = subprocess.Popen(
        [
            str(BIN / "rowpilot"), "serve", "--port", str(port), "--db", str(db),
            "--token", TOKEN, "--viewer-port", "0", "--fields", str(REPO / "fields"),
            "--surveys", str(tmp / "surveys"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("server did not start")
            time.sleep(0.2)
        field_id = long_run["field_id"]
        print(
            f"server pid {server.pid}; one-hour run {long_run['run_id']} "
            f"({long_run['samples']} samples); field file {size / 1e6:.2f} MB; "
            f"{args.seconds:.0f} s a phase"
        )
        ctx = multiprocessing.get_context("spawn")
        loads = {
            "idle": None,
            "upload-1GB": (load_upload, (url,)),
            "import-4.5MB": (load_import, (url, str(big))),
            "reads-20": (load_reads, (url, long_run["run_id"])),
        }
        print(
            f"{'phase':<14} {'trials':>6} {'e-stop p50':>11} {'p99':>8} {'max':>8} "
            f"{'gap p99':>8} {'gap max':>8} {'frames/s':>9} {'loop late p99':>14} {'max':>8}"
        )
        for name, load in loads.items():
            if args.phases and name not in args.phases:
                continue
            stop = ctx.Event()
            proc = None
            if load is not None:
                fn, fargs = load
                proc = ctx.Process(target=fn, args=(*fargs, stop), daemon=True)
                proc.start()
                time.sleep(1.0)  # the load is on before the first press
            try:
                r = asyncio.run(phase(url, name, args.seconds, field_id))
            finally:
                stop.set()
                if proc is not None:
                    proc.join(10)
                    if proc.is_alive():
                        proc.kill()
            print(
                f"{name:<14} {r['trials']:>6} {r['estop_p50']:>8.1f} ms {r['estop_p99']:>5.1f} ms "
                f"{r['estop_max']:>5.1f} ms {r['gap_p99']:>5.0f} ms {r['gap_max']:>5.0f} ms "
                f"{r['rate_hz']:>9.1f} {r['late_p99']:>11.1f} ms {r['late_max']:>5.1f} ms"
            )
    finally:
        server.terminate()
        server.wait(10)


if __name__ == "__main__":
    main()
