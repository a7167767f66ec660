"""The run store on a store that cannot write: real SQLite, really full (issue 11, item 6).

Two ways to fill it, both a real ``SQLITE_FULL`` from SQLite itself: a 4 MB tmpfs mounted by the
test and filled to ``ENOSPC`` (needs root / ``CAP_SYS_ADMIN``; skipped without), and
``PRAGMA max_page_count`` capping the database at its current size (always runs).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import sqlite3
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest

import rowpilot.runs.schema as schema_module
import rowpilot.runs.store as store_module
from rowpilot.runs.store import (
    CannotWriteError,
    NotFoundError,
    RunStatus,
    RunStore,
    RunWriter,
    StoreError,
    WriterHealth,
    connect,
    is_cannot_write,
)

BIG = "m" * 6000  # more than a 4 KiB page: storing it needs a new (overflow) page


def sample(t: float, mode: str = "autonomous") -> dict[str, object]:
    return {"t": t, "x": 0.5 * t, "y": 0.0, "heading": 0.0, "speed_mps": 0.5, "mode": mode}


@dataclass
class FullDisk:
    """A database path and how to make its store full and give the space back."""

    db: Path
    fill: Callable[[], None]
    free: Callable[[], None]


@contextmanager
def tmpfs_disk(tmp_path: Path) -> Iterator[FullDisk]:
    """A 4 MB tmpfs under ``tmp_path``; ``fill`` writes a filler file until ``ENOSPC``."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    mnt = tmp_path / "tmpfs"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    db, filler = mnt / "runs.sqlite", mnt / "filler"

    def fill() -> None:
        # An empty WAL: the next commit must allocate, so it meets the full disk at once.
        conn = connect(db)
        busy, _, _ = conn.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()
        conn.close()
        assert busy == 0 and (mnt / "runs.sqlite-wal").stat().st_size == 0
        fd = os.open(filler, os.O_WRONLY | os.O_CREAT, 0o600)
        try:
            while True:
                os.write(fd, b"\0" * 65536)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
        finally:
            os.close(fd)
        assert os.statvfs(mnt).f_bavail == 0

    try:
        yield FullDisk(db, fill, lambda: filler.unlink())
    finally:
        # A lazy unmount if a failed test left a connection open: never leak the mount.
        if subprocess.run(["umount", str(mnt)], capture_output=True, check=False).returncode:
            subprocess.run(["umount", "-l", str(mnt)], check=True)


def page_limit_disk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> FullDisk:
    """``fill`` caps every connection at the database's current size (``max_page_count``).

    The cap is a per-connection setting, so it is applied by each connection's own thread
    just before each of its transactions, the writer thread's included.
    """
    limit = [1_073_741_823]  # SQLite's default cap
    real = store_module.transaction

    @contextmanager
    def capped(conn: sqlite3.Connection, mode: str = "IMMEDIATE") -> Iterator[sqlite3.Connection]:
        conn.execute(f"PRAGMA max_page_count = {limit[0]}")  # never below the current size
        with real(conn, mode) as c:
            yield c

    # The store's own writes and the writer thread's (which finds it on the schema module).
    monkeypatch.setattr(store_module, "transaction", capped)
    monkeypatch.setattr(schema_module, "transaction", capped)

    def set_limit(pages: int) -> None:
        limit[0] = pages

    return FullDisk(
        tmp_path / "runs.sqlite", lambda: set_limit(1), lambda: set_limit(1_073_741_823)
    )


