"""The run store on real SQLite files: schema, readers, the one writer, decimation, crashes."""

from __future__ import annotations

import itertools
import math
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from rowpilot.events import Event, EventKind
from rowpilot.runs.store import (
    MIGRATIONS,
    SAMPLE_COLUMNS,
    ConflictError,
    NotFoundError,
    RunStatus,
    RunStore,
    RunWriter,
    StoreError,
    connect,
    insert_rows,
    sample_params,
    transaction,
)

POLYGON = (
    '{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": '
    "[[[5.0, 52.0], [5.001, 52.0], [5.001, 52.001], [5.0, 52.0]]]}, "
    '"properties": {}}'
)


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "runs.sqlite"


@pytest.fixture
def store(db: Path):
    s = RunStore(db, clock=lambda: 1234.5)
    yield s
    s.close()


def sample(t: float, **changes: object) -> dict[str, object]:
    """A full sample at time t, on a line going east."""
    base: dict[str, object] = {
        "t": t,
        "x": 0.5 * t,
        "y": 0.01,
        "heading": 0.0,
        "lat": 52.0 + 1e-6 * t,
        "lon": 5.0 + 1e-6 * t,
        "speed_mps": 0.5,
        "speed_setpoint_mps": 0.5,
        "lateral_error_m": 0.01,
        "heading_error_rad": -0.002,
        "gps_quality": "rtk_fixed",
        "behaviour": "FollowPath",
        "pass_index": 2,
        "act_in_mid_field": True,
        "rows_in_view": False,
        "mode": "autonomous",
        "estop": False,
        "behaviours": 0b1001,
        "wheel_fl_rad": 0.02,
        "wheel_fr_rad": 0.019,
        "wheel_rl_rad": -0.02,
        "wheel_rr_rad": -0.019,
        "hitch_m": 0.05,
        "true_x": 0.5 * t + 0.003,
        "true_y": 0.012,
        "true_heading": 0.001,
        "passes_done": 2,
        "pass_entered": True,
        "turn_leg": None,
    }
    base.update(changes)
    return base


def bulk_insert(db: Path, run_id: int, ts: list[float]) -> None:
    """Insert samples directly, as the writer's transactions do, for tests about reading."""
    conn = connect(db)
    with transaction(conn):
        insert_rows(conn, "samples", [sample_params(run_id, sample(t)) for t in ts])
    conn.close()


# --- schema ----------------------------------------------------------------------------------


def test_a_fresh_file_is_migrated_and_in_wal_mode(db: Path) -> None:
    store = RunStore(db)
    assert store.migrated == [1, 2, 3, 4, 5]
    assert store.schema_version() == len(MIGRATIONS) == 5
    store.close()

    raw = sqlite3.connect(db)
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    tables = {r[0] for r in raw.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"fields", "runs", "samples", "events", "mapped_rows"} <= tables
    columns = [r[1] for r in raw.execute("PRAGMA table_info(samples)")]
    assert columns == ["run_id", *SAMPLE_COLUMNS], "SAMPLE_COLUMNS must follow the table"
    indexes = {r[0] for r in raw.execute("SELECT name FROM sqlite_master WHERE type = 'index'")}
    assert {"samples_run_t", "events_run_t"} <= indexes
    raw.close()

    conn = connect(db)
    assert conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert conn.execute("PRAGMA synchronous").fetchone()[0] == 1  # NORMAL
    conn.close()
    assert RunStore(db).migrated == [], "reopening a current file applies nothing"


def _extra(conn: sqlite3.Connection) -> None:
    conn.execute("ALTER TABLE runs ADD COLUMN operator TEXT")
    conn.execute("CREATE TABLE weeds (run_id INTEGER, t REAL)")


def test_an_old_file_gets_only_the_new_migrations(db: Path) -> None:
    old = RunStore(db)
    run_id = old.create_run(None, {"speed_mps": 0.5}, 10.0)
    old.close()

    def applied_again(conn: sqlite3.Connection) -> None:
        raise AssertionError("a migration applied twice")

    history = (*[applied_again] * len(MIGRATIONS), _extra)
    new = RunStore(db, migrations=history)
    assert new.migrated == [len(MIGRATIONS) + 1]
    assert new.schema_version() == len(MIGRATIONS) + 1
    run = new.get_run(run_id)
    assert run is not None
    assert run["operator"] is None
    assert run["settings"] == {"speed_mps": 0.5}
    # The writer opens with the same history and finds nothing to do.
    RunWriter(db, migrations=history).close()