@pytest.fixture(params=["tmpfs", "max_page_count"])
def disk(
    request: pytest.FixtureRequest, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> Iterator[FullDisk]:
    if request.param == "tmpfs":
        with tmpfs_disk(tmp_path) as d:
            yield d
    else:
        yield page_limit_disk(tmp_path, monkeypatch)


@pytest.fixture
def capped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> FullDisk:
    return page_limit_disk(tmp_path, monkeypatch)


def wait_for(condition: Callable[[], bool], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.005)


FULL = "runs.sqlite: cannot write: database or disk is full"


def test_a_full_disk_keeps_every_sample_and_the_status_until_space_returns(
    disk: FullDisk,
) -> None:
    store = RunStore(disk.db)
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(disk.db, flush_interval_s=0.02, retry_interval_s=0.05)
    try:
        for i in range(50):
            writer.add_sample(run_id, sample(i))
        writer.flush()
        assert writer.health == WriterHealth(ok=True, reason=None, pending_rows=0, since=None)

        disk.fill()
        before = time.time()
        writer.add_sample(run_id, sample(50, mode=BIG))
        wait_for(lambda: not writer.health.ok)
        health = writer.health
        assert health.reason is not None and health.reason.startswith(f"{FULL} (")
        assert health.since is not None and before <= health.since <= time.time()

        for i in range(51, 300):  # the control loop goes on enqueuing, never blocked
            writer.add_sample(run_id, sample(i))
        writer.update_run(run_id, "paused")
        writer.update_run(
            run_id, RunStatus.STOPPED, outcome="operator stop", stats={"n": 300}, ended_at=30.0
        )
        with pytest.raises(CannotWriteError, match=r"rows kept, retrying\); not committed"):
            writer.flush(timeout_s=0.2)
        wait_for(lambda: writer.health.pending_rows == 252)  # 250 samples, 2 status updates
        assert writer.health.reason == f"{FULL} (252 rows kept, retrying)"
        assert writer.health.since == health.since, "since is when it became degraded"
        assert writer.stats.dropped == 0

        # Reads still work; writes through the store say what is wrong in one line.
        assert len(store.samples(run_id)) == 50
        assert store.get_run(run_id)["status"] == "running"  # type: ignore[index]
        with pytest.raises(CannotWriteError) as info:
            store.create_run(None, {"note": BIG}, 1.0)
        assert str(info.value) == FULL
        assert is_cannot_write(info.value)
        assert isinstance(info.value.__cause__, sqlite3.OperationalError)
        assert info.value.__cause__.sqlite_errorcode & 0xFF == 13  # SQLITE_FULL

        disk.free()
        writer.flush(timeout_s=5.0)
        assert writer.health == WriterHealth(ok=True, reason=None, pending_rows=0, since=None)
        stored = store.samples(run_id)
        assert [s["t"] for s in stored] == [float(i) for i in range(300)]
        assert stored[50]["mode"] == BIG
        run = store.get_run(run_id)
        assert run is not None
        assert (run["status"], run["outcome"], run["stats"], run["ended_at"]) == (
            "stopped",
            "operator stop",
            {"n": 300},
            30.0,
        )
        assert (writer.stats.received, writer.stats.committed, writer.stats.dropped) == (
            302,
            302,
            0,
        )
        writer.close()
    finally:
        with contextlib.suppress(StoreError, TimeoutError):
            writer.close()
        store.close()


def test_the_kept_backlog_is_bounded_and_what_it_drops_is_counted_and_said(
    capped: FullDisk,
) -> None:
    store = RunStore(capped.db)
    run_id = store.create_run(None, {}, 0.0)
    # No timer retries: commits are tried only at the flushes below.
    writer = RunWriter(capped.db, flush_interval_s=60.0, retry_interval_s=60.0, max_backlog_rows=50)
    capped.fill()
    writer.add_sample(run_id, sample(0, mode=BIG))
    with pytest.raises(CannotWriteError, match=r"\(1 rows kept, retrying\); not committed"):
        writer.flush(timeout_s=0.2)
    writer.update_run(run_id, "stopped", outcome="disk full")
    for i in range(1, 100):
        writer.add_sample(run_id, sample(i))
    wait_for(lambda: writer.stats.received == 101)
    # 101 enqueued, 50 kept: the status update and the newest 49 samples.
    assert writer.stats.dropped == 51
    assert writer.health.pending_rows == 50
    assert writer.health.reason == (
        f"{FULL} (50 rows kept, retrying; 51 oldest rows dropped, over 50)"
    )

    capped.free()
    with pytest.raises(StoreError, match="51 oldest rows dropped: more than 50 rows waited"):
        writer.flush(timeout_s=5.0)
    writer.flush()  # reported once
    assert writer.health.ok
    assert [s["t"] for s in store.samples(run_id)] == [float(i) for i in range(51, 100)]
    assert store.get_run(run_id)["status"] == "stopped"  # type: ignore[index]
    writer.close()
    store.close()


def test_closing_a_writer_that_cannot_write_reports_what_is_lost(capped: FullDisk) -> None:
    store = RunStore(capped.db)
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(capped.db, flush_interval_s=60.0, retry_interval_s=60.0)
    capped.fill()
    writer.add_sample(run_id, sample(0, mode=BIG))
    for i in range(1, 10):
        writer.add_sample(run_id, sample(i))
    writer.update_run(run_id, "stopped")
    with pytest.raises(StoreError, match=f"11 rows not written at close: {FULL}"):
        writer.close()
    assert writer.stats.dropped == 11
    assert store.samples(run_id) == []
    store.close()


def test_store_writes_on_a_full_store_raise_one_clear_line(capped: FullDisk) -> None:
    store = RunStore(capped.db)
    run_id = store.create_run(None, {}, 0.0)
    capped.fill()
    for write in (
        lambda: store.create_run(None, {"note": BIG}, 1.0),
        lambda: store.add_field(BIG, {"type": "FeatureCollection", "features": []}),
        lambda: store.set_status(run_id, "stopped", outcome=BIG),
    ):
        with pytest.raises(CannotWriteError) as info:
            write()
        assert str(info.value) == FULL
        assert isinstance(info.value, StoreError) and is_cannot_write(info.value)
    with pytest.raises(NotFoundError):  # other failures stay what they were
        store.set_status(run_id + 1, "stopped")
    capped.free()
    assert store.create_run(None, {"note": BIG}, 1.0) == run_id + 1
    store.close()


def test_status_updates_go_through_the_writer_in_queue_order(tmp_path: Path) -> None:
    db = tmp_path / "runs.sqlite"
    store = RunStore(db)
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(db, flush_interval_s=60.0)
    writer.add_sample(run_id, sample(0))
    writer.update_run(run_id + 1, "stopped")  # no such run: dropped alone, reported
    writer.update_run(run_id, "paused")
    writer.add_sample(run_id, sample(1))
    with pytest.raises(StoreError, match=rf"status update of run {run_id + 1} dropped: no run"):
        writer.flush()
    assert writer.stats.dropped == 1
    assert [s["t"] for s in store.samples(run_id)] == [0.0, 1.0]
    assert store.get_run(run_id)["status"] == "paused"  # type: ignore[index]

    for status in ("running", "paused", "running", "completed"):
        writer.update_run(run_id, status, ended_at=9.0 if status == "completed" else None)
    writer.flush()
    run = store.get_run(run_id)
    assert run is not None and (run["status"], run["ended_at"]) == ("completed", 9.0)
    with pytest.raises(StoreError, match="is not one of"):
        writer.update_run(run_id, "flying")
    writer.close()
    with pytest.raises(StoreError, match="closed"):
        writer.update_run(run_id, "stopped")
    store.close()


def test_which_errors_mean_the_store_cannot_write() -> None:
    def error(kind: type[sqlite3.Error], code: int) -> sqlite3.Error:
        exc = kind("x")
        exc.sqlite_errorcode = code
        return exc

    for code in (8, 10, 13, 14, 10 | (3 << 8), 8 | (1 << 8)):  # extended: IOERR_WRITE, ...
        assert is_cannot_write(error(sqlite3.OperationalError, code)), code
    for code in (5, 6, 19, 1):  # busy, locked, constraint, generic
        assert not is_cannot_write(error(sqlite3.OperationalError, code)), code
    wrapped = StoreError("wrapped")
    wrapped.__cause__ = error(sqlite3.OperationalError, 13)
    assert is_cannot_write(wrapped)
    assert not is_cannot_write(StoreError("a bad row"))
    assert not is_cannot_write(ValueError("x"))


def test_a_writer_thread_that_dies_is_an_alarm(tmp_path):
    """A bug that kills the writer thread leaves no row stored silently: health says so."""
    writer = RunWriter(tmp_path / "runs.sqlite")

    def broken(item):  # type: ignore[no-untyped-def]
        raise RuntimeError("a bug")

    writer._row = broken  # type: ignore[method-assign]
    writer.add_sample(1, {"t": 0.0})
    deadline = time.monotonic() + 5
    while writer.health.ok and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not writer.health.ok
    assert writer.health.reason == (
        "runs.sqlite: the writer thread failed (RuntimeError('a bug')); restart the server"
    )
    with pytest.raises(StoreError):
        writer.close()