def test_a_failed_migration_leaves_the_previous_version(db: Path) -> None:
    RunStore(db).close()

    def broken(conn: sqlite3.Connection) -> None:
        conn.execute("CREATE TABLE half_done (x)")
        raise RuntimeError("step failed")

    with pytest.raises(RuntimeError, match="step failed"):
        RunStore(db, migrations=(*MIGRATIONS, broken))
    raw = sqlite3.connect(db)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == len(MIGRATIONS)
    assert raw.execute("SELECT name FROM sqlite_master WHERE name = 'half_done'").fetchone() is None
    raw.close()


def test_a_newer_file_is_refused(db: Path) -> None:
    RunStore(db, migrations=(*MIGRATIONS, _extra)).close()
    with pytest.raises(StoreError, match=f"version {len(MIGRATIONS) + 1} is newer than this code"):
        RunStore(db)


V1_SAMPLE_COLUMNS = SAMPLE_COLUMNS[: SAMPLE_COLUMNS.index("behaviours")]


def test_a_version_1_file_with_runs_migrates_to_the_current_version(db: Path) -> None:
    old = RunStore(db, migrations=MIGRATIONS[:1])
    assert old.schema_version() == 1
    run_id = old.create_run(None, {"speed_mps": 0.3}, 10.0)
    old.close()
    # A sample as the version-1 server wrote it (only the v1 columns exist).
    raw = connect(db)
    v1 = {k: v for k, v in sample(1.0).items() if k in V1_SAMPLE_COLUMNS}
    raw.execute(
        f"INSERT INTO samples (run_id, {', '.join(v1)}) VALUES ({', '.join('?' * (len(v1) + 1))})",
        (run_id, *v1.values()),
    )
    raw.close()

    store = RunStore(db)
    assert store.migrated == [2, 3, 4, 5] and store.schema_version() == 5
    raw = connect(db)
    assert [r[1] for r in raw.execute("PRAGMA table_info(samples)")] == ["run_id", *SAMPLE_COLUMNS]
    raw.close()
    (got,) = store.samples(run_id)
    later = SAMPLE_COLUMNS[len(V1_SAMPLE_COLUMNS) :]  # v2's, v4's and v5's columns: NULL
    assert got == {**sample(1.0), **dict.fromkeys(later)}
    # New samples of the old run carry the new columns.
    with RunWriter(db) as writer:
        writer.add_sample(run_id, sample(2.0))
    assert store.samples(run_id)[-1] == sample(2.0)
    assert [s["t"] for s in store.samples(run_id, max_points=2)] == [1.0, 2.0]
    store.close()


def test_the_sample_nearest_a_time_comes_from_two_index_lookups(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    bulk_insert(db, run_id, [0.0, 1.0, 2.0, 3.0])
    assert store.sample_near(run_id, 1.4) == sample(1.0)
    assert store.sample_near(run_id, 1.6) == sample(2.0)
    assert store.sample_near(run_id, 1.5)["t"] == 1.0, "the earlier one on a tie"
    assert store.sample_near(run_id, -5.0)["t"] == 0.0
    assert store.sample_near(run_id, 99.0)["t"] == 3.0
    # Samples without a position are skipped unless asked for.
    conn = connect(db)
    with transaction(conn):
        insert_rows(conn, "samples", [sample_params(run_id, sample(4.0, x=None))])
    conn.close()
    assert store.sample_near(run_id, 4.0)["t"] == 3.0
    assert store.sample_near(run_id, 4.0, with_position=False)["t"] == 4.0
    assert store.sample_near(store.create_run(None, {}, 0.0), 1.0) is None


# --- fields and runs ----------------------------------------------------------------------------


def test_an_edited_field_is_the_next_version_of_its_lineage(store: RunStore) -> None:
    a = store.add_field("north", POLYGON)
    b = store.add_field("north (v2)", POLYGON, version_of=a)
    c = store.add_field("north (v3)", POLYGON, version_of=a)  # from v1 again: still v3
    d = store.add_field("north (v4)", POLYGON, version_of=c)
    other = store.add_field("south", POLYGON)
    got = {f["id"]: (f["version"], f["lineage"]) for f in store.list_fields()}
    assert got == {a: (1, a), b: (2, a), c: (3, a), d: (4, a), other: (1, other)}
    run = store.create_run(b, {}, 1.0)
    assert store.get_run(run)["field_id"] == b  # a run keeps the version it drove
    with pytest.raises(NotFoundError):
        store.add_field("x", POLYGON, version_of=999)


def test_fields_round_trip_and_deleting_one_keeps_its_ended_runs(store: RunStore) -> None:
    a = store.add_field("north", POLYGON)
    b = store.add_field("south", {"type": "FeatureCollection", "features": []})
    assert store.list_fields() == [
        {"id": a, "name": "north", "created_at": 1234.5, "version": 1, "lineage": a},
        {"id": b, "name": "south", "created_at": 1234.5, "version": 1, "lineage": b},
    ]
    field = store.get_field(a)
    assert field is not None
    assert field["geojson"] == POLYGON
    assert store.get_field(999) is None
    with pytest.raises(StoreError, match="not JSON"):
        store.add_field("bad", "{nope")

    run_id = store.create_run(a, {}, 1.0)
    with pytest.raises(ConflictError, match=f"field {a} is used by run {run_id}, which is running"):
        store.delete_field(a)
    store.set_status(run_id, "completed", ended_at=2.0)
    assert store.delete_field(a) is True
    assert store.delete_field(a) is False
    run = store.get_run(run_id)
    assert run is not None
    assert run["field_id"] is None
    assert run["status"] == "completed"
    assert [f["id"] for f in store.list_fields()] == [b]


def test_runs_and_their_status(store: RunStore) -> None:
    field_id = store.add_field("north", POLYGON)
    with pytest.raises(NotFoundError, match="no field 77"):
        store.create_run(77, {}, 0.0)
    run_id = store.create_run(field_id, {"speed_mps": 0.5, "first_turn": "left"}, 100.0)
    run = store.get_run(run_id)
    assert run is not None
    assert run["status"] == RunStatus.RUNNING
    assert run["field_name"] == "north"
    assert (run["sample_count"], run["event_count"], run["t_first"], run["t_last"]) == (
        0,
        0,
        None,
        None,
    )

    store.set_status(run_id, RunStatus.PAUSED, outcome="operator paused")
    store.set_status(run_id, "stopped", stats={"rms_m": 0.012, "nan": math.nan}, ended_at=160.0)
    run = store.get_run(run_id)
    assert run is not None
    assert run["status"] == "stopped"
    assert run["outcome"] == "operator paused", "an outcome left None is kept"
    assert run["stats"] == {"rms_m": 0.012, "nan": None}
    assert run["ended_at"] == 160.0
    with pytest.raises(StoreError, match="'finished' is not one of"):
        store.set_status(run_id, "finished")
    with pytest.raises(NotFoundError, match="no run 999"):
        store.set_status(999, "aborted")
    assert store.get_run(999) is None

    other = store.create_run(None, {}, 200.0)
    assert [r["id"] for r in store.list_runs()] == [run_id, other]
    assert store.list_runs()[0]["settings"] == {"speed_mps": 0.5, "first_turn": "left"}


# --- the writer ----------------------------------------------------------------------------------


def test_the_writer_stores_ten_thousand_samples_with_their_values(
    store: RunStore, db: Path
) -> None:
    run_id = store.create_run(None, {}, 0.0)
    odd = sample(0.0, heading=np.float64(math.nan), lateral_error_m=math.inf, estop=np.bool_(True))
    odd["pass_index"] = np.int64(3)
    with RunWriter(db) as writer:
        writer.add_sample(run_id, odd)
        for i in range(1, 10_000):
            writer.add_sample(run_id, sample(i * 0.1))
        writer.flush()
        stats = writer.stats
    assert stats.committed == stats.received == 10_000
    assert stats.dropped == 0
    assert stats.max_batch_rows <= 500
    rows = store.samples(run_id)
    assert len(rows) == 10_000
    assert rows[0]["heading"] is None and rows[0]["lateral_error_m"] is None, "nan/inf → NULL"
    assert rows[0]["estop"] is True and rows[0]["pass_index"] == 3
    assert rows[1] == {**sample(0.1), "t": 0.1}
    assert [r["t"] for r in rows] == [i * 0.1 for i in range(10_000)]


def test_add_sample_only_enqueues(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(db, flush_interval_s=60.0, batch_rows=1_000_000)
    assert writer.thread_ident not in (None, threading.get_ident())
    for i in range(200):
        writer.add_sample(run_id, sample(i * 0.1))
    assert store.samples(run_id) == [], "nothing is written in the caller's thread"
    assert writer.stats.committed == 0

    # Even with the database locked by another writer, add_sample returns at once.
    blocker = connect(db)
    blocker.execute("BEGIN IMMEDIATE")
    start = time.monotonic()
    for i in range(200, 1200):
        writer.add_sample(run_id, sample(i * 0.1))
    enqueue_s = time.monotonic() - start
    blocker.execute("ROLLBACK")
    blocker.close()
    assert enqueue_s < 1.0, "add_sample waited for the lock"

    writer.flush()
    assert writer.stats.committed == 1200
    assert writer.stats.batches == 1, "the thread committed them, in one transaction"
    assert len(store.samples(run_id)) == 1200
    writer.close()
    with pytest.raises(StoreError, match="closed"):
        writer.add_sample(run_id, sample(0.0))


def test_the_writer_commits_by_itself_within_the_flush_interval(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    with RunWriter(db, flush_interval_s=0.2) as writer:
        start = time.monotonic()
        writer.add_sample(run_id, sample(0.0))
        while not store.samples(run_id):
            assert time.monotonic() - start < 2.0, "not committed without flush()"
            time.sleep(0.01)
        latency_s = time.monotonic() - start
    assert 0.15 <= latency_s < 1.0


def test_the_writer_commits_every_batch_rows(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    with RunWriter(db, flush_interval_s=60.0, batch_rows=50) as writer:
        for i in range(120):
            writer.add_sample(run_id, sample(i * 0.1))
        start = time.monotonic()
        while len(store.samples(run_id)) < 100:
            assert time.monotonic() - start < 2.0, "full batches were not committed"
            time.sleep(0.01)
        assert len(store.samples(run_id)) == 100, "the partial batch waits for the interval"
        writer.flush()
        assert writer.stats.batches == 3
    assert len(store.samples(run_id)) == 120


def test_a_busy_database_keeps_the_rows_for_retry(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(db, flush_interval_s=0.05, busy_timeout_s=0.1)
    blocker = connect(db)
    blocker.execute("BEGIN IMMEDIATE")
    for i in range(100):
        writer.add_sample(run_id, sample(i * 0.1))
    with pytest.raises(StoreError, match=r"database busy for over 0\.1 s; 100 rows kept for retry"):
        writer.flush()
    blocker.execute("ROLLBACK")
    blocker.close()
    writer.flush()  # the earlier problem was reported once, the retry succeeds
    assert writer.stats.busy_retries >= 1
    assert writer.stats.dropped == 0
    assert len(store.samples(run_id)) == 100
    writer.close()


def test_the_writer_waits_out_a_short_lock(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    blocker = connect(db)
    blocker.execute("BEGIN IMMEDIATE")
    threading.Timer(0.3, lambda: blocker.execute("ROLLBACK")).start()
    with RunWriter(db, flush_interval_s=0.05) as writer:
        for i in range(10):
            writer.add_sample(run_id, sample(i * 0.1))
        writer.flush()
        assert writer.stats.busy_retries == 0, "busy_timeout waited for the lock"
    blocker.close()
    assert len(store.samples(run_id)) == 10


def test_bad_rows_are_reported_and_good_ones_kept(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(db, flush_interval_s=60.0)
    writer.add_sample(run_id, sample(0.0))
    writer.add_sample(run_id, {**sample(0.1), "speed": 0.4})
    writer.add_sample(run_id, sample(math.nan))
    writer.add_sample(run_id + 1, sample(0.2))  # no such run: the foreign key refuses it
    writer.add_sample(run_id, sample(0.3))
    with pytest.raises(StoreError, match=r"3 problem\(s\)") as info:
        writer.flush()
    message = str(info.value)
    assert "sample keys that are not columns of samples: ['speed']" in message
    assert "a sample needs a finite t" in message
    assert "FOREIGN KEY constraint failed" in message
    assert [r["t"] for r in store.samples(run_id)] == [0.0, 0.3]
    assert writer.stats.dropped == 3
    writer.flush()  # reported once

    writer.add_event(run_id, {"t": 1.0, "reason": "no kind"})
    with pytest.raises(StoreError, match="an event needs a kind"):
        writer.close()


def test_a_dead_writer_thread_is_reported(
    store: RunStore, db: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_id = store.create_run(None, {}, 0.0)
    writer = RunWriter(db, flush_interval_s=60.0)

    def bug(*args: object) -> None:
        raise RuntimeError("a bug in the writer")

    monkeypatch.setattr("rowpilot.runs.writes.insert_rows", bug)
    writer.add_sample(run_id, sample(0.0))
    with pytest.raises(StoreError, match="writer thread failed, 1 rows lost"):
        writer.flush()
    writer.add_sample(run_id, sample(0.1))  # never blocks the caller, never piles up
    assert writer.stats.dropped == 2
    with pytest.raises(StoreError, match="the writer thread has stopped"):
        writer.close()


def test_events_and_mapped_rows(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    with RunWriter(db) as writer:
        writer.add_event(
            run_id,
            Event(1.0, EventKind.SUPPRESSED, "act_in_mid_field", "FollowPath", {"p": (1.0, 2.0)}),
        )
        writer.add_event(run_id, {"t": 2.0, "kind": "emergency", "reason": "e-stop pressed"})
        writer.add_event(run_id, {"t_s": 3.0, "kind": "mode", "reason": "remote", "data": {}})
        writer.add_mapped_row(run_id, 1.5, 3.0, 0.75, 52.0, 5.0)
        writer.add_mapped_row(run_id, 2.5, 4.0, 0.75)
    events = store.events(run_id)
    assert events[0] == {
        "t": 1.0,
        "kind": "suppressed",
        "behaviour": "FollowPath",
        "reason": "act_in_mid_field",
        "data": {"p": [1.0, 2.0]},
    }
    assert [e["kind"] for e in events] == ["suppressed", "emergency", "mode"]
    assert events[1]["behaviour"] is None and events[1]["data"] == {}
    assert [e["t"] for e in store.events(run_id, t_from=2.0)] == [2.0, 3.0]
    assert [e["t"] for e in store.events(run_id, t_to=2.0)] == [1.0, 2.0]
    assert [e["kind"] for e in store.events(run_id, kinds=["mode", "emergency"])] == [
        "emergency",
        "mode",
    ]
    assert store.events(run_id, kinds=[]) == []
    assert store.mapped_rows(run_id) == [
        {"t": 1.5, "x": 3.0, "y": 0.75, "lat": 52.0, "lon": 5.0},
        {"t": 2.5, "x": 4.0, "y": 0.75, "lat": None, "lon": None},
    ]
    run = store.get_run(run_id)
    assert run is not None and run["event_count"] == 3


# --- reading -------------------------------------------------------------------------------------


def test_an_hour_at_10_hz_is_decimated_in_sql(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    ts = [i * 0.1 for i in range(36_000)]
    bulk_insert(db, run_id, ts)

    start = time.monotonic()
    rows = store.samples(run_id, max_points=1000)
    elapsed_s = time.monotonic() - start
    got = [r["t"] for r in rows]
    assert 990 <= len(rows) <= 1000
    assert got[0] == ts[0] and got[-1] == ts[-1], "first and last rows kept"
    assert all(a < b for a, b in itertools.pairwise(got)), "t strictly increasing"
    bucket_s = (ts[-1] - ts[0]) / 999
    assert max(b - a for a, b in itertools.pairwise(got)) <= bucket_s + 0.1 + 1e-9
    assert elapsed_s < 0.5
    assert rows[500] == {**sample(got[500]), "t": got[500]}, "whole rows, not aggregates"

    assert len(store.samples(run_id, max_points=36_000)) == 36_000
    assert [r["t"] for r in store.samples(run_id, max_points=2)] == [ts[0], ts[-1]]
    with pytest.raises(ValueError, match="at least 2"):
        store.samples(run_id, max_points=1)

    window = [r["t"] for r in store.samples(run_id, t_from=600.0, t_to=1200.0, max_points=100)]
    assert len(window) <= 100
    assert window[0] == pytest.approx(600.0) and window[-1] == pytest.approx(1200.0)
    run = store.get_run(run_id)
    assert run is not None
    assert (run["sample_count"], run["t_first"], run["t_last"]) == (36_000, ts[0], ts[-1])


def test_time_windows_are_inclusive(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    other = store.create_run(None, {}, 0.0)
    bulk_insert(db, run_id, [float(t) for t in range(10)])
    bulk_insert(db, other, [float(t) for t in range(10)])
    assert [r["t"] for r in store.samples(run_id, t_from=3.0, t_to=5.0)] == [3.0, 4.0, 5.0]
    assert [r["t"] for r in store.samples(run_id, t_from=8.0)] == [8.0, 9.0]
    assert [r["t"] for r in store.samples(run_id, t_to=1.0)] == [0.0, 1.0]
    assert store.samples(run_id, t_from=20.0) == []
    assert len(store.samples(run_id)) == 10, "only this run's samples"


def test_many_rows_at_one_instant_decimate_to_first_and_last(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    bulk_insert(db, run_id, [5.0] * 20)
    assert len(store.samples(run_id, max_points=5)) == 2


def test_readers_read_while_the_writer_writes(store: RunStore, db: Path) -> None:
    run_id = store.create_run(None, {}, 0.0)
    errors: list[BaseException] = []
    counts: list[list[int]] = [[], [], []]
    done = threading.Event()

    def read(seen: list[int]) -> None:
        try:
            while not done.is_set():
                run = store.get_run(run_id)
                assert run is not None
                seen.append(run["sample_count"])
                rows = store.samples(run_id, t_from=0.0, max_points=200)
                assert len(rows) <= 200
                store.events(run_id)
                store.list_runs()
        except BaseException as exc:
            errors.append(exc)

    readers = [threading.Thread(target=read, args=(seen,)) for seen in counts]
    for r in readers:
        r.start()
    with RunWriter(db, flush_interval_s=0.02, batch_rows=100) as writer:
        for i in range(20_000):
            writer.add_sample(run_id, sample(i * 0.1))
            if i % 100 == 0:
                writer.add_event(run_id, {"t": i * 0.1, "kind": "mode", "reason": "tick"})
            if i % 2000 == 0:
                time.sleep(0.02)
        writer.flush()
        # Rare synchronous writes go between the writer's batches.
        store.set_status(run_id, "completed", ended_at=2000.0)
    done.set()
    for r in readers:
        r.join()
    assert errors == []
    for seen in counts:
        assert seen == sorted(seen), "every read sees a committed prefix"
        assert len(set(seen)) > 1, "the reader saw the run grow"
    assert len(store.samples(run_id)) == 20_000


def test_a_closed_store_refuses_calls(db: Path) -> None:
    store = RunStore(db)
    store.close()
    with pytest.raises(StoreError, match="closed"):
        store.list_runs()


# --- crash safety --------------------------------------------------------------------------------

CHILD = """
import os, signal, sys, time
from rowpilot.runs.store import RunStore, RunWriter

path = sys.argv[1]
store = RunStore(path)
run_id = store.create_run(None, {"speed_mps": 0.5}, 1000.0)
writer = RunWriter(path)
start = time.monotonic()
i = 0
while True:
    t = 1000.0 + (time.monotonic() - start)
    writer.add_sample(run_id, {"t": t, "x": 0.05 * i, "y": 0.0, "lat": 52.0, "lon": 5.0})
    if i % 25 == 0:
        writer.add_event(run_id, {"t": t, "kind": "mode", "reason": "tick %d" % i})
    print(repr(t), flush=True)
    i += 1
    if t - 1000.0 > 2.5:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.01)
"""


def test_a_killed_writer_loses_at_most_the_last_second(db: Path) -> None:
    child = subprocess.run(
        [sys.executable, "-c", CHILD, str(db)], capture_output=True, text=True, timeout=30
    )
    assert child.returncode == -9, child.stderr
    enqueued = [float(line) for line in child.stdout.split()]
    assert len(enqueued) > 100

    raw = sqlite3.connect(db)
    assert raw.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
    raw.close()

    store = RunStore(db)
    (run,) = store.list_runs()
    assert run["status"] == "running", "nobody ended it"
    stored = [s["t"] for s in store.samples(run["id"])]
    assert stored == enqueued[: len(stored)], "a prefix, in order, without holes"
    assert stored[-1] >= enqueued[-1] - 1.0, (
        f"lost {enqueued[-1] - stored[-1]:.2f} s ({len(enqueued) - len(stored)} samples)"
    )
    assert store.events(run["id"]), "events committed too"

    assert store.interrupt_active_runs() == [run["id"]]
    ended = store.get_run(run["id"])
    assert ended is not None
    assert ended["status"] == "interrupted"
    assert ended["ended_at"] == pytest.approx(1000.0 + stored[-1] - stored[0])
    assert ended["outcome"] == "interrupted: the server stopped before the run ended"
    assert store.interrupt_active_runs() == []
    store.close()
