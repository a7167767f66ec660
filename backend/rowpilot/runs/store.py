"""The run store: fields, runs and their telemetry in one SQLite file.

One writer, many readers (the way datasette's ``database.py`` does it):

* :class:`RunWriter` is the one writer of the high-rate rows (samples at 10 Hz, events, mapped
  crop rows). The control loop only puts rows on a ``queue.SimpleQueue``; a daemon thread with
  its own connection commits them in batches inside ``BEGIN IMMEDIATE … COMMIT`` at least every
  ``flush_interval_s`` or every ``batch_rows`` rows. A ``kill -9`` therefore loses at most the
  rows of the last interval; what was committed survives (WAL, ``synchronous=NORMAL``: every
  commit is durable against a crash of the process, the last ones may be lost on power loss).
* :class:`RunStore` reads, from any thread (request handlers). It keeps a pool of connections,
  each used by one thread at a time, and reads inside a short transaction so a run's row and
  its counts come from one snapshot. WAL lets readers read while the writer writes.
* The rare, small writes — fields, creating a run, changing its status — are written by
  :class:`RunStore` synchronously inside ``BEGIN IMMEDIATE``; ``busy_timeout`` serialises them
  with the writer's batches.

Every write is a function of a connection run inside :func:`transaction`. The schema is a list
of migrations (:data:`MIGRATIONS`); ``PRAGMA user_version`` is the number applied so far.

Units: time ``t`` in seconds on the run's clock (the server's choice; epoch seconds give MCAP
files absolute times), ``x``/``y`` in metres in the field frame, ``heading`` and
``heading_error_rad`` in radians, ``lat``/``lon`` in degrees WGS 84, speeds in m/s.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import numbers
import queue
import sqlite3
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

from rowpilot.events import Event

_log = logging.getLogger(__name__)

Migration = Callable[[sqlite3.Connection], None]
"""A schema step: DDL and data changes on a connection already inside a transaction."""


class RunStatus(StrEnum):
    """The state of a run."""

    RUNNING = "running"
    PAUSED = "paused"
    COMPLETED = "completed"
    STOPPED = "stopped"
    ABORTED = "aborted"


ACTIVE_STATUSES = frozenset({RunStatus.RUNNING, RunStatus.PAUSED})
"""Statuses of a run that has not ended."""

SAMPLE_COLUMNS: tuple[str, ...] = (
    "t",
    "x",
    "y",
    "heading",
    "lat",
    "lon",
    "speed_mps",
    "speed_setpoint_mps",
    "lateral_error_m",
    "heading_error_rad",
    "gps_quality",
    "behaviour",
    "pass_index",
    "act_in_mid_field",
    "rows_in_view",
    "mode",
    "estop",
    # v2
    "behaviours",
    "wheel_fl_rad",
    "wheel_fr_rad",
    "wheel_rl_rad",
    "wheel_rr_rad",
)
"""Columns of a sample, in table order (after ``run_id``); also the keys a sample dict may have.

``behaviours`` is the supervisor's state as a bitmask (:func:`rowpilot.supervisor.encode_state`:
bit 2i released, bit 2i + 1 suppressed, for behaviour i of ``supervisor.BEHAVIOURS``);
``wheel_*_rad`` are the measured wheel angles, front left, front right, rear left, rear right
(NULL for a silent wheel module)."""

WHEEL_ANGLE_COLUMNS: tuple[str, ...] = (
    "wheel_fl_rad",
    "wheel_fr_rad",
    "wheel_rl_rad",
    "wheel_rr_rad",
)
"""The measured wheel angle columns, in the vehicle's wheel order (``vehicle.params.WHEELS``)."""

BOOL_SAMPLE_COLUMNS = frozenset({"act_in_mid_field", "rows_in_view", "estop"})
"""Sample columns stored as 0/1 and read back as ``bool``."""

EVENT_COLUMNS: tuple[str, ...] = ("t", "kind", "behaviour", "reason", "data")
"""Columns of an event (after ``run_id``); ``data`` is JSON."""

MAPPED_ROW_COLUMNS: tuple[str, ...] = ("t", "x", "y", "lat", "lon")
"""Columns of a mapped crop-row position (after ``run_id``)."""

_SAMPLE_NAMES = frozenset(SAMPLE_COLUMNS)
_EVENT_NAMES = frozenset({*EVENT_COLUMNS, "t_s"})
_SQLITE_BUSY = 5
_SQLITE_LOCKED = 6
# Primary result codes meaning the file cannot be written at all, whatever the row.
_SQLITE_READONLY = 8
_SQLITE_IOERR = 10
_SQLITE_FULL = 13
_SQLITE_CANTOPEN = 14
_CANNOT_WRITE_CODES = frozenset({_SQLITE_READONLY, _SQLITE_IOERR, _SQLITE_FULL, _SQLITE_CANTOPEN})
_CANNOT_WRITE_WORDS = (
    "database or disk is full",
    "disk i/o error",
    "readonly database",
    "unable to open database file",
)


class StoreError(Exception):
    """A run-store operation failed, or the writer thread could not store rows."""


class NotFoundError(StoreError):
    """The field or run named does not exist."""


class ConflictError(StoreError):
    """The operation contradicts the stored state (e.g. deleting the field of an active run)."""


class CannotWriteError(StoreError):
    """The database file cannot be written at all: disk full, I/O error, read-only, cannot open.

    The message is one line naming the file (not its folder) and the cause, e.g.
    ``runs.sqlite: cannot write: database or disk is full``.
    """


def is_cannot_write(exc: BaseException) -> bool:
    """Whether ``exc`` means the store cannot write at all, rather than that a row is bad.

    True for :class:`CannotWriteError` and for ``sqlite3`` errors whose primary result code
    (``sqlite_errorcode & 0xFF``) is ``SQLITE_FULL``, ``SQLITE_IOERR``, ``SQLITE_READONLY`` or
    ``SQLITE_CANTOPEN``, also when one of them is the ``__cause__`` of ``exc``: the condition
    to raise an alarm for and to retry after, since no row is at fault.
    """
    seen = 0
    cause: BaseException | None = exc
    while cause is not None and seen < 8:
        if isinstance(cause, CannotWriteError):
            return True
        if isinstance(cause, sqlite3.Error):
            code = getattr(cause, "sqlite_errorcode", None)
            if code is not None:
                return (code & 0xFF) in _CANNOT_WRITE_CODES
            text = str(cause).lower()
            return any(words in text for words in _CANNOT_WRITE_WORDS)
        cause, seen = cause.__cause__, seen + 1
    return False


def _cannot_write(path: Path, exc: BaseException) -> CannotWriteError:
    """The one-line error for a write that failed because the file cannot be written."""
    return CannotWriteError(f"{path.name}: cannot write: {exc}")


@contextmanager
def _raising_cannot_write(path: Path) -> Iterator[None]:
    """Turn a "cannot write" ``sqlite3`` error into :class:`CannotWriteError`; others pass."""
    try:
        yield
    except sqlite3.Error as exc:
        if is_cannot_write(exc):
            raise _cannot_write(path, exc) from exc
        raise


# --- schema --------------------------------------------------------------------------------


_V1 = (
    """CREATE TABLE fields (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL,
        geojson TEXT NOT NULL,
        created_at REAL NOT NULL
    )""",
    """CREATE TABLE runs (
        id INTEGER PRIMARY KEY,
        field_id INTEGER REFERENCES fields(id) ON DELETE SET NULL,
        started_at REAL NOT NULL,
        ended_at REAL,
        status TEXT NOT NULL,
        settings TEXT NOT NULL DEFAULT '{}',
        outcome TEXT,
        stats TEXT
    )""",
    "CREATE INDEX runs_field ON runs(field_id)",
    """CREATE TABLE samples (
        run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        t REAL NOT NULL,
        x REAL,
        y REAL,
        heading REAL,
        lat REAL,
        lon REAL,
        speed_mps REAL,
        speed_setpoint_mps REAL,
        lateral_error_m REAL,
        heading_error_rad REAL,
        gps_quality TEXT,
        behaviour TEXT,
        pass_index INTEGER,
        act_in_mid_field INTEGER,
        rows_in_view INTEGER,
        mode TEXT,
        estop INTEGER
    )""",
    "CREATE INDEX samples_run_t ON samples(run_id, t)",
    """CREATE TABLE events (
        run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        t REAL NOT NULL,
        kind TEXT NOT NULL,
        behaviour TEXT,
        reason TEXT NOT NULL DEFAULT '',
        data TEXT NOT NULL DEFAULT '{}'
    )""",
    "CREATE INDEX events_run_t ON events(run_id, t)",
    """CREATE TABLE mapped_rows (
        run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        t REAL NOT NULL,
        x REAL,
        y REAL,
        lat REAL,
        lon REAL
    )""",
    "CREATE INDEX mapped_rows_run_t ON mapped_rows(run_id, t)",
)


def _v1(conn: sqlite3.Connection) -> None:
    """Version 1: fields, runs, samples, events, mapped rows. Frozen: change the schema in v2+."""
    # One statement at a time: executescript() would COMMIT the migration's transaction.
    for statement in _V1:
        conn.execute(statement)


_V2 = (
    "ALTER TABLE samples ADD COLUMN behaviours INTEGER",
    "ALTER TABLE samples ADD COLUMN wheel_fl_rad REAL",
    "ALTER TABLE samples ADD COLUMN wheel_fr_rad REAL",
    "ALTER TABLE samples ADD COLUMN wheel_rl_rad REAL",
    "ALTER TABLE samples ADD COLUMN wheel_rr_rad REAL",
)


def _v2(conn: sqlite3.Connection) -> None:
    """Version 2: samples get the behaviour bitmask and the four measured wheel angles (NULL in
    the samples of older runs). Frozen."""
    for statement in _V2:
        conn.execute(statement)


_V3 = (
    "ALTER TABLE fields ADD COLUMN lineage INTEGER",
    "ALTER TABLE fields ADD COLUMN version INTEGER NOT NULL DEFAULT 1",
)


def _v3(conn: sqlite3.Connection) -> None:
    """Version 3: fields get versions. An edited field is stored as a new field, the next
    ``version`` of its ``lineage`` (the id of its first version; NULL: the field's own id), so
    that runs keep pointing at the version they drove. Frozen."""
    for statement in _V3:
        conn.execute(statement)


MIGRATIONS: tuple[Migration, ...] = (_v1, _v2, _v3)
"""The schema's history: ``MIGRATIONS[i]`` takes a database from version ``i`` to ``i + 1``.
Append new steps; never edit a released one."""


def connect(path: Path | str, busy_timeout_s: float = 5.0) -> sqlite3.Connection:
    """Open a connection with the store's settings.

    WAL journal (readers never block the writer), ``synchronous=NORMAL``, foreign keys on,
    ``busy_timeout`` for waiting on another writer. The connection is in autocommit mode:
    transactions are explicit (:func:`transaction`). It may be handed to another thread, but
    must be used by one thread at a time.

    Args:
        path: the database file (created if missing).
        busy_timeout_s: how long a write waits for another writer's lock (s).

    Returns:
        The connection.
    """
    conn = sqlite3.connect(
        str(path), timeout=busy_timeout_s, isolation_level=None, check_same_thread=False
    )
    try:
        conn.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
        mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":
            raise StoreError(f"{path}: could not switch to WAL journal mode (got {mode!r})")
        conn.execute("PRAGMA synchronous = NORMAL")
        conn.execute("PRAGMA foreign_keys = ON")
    except BaseException:
        conn.close()
        raise
    return conn


@contextmanager
def transaction(conn: sqlite3.Connection, mode: str = "IMMEDIATE") -> Iterator[sqlite3.Connection]:
    """Run the body inside ``BEGIN <mode> … COMMIT``, rolling back on any exception.

    Args:
        conn: an autocommit connection from :func:`connect`.
        mode: ``IMMEDIATE`` for writes (take the write lock up front, so a busy database fails
            at ``BEGIN`` where ``busy_timeout`` applies), ``DEFERRED`` for consistent reads.

    Yields:
        The connection.
    """
    conn.execute(f"BEGIN {mode}")
    try:
        yield conn
        conn.execute("COMMIT")
    except BaseException:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        raise


def schema_version(conn: sqlite3.Connection) -> int:
    """The number of migrations applied to the database."""
    return int(conn.execute("PRAGMA user_version").fetchone()[0])


def migrate(conn: sqlite3.Connection, migrations: Sequence[Migration] = MIGRATIONS) -> list[int]:
    """Bring the schema up to ``len(migrations)``, one transaction per step.

    Each step and its ``user_version`` bump commit together, so a failed step leaves the
    database at the previous version. Two processes migrating at once are serialised by the
    write lock; the version is re-read inside it.

    Args:
        conn: an autocommit connection from :func:`connect`.
        migrations: the schema's history.

    Returns:
        The versions applied now (empty when already current).

    Raises:
        StoreError: the database is newer than this code.
    """
    applied: list[int] = []
    while True:
        with transaction(conn):
            version = schema_version(conn)
            if version > len(migrations):
                raise StoreError(
                    f"database schema version {version} is newer than this code ({len(migrations)})"
                )
            if version == len(migrations):
                return applied
            migrations[version](conn)
            conn.execute(f"PRAGMA user_version = {version + 1}")
        applied.append(version + 1)


# --- values --------------------------------------------------------------------------------


def _cell(value: Any) -> Any:
    """A value as SQLite stores it: non-finite floats as NULL, bools and numpy scalars as
    Python numbers."""
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        f = float(value)
        return f if math.isfinite(f) else None
    if hasattr(value, "item"):  # numpy bool_ and other 0-d scalars
        return _cell(value.item())
    raise StoreError(f"cannot store a {type(value).__name__}: {value!r}")


def _jsonable(value: Any) -> Any:
    """A value JSON can carry: non-finite floats as None, tuples as lists, numpy as Python."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, str | bool | int):
        return value
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _jsonable(value.tolist())
    if isinstance(value, numbers.Real):
        return _jsonable(float(value))
    raise StoreError(f"cannot store a {type(value).__name__} as JSON: {value!r}")


def to_json(value: Any) -> str:
    """Strict JSON text (no NaN) of settings, stats or event data."""
    return json.dumps(_jsonable(value), separators=(",", ":"), allow_nan=False)


def _from_json(text: str | None) -> Any:
    return None if text is None else json.loads(text)


def sample_params(run_id: int, sample: Mapping[str, Any]) -> tuple[Any, ...]:
    """The ``samples`` row of a sample dict; missing keys are NULL.

    Raises:
        StoreError: no finite ``t``, a value that cannot be stored, or a key that is not a
            column (so a misspelt key is found, not silently dropped).
    """
    unknown = sample.keys() - _SAMPLE_NAMES
    if unknown:
        raise StoreError(f"sample keys that are not columns of samples: {sorted(unknown)}")
    row = (run_id, *(_cell(sample.get(name)) for name in SAMPLE_COLUMNS))
    if row[1] is None:
        raise StoreError("a sample needs a finite t")
    return row


def event_params(run_id: int, event: Event | Mapping[str, Any]) -> tuple[Any, ...]:
    """The ``events`` row of an :class:`~rowpilot.events.Event` or an event dict.

    A dict has ``t`` (or ``t_s``), ``kind``, optional ``reason``, ``behaviour`` and ``data``.

    Raises:
        StoreError: no finite ``t``, no ``kind``, or an unknown key.
    """
    if isinstance(event, Event):
        event = event.to_json()
    unknown = event.keys() - _EVENT_NAMES
    if unknown:
        raise StoreError(f"event keys that are not columns of events: {sorted(unknown)}")
    t = _cell(event.get("t", event.get("t_s")))
    if t is None:
        raise StoreError("an event needs a finite t")
    kind = event.get("kind")
    if not kind:
        raise StoreError("an event needs a kind")
    behaviour = event.get("behaviour")
    return (
        run_id,
        float(t),
        str(kind),
        None if behaviour is None else str(behaviour),
        str(event.get("reason") or ""),
        to_json(event.get("data") or {}),
    )


# --- writes (functions of a connection, called inside a transaction) --------------------------

_INSERT_SQL = {
    "samples": (
        f"INSERT INTO samples (run_id, {', '.join(SAMPLE_COLUMNS)}) "
        f"VALUES ({', '.join('?' * (len(SAMPLE_COLUMNS) + 1))})"
    ),
    "events": (
        f"INSERT INTO events (run_id, {', '.join(EVENT_COLUMNS)}) "
        f"VALUES ({', '.join('?' * (len(EVENT_COLUMNS) + 1))})"
    ),
    "mapped_rows": (
        f"INSERT INTO mapped_rows (run_id, {', '.join(MAPPED_ROW_COLUMNS)}) "
        f"VALUES ({', '.join('?' * (len(MAPPED_ROW_COLUMNS) + 1))})"
    ),
}


def insert_rows(conn: sqlite3.Connection, table: str, rows: Sequence[tuple[Any, ...]]) -> None:
    """Insert prepared rows into ``samples``, ``events`` or ``mapped_rows``."""
    conn.executemany(_INSERT_SQL[table], rows)


def _next_version(conn: sqlite3.Connection, field_id: int) -> tuple[int, int] | None:
    """The lineage of a field and the version an edit of it gets next; None: no such field."""
    row = conn.execute("SELECT COALESCE(lineage, id) FROM fields WHERE id = ?", (field_id,))
    found = row.fetchone()
    if found is None:
        return None
    lineage = int(found[0])
    top = conn.execute(
        "SELECT MAX(version) FROM fields WHERE COALESCE(lineage, id) = ?", (lineage,)
    ).fetchone()[0]
    return lineage, 1 + int(top)


def _insert_field(
    conn: sqlite3.Connection,
    name: str,
    geojson: str,
    created_at: float,
    version_of: int | None = None,
) -> int:
    lineage: int | None = None
    version = 1
    if version_of is not None:
        nxt = _next_version(conn, version_of)
        if nxt is None:
            raise NotFoundError(f"no field {version_of}")
        lineage, version = nxt
    cur = conn.execute(
        "INSERT INTO fields (name, geojson, created_at, lineage, version) VALUES (?, ?, ?, ?, ?)",
        (name, geojson, created_at, lineage, version),
    )
    return int(cur.lastrowid or 0)


def _delete_field(conn: sqlite3.Connection, field_id: int) -> bool:
    active = conn.execute(
        f"SELECT id, status FROM runs WHERE field_id = ? AND status IN "
        f"({', '.join('?' * len(ACTIVE_STATUSES))}) ORDER BY id LIMIT 1",
        (field_id, *sorted(ACTIVE_STATUSES)),
    ).fetchone()
    if active is not None:
        raise ConflictError(
            f"field {field_id} is used by run {active[0]}, which is {active[1]}: "
            "end the run before deleting its field"
        )
    return conn.execute("DELETE FROM fields WHERE id = ?", (field_id,)).rowcount > 0


def _insert_run(
    conn: sqlite3.Connection, field_id: int | None, settings: str, started_at: float
) -> int:
    if (
        field_id is not None
        and conn.execute("SELECT 1 FROM fields WHERE id = ?", (field_id,)).fetchone() is None
    ):
        raise NotFoundError(f"no field {field_id}")
    cur = conn.execute(
        "INSERT INTO runs (field_id, started_at, status, settings) VALUES (?, ?, ?, ?)",
        (field_id, started_at, RunStatus.RUNNING.value, settings),
    )
    return int(cur.lastrowid or 0)


def _run_status(status: RunStatus | str) -> RunStatus:
    """``status`` as a :class:`RunStatus`.

    Raises:
        StoreError: not a status.
    """
    try:
        return RunStatus(status)
    except ValueError as exc:
        raise StoreError(
            f"run status {status!r} is not one of {[s.value for s in RunStatus]}"
        ) from exc


def _update_run(
    conn: sqlite3.Connection,
    run_id: int,
    status: str,
    outcome: str | None,
    stats: str | None,
    ended_at: float | None,
) -> None:
    cur = conn.execute(
        "UPDATE runs SET status = ?, outcome = COALESCE(?, outcome), "
        "stats = COALESCE(?, stats), ended_at = COALESCE(?, ended_at) WHERE id = ?",
        (status, outcome, stats, ended_at, run_id),
    )
    if cur.rowcount == 0:
        raise NotFoundError(f"no run {run_id}")


def _abort_active_runs(conn: sqlite3.Connection, outcome: str) -> list[int]:
    ids = [
        int(r[0])
        for r in conn.execute(
            f"SELECT id FROM runs WHERE status IN ({', '.join('?' * len(ACTIVE_STATUSES))}) "
            "ORDER BY id",
            sorted(ACTIVE_STATUSES),
        )
    ]
    for run_id in ids:
        # It ended, as far as anyone knows, at its last sample: started_at (wall clock) plus
        # the samples' span, since sample t may be on another clock (simulated time).
        conn.execute(
            "UPDATE runs SET status = ?, outcome = COALESCE(outcome, ?), ended_at = started_at "
            "+ COALESCE((SELECT MAX(t) - MIN(t) FROM samples WHERE run_id = runs.id), 0.0) "
            "WHERE id = ?",
            (RunStatus.ABORTED.value, outcome, run_id),
        )
    return ids


# --- readers -------------------------------------------------------------------------------


_BOOL_INDICES = tuple(i for i, c in enumerate(SAMPLE_COLUMNS) if c in BOOL_SAMPLE_COLUMNS)


def _sample_dicts(rows: list[Any]) -> list[dict[str, Any]]:
    """Sample rows (in :data:`SAMPLE_COLUMNS` order) as dicts, flags as bool."""
    out = []
    for row in rows:
        values = list(row)
        for i in _BOOL_INDICES:
            if values[i] is not None:
                values[i] = bool(values[i])
        out.append(dict(zip(SAMPLE_COLUMNS, values, strict=True)))
    return out


def _run_dict(row: sqlite3.Row) -> dict[str, Any]:
    out = dict(row)
    out["settings"] = _from_json(out["settings"])
    out["stats"] = _from_json(out["stats"])
    return out


class RunStore:
    """Reads fields, runs and their telemetry; writes the rare rows (fields, runs, status).

    Safe to share between threads. Connections come from a pool: each call takes one (opening
    it if none is idle), uses it in the calling thread only, and gives it back, so a connection
    is never used by two threads at once. Reads run inside a short deferred transaction, one
    snapshot per call, and never wait for the writer (WAL).

    Deleting a field keeps the runs that drove it (their ``field_id`` becomes NULL: the run
    history is the record of work done, and samples carry lat/lon), but a field whose run is
    still running or paused cannot be deleted (:class:`ConflictError`).

    A write to a file that cannot be written (disk full, read-only, I/O error) raises
    :class:`CannotWriteError` (a :class:`StoreError`) with one line naming the file and the
    cause, never a bare ``sqlite3.OperationalError``.

    Args:
        path: the database file; created and migrated when opened.
        migrations: the schema's history (tests pass their own).
        busy_timeout_s: how long a write waits for the writer's lock (s).
        clock: wall clock for ``created_at`` of fields (s since the epoch).
    """

    def __init__(
        self,
        path: Path | str,
        *,
        migrations: Sequence[Migration] = MIGRATIONS,
        busy_timeout_s: float = 5.0,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.path = Path(path)
        self._busy_timeout_s = busy_timeout_s
        self._clock = clock
        self._idle: queue.SimpleQueue[sqlite3.Connection] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._open: set[sqlite3.Connection] = set()
        self._closed = False
        with _raising_cannot_write(self.path), self._connection() as conn:
            self.migrated: list[int] = migrate(conn, migrations)  # versions applied on opening

    # connections

    @contextmanager
    def _connection(self) -> Iterator[sqlite3.Connection]:
        if self._closed:
            raise StoreError(f"{self.path}: store is closed")
        try:
            conn = self._idle.get_nowait()
        except queue.Empty:
            conn = connect(self.path, self._busy_timeout_s)
            conn.row_factory = sqlite3.Row
            with self._lock:
                self._open.add(conn)
        try:
            yield conn
        finally:
            if conn.in_transaction:  # a failure mid-statement; never pool a dirty connection
                conn.execute("ROLLBACK")
            if self._closed:
                self._discard(conn)
            else:
                self._idle.put(conn)

    def _discard(self, conn: sqlite3.Connection) -> None:
        with self._lock:
            self._open.discard(conn)
        conn.close()

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        with self._connection() as conn, transaction(conn, "DEFERRED"):
            yield conn

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        with (
            _raising_cannot_write(self.path),
            self._connection() as conn,
            transaction(conn, "IMMEDIATE"),
        ):
            yield conn

    def close(self) -> None:
        """Close the idle connections; connections in use close when their call returns."""
        self._closed = True
        while True:
            try:
                conn = self._idle.get_nowait()
            except queue.Empty:
                return
            self._discard(conn)

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def schema_version(self) -> int:
        """The schema version of the database."""
        with self._read() as conn:
            return schema_version(conn)

    # fields

    def add_field(
        self,
        name: str,
        geojson: str | Mapping[str, Any],
        *,
        checked: bool = False,
        version_of: int | None = None,
    ) -> int:
        """Store a field definition.

        Args:
            name: what the operator calls it.
            geojson: the definition as GeoJSON text (or a dict, encoded here).
            checked: the text is known to be JSON (``to_geojson`` made it): not parsed again,
                which for a large field would hold the interpreter lock for a tenth of a second.
            version_of: the field this one is a new version of (an edit): it joins that field's
                lineage with the next version number.

        Returns:
            The field's id.

        Raises:
            StoreError: ``geojson`` is not JSON.
            NotFoundError: no field ``version_of``.
        """
        if isinstance(geojson, str):
            try:
                if not checked:
                    json.loads(geojson)
            except ValueError as exc:
                raise StoreError(f"field {name!r}: geojson is not JSON: {exc}") from exc
            text = geojson
        else:
            text = to_json(geojson)
        with self._write() as conn:
            return _insert_field(conn, name, text, self._clock(), version_of)

    def list_fields(self) -> list[dict[str, Any]]:
        """Every field's ``id``, ``name``, ``created_at``, ``version`` and ``lineage`` (the id
        of its first version), oldest first."""
        with self._read() as conn:
            rows = conn.execute(
                "SELECT id, name, created_at, version, COALESCE(lineage, id) AS lineage "
                "FROM fields ORDER BY id"
            ).fetchall()
        return [dict(r) for r in rows]

    def next_version(self, field_id: int) -> tuple[int, int] | None:
        """A field's lineage and the version number its next edit gets; None: no such field."""
        with self._read() as conn:
            return _next_version(conn, field_id)

    def get_field(self, field_id: int) -> dict[str, Any] | None:
        """A field's ``id``, ``name``, ``created_at``, ``version``, ``lineage`` and
        ``geojson`` (text), or None."""
        with self._read() as conn:
            row = conn.execute(
                "SELECT id, name, created_at, version, COALESCE(lineage, id) AS lineage, "
                "geojson FROM fields WHERE id = ?",
                (field_id,),
            ).fetchone()
        return None if row is None else dict(row)

    def delete_field(self, field_id: int) -> bool:
        """Delete a field; its ended runs are kept with ``field_id`` NULL.

        Returns:
            Whether the field existed.

        Raises:
            ConflictError: a running or paused run uses the field.
        """
        with self._write() as conn:
            return _delete_field(conn, field_id)

    # runs

    def create_run(
        self, field_id: int | None, settings: Mapping[str, Any], started_at: float
    ) -> int:
        """Start a run (status ``running``), written synchronously.

        Args:
            field_id: the field driven (None for a run without a stored field).
            settings: the run's settings, stored as JSON.
            started_at: when it started (s since the epoch).

        Returns:
            The run's id.

        Raises:
            NotFoundError: no such field.
        """
        text = to_json(settings)
        with self._write() as conn:
            return _insert_run(conn, field_id, text, started_at)

    def set_status(
        self,
        run_id: int,
        status: RunStatus | str,
        outcome: str | None = None,
        stats: Mapping[str, Any] | None = None,
        ended_at: float | None = None,
    ) -> None:
        """Change a run's status; ``outcome``, ``stats`` and ``ended_at`` given replace the
        stored ones, those left None are kept.

        Flush the :class:`RunWriter` first if ``stats`` are computed from stored samples, or
        use :meth:`RunWriter.update_run`, which also survives a store that cannot write.

        Raises:
            StoreError: not a status.
            NotFoundError: no such run.
            CannotWriteError: the file cannot be written (disk full, read-only, I/O error).
        """
        status = _run_status(status)
        text = None if stats is None else to_json(stats)
        with self._write() as conn:
            _update_run(conn, run_id, status.value, outcome, text, ended_at)

    def abort_active_runs(
        self, outcome: str = "the server stopped before the run ended"
    ) -> list[int]:
        """Mark runs left running or paused (by a crash) as aborted, ended at their last sample
        (``started_at`` plus the span of the samples' ``t``).

        Call once at start-up, before any new run starts.

        Returns:
            The ids of the runs aborted.
        """
        with self._write() as conn:
            return _abort_active_runs(conn, outcome)

    def list_runs(self) -> list[dict[str, Any]]:
        """Every run, oldest first, with ``settings`` and ``stats`` decoded and ``field_name``."""
        with self._read() as conn:
            rows = conn.execute(
                "SELECT runs.*, fields.name AS field_name FROM runs "
                "LEFT JOIN fields ON fields.id = runs.field_id ORDER BY runs.id"
            ).fetchall()
        return [_run_dict(r) for r in rows]

    def get_run(self, run_id: int) -> dict[str, Any] | None:
        """A run with ``settings``/``stats`` decoded, ``field_name``, ``sample_count``,
        ``event_count``, and ``t_first``/``t_last`` of its samples (None without samples)."""
        with self._read() as conn:
            row = conn.execute(
                "SELECT runs.*, fields.name AS field_name FROM runs "
                "LEFT JOIN fields ON fields.id = runs.field_id WHERE runs.id = ?",
                (run_id,),
            ).fetchone()
            if row is None:
                return None
            n, t_first, t_last = conn.execute(
                "SELECT COUNT(*), MIN(t), MAX(t) FROM samples WHERE run_id = ?", (run_id,)
            ).fetchone()
            (n_events,) = conn.execute(
                "SELECT COUNT(*) FROM events WHERE run_id = ?", (run_id,)
            ).fetchone()
        out = _run_dict(row)
        out.update(sample_count=n, event_count=n_events, t_first=t_first, t_last=t_last)
        return out

    # telemetry

    def samples(
        self,
        run_id: int,
        t_from: float | None = None,
        t_to: float | None = None,
        max_points: int | None = None,
        *,
        limit: int | None = None,
    ) -> list[dict[str, Any]]:
        """A run's samples in ``t_from <= t <= t_to``, in time order, decimated in SQL.

        When more than ``max_points`` rows fall in the window, the window's time span is cut
        into ``max_points - 1`` equal buckets and the first row of each non-empty bucket is
        kept, plus the window's last row: at most ``max_points`` rows, evenly spread in time,
        the first and last always kept. Only the kept rows leave SQLite.

        Args:
            run_id: the run.
            t_from: start of the window (s), inclusive; None for the run's start.
            t_to: end of the window (s), inclusive; None for the run's end.
            max_points: at most this many rows (>= 2); None for all.
            limit: without ``max_points``: only the first this many rows (a page).

        Returns:
            Dicts keyed by :data:`SAMPLE_COLUMNS`; NULL as None, flags as bool.
        """
        if max_points is not None and max_points < 2:
            raise ValueError(f"max_points must be at least 2 (first and last), not {max_points}")
        where, params = _window("run_id = ?", [run_id], t_from, t_to)
        cols = ", ".join(SAMPLE_COLUMNS)
        with self._read() as conn:
            if max_points is not None:
                n, t0, t1 = conn.execute(
                    f"SELECT COUNT(*), MIN(t), MAX(t) FROM samples WHERE {where}", params
                ).fetchone()
                if n > max_points:
                    return _sample_dicts(_decimated(conn, where, params, cols, t0, t1, max_points))
            page = "" if limit is None else f" LIMIT {int(limit)}"
            rows = conn.execute(
                f"SELECT {cols} FROM samples WHERE {where} ORDER BY t, rowid{page}", params
            ).fetchall()
        return _sample_dicts(rows)

    def sample_near(
        self, run_id: int, t: float, with_position: bool = True
    ) -> dict[str, Any] | None:
        """The sample of a run nearest in time to ``t`` (the earlier one on a tie): two lookups
        on the ``(run_id, t)`` index, cheap at any run length.

        Args:
            run_id: the run.
            t: the time (s).
            with_position: only samples with ``x``, ``y`` and ``heading``.

        Returns:
            The sample as :meth:`samples` gives it, or None if the run has none.
        """
        cond = (
            " AND x IS NOT NULL AND y IS NOT NULL AND heading IS NOT NULL" if with_position else ""
        )
        cols = ", ".join(SAMPLE_COLUMNS)
        with self._read() as conn:
            before = conn.execute(
                f"SELECT {cols} FROM samples WHERE run_id = ? AND t <= ?{cond} "
                "ORDER BY t DESC, rowid DESC LIMIT 1",
                (run_id, t),
            ).fetchone()
            after = conn.execute(
                f"SELECT {cols} FROM samples WHERE run_id = ? AND t > ?{cond} "
                "ORDER BY t, rowid LIMIT 1",
                (run_id, t),
            ).fetchone()
        found = [r for r in (before, after) if r is not None]
        if not found:
            return None
        best = min(found, key=lambda r: abs(r["t"] - t))
        return _sample_dicts([best])[0]

    def events(
        self,
        run_id: int,
        t_from: float | None = None,
        t_to: float | None = None,
        kinds: Sequence[str] | None = None,
        *,
        limit: int | None = None,
    ) -> list[dict[str, Any]]:
        """A run's events in ``t_from <= t <= t_to``, in time order.

        Args:
            run_id: the run.
            t_from: start of the window (s), inclusive.
            t_to: end of the window (s), inclusive.
            kinds: only these kinds (None for all).
            limit: only the first this many (a page).

        Returns:
            Dicts with ``t``, ``kind``, ``behaviour`` (or None), ``reason`` and ``data``
            (decoded) — the fields of :class:`~rowpilot.events.Event`.
        """
        where, params = _window("run_id = ?", [run_id], t_from, t_to)
        if kinds is not None:
            kinds = [str(k) for k in kinds]
            if not kinds:
                return []
            where += f" AND kind IN ({', '.join('?' * len(kinds))})"
            params.extend(kinds)
        page = "" if limit is None else f" LIMIT {int(limit)}"
        with self._read() as conn:
            rows = conn.execute(
                f"SELECT {', '.join(EVENT_COLUMNS)} FROM events WHERE {where} "
                f"ORDER BY t, rowid{page}",
                params,
            ).fetchall()
        out = []
        for r in rows:
            d = dict(r)
            d["data"] = _from_json(d["data"])
            out.append(d)
        return out

    def mapped_rows(self, run_id: int) -> list[dict[str, Any]]:
        """A run's mapped crop-row positions (``t``, ``x``, ``y``, ``lat``, ``lon``), in time
        order."""
        with self._read() as conn:
            rows = conn.execute(
                f"SELECT {', '.join(MAPPED_ROW_COLUMNS)} FROM mapped_rows WHERE run_id = ? "
                "ORDER BY t, rowid",
                (run_id,),
            ).fetchall()
        return [dict(r) for r in rows]


def _window(
    where: str, params: list[Any], t_from: float | None, t_to: float | None
) -> tuple[str, list[Any]]:
    if t_from is not None:
        where += " AND t >= ?"
        params.append(t_from)
    if t_to is not None:
        where += " AND t <= ?"
        params.append(t_to)
    return where, params


def _decimated(
    conn: sqlite3.Connection,
    where: str,
    params: list[Any],
    cols: str,
    t0: float,
    t1: float,
    max_points: int,
) -> list[Any]:
    """First row of each of ``max_points - 1`` equal time buckets, plus the last row."""
    n_buckets = max_points - 1
    bucket_s = (t1 - t0) / n_buckets
    if bucket_s <= 0.0:  # every row at one instant: keep the first and the last
        n_buckets, bucket_s = 1, 1.0
    # SQLite's bare columns: with one MIN() in a GROUP BY, rowid comes from the row holding it.
    return conn.execute(
        f"""
        SELECT {cols} FROM samples WHERE rowid IN (
            SELECT rowid FROM (
                SELECT rowid, MIN(t) FROM samples WHERE {where}
                GROUP BY MIN(CAST((t - ?) / ? AS INTEGER), ?)
            )
            UNION
            SELECT rowid FROM (
                SELECT rowid FROM samples WHERE {where} ORDER BY t DESC, rowid DESC LIMIT 1
            )
        )
        ORDER BY t, rowid
        """,
        [*params, t0, bucket_s, n_buckets - 1, *params],
    ).fetchall()


# --- the writer ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WriterStats:
    """What the writer thread has done so far.

    Attributes:
        received: rows taken off the queue.
        committed: rows committed.
        dropped: rows that could not be stored (reported by ``flush``/``close``).
        batches: transactions committed.
        busy_retries: batches put back because another writer held the lock too long.
        max_batch_rows: the largest batch committed.
        max_commit_s: the longest ``BEGIN IMMEDIATE … COMMIT`` (s).
        backlog: rows and markers still queued.
    """

    received: int
    committed: int
    dropped: int
    batches: int
    busy_retries: int
    max_batch_rows: int
    max_commit_s: float
    backlog: int


@dataclass(frozen=True, slots=True)
class WriterHealth:
    """Whether the writer can store what it is given; a value, replaced whole when it changes.

    Attributes:
        ok: the store accepts the writer's commits.
        reason: why not, one line naming the file and the cause, e.g. ``runs.sqlite: cannot
            write: database or disk is full (1234 rows kept, retrying)``; None when ok.
        pending_rows: rows and status updates kept in memory until the store accepts them
            (0 when ok).
        since: when the store stopped accepting commits (s since the epoch, the writer's
            clock); None when ok.
    """

    ok: bool
    reason: str | None
    pending_rows: int
    since: float | None


_HEALTHY = WriterHealth(ok=True, reason=None, pending_rows=0, since=None)


class _Marker:
    """A flush (``stop`` False) or close (``stop`` True) request on the queue."""

    __slots__ = ("done", "error", "stop")

    def __init__(self, stop: bool) -> None:
        self.stop = stop
        self.done = threading.Event()
        self.error: BaseException | None = None


_Item = tuple[str, int, Any]
"""``(table, run_id, payload)`` as enqueued; the thread turns it into a row. Table ``runs`` is a
status update, payload ``(status, outcome, stats JSON, ended_at)``."""

_Pending = tuple[int, str, tuple[Any, ...]]
"""``(sequence number, table, params)`` of a row waiting to be committed; ``runs`` params are
``(run_id, status, outcome, stats, ended_at)`` for :func:`_update_run`."""


def _what(table: str) -> str:
    """What a row of ``table`` is called in messages."""
    return "status update" if table == "runs" else table[:-1]


def _is_busy(exc: sqlite3.Error) -> bool:
    code = getattr(exc, "sqlite_errorcode", None)
    if code is not None:
        return (code & 0xFF) in (_SQLITE_BUSY, _SQLITE_LOCKED)
    return "locked" in str(exc) or "busy" in str(exc)


class RunWriter:
    """The one writer of samples, events and mapped rows: a daemon thread fed by a queue.

    ``add_sample``, ``add_event`` and ``add_mapped_row`` only copy their argument onto a
    ``queue.SimpleQueue`` (a few µs; they never touch SQLite, never wait for a lock) and may be
    called from the control loop or an asyncio task. The thread turns items into rows and
    commits them in one ``BEGIN IMMEDIATE … COMMIT`` when ``batch_rows`` are pending, or
    ``flush_interval_s`` after the oldest uncommitted row arrived — whichever comes first.

    :meth:`update_run` puts a run's status change on the same queue, so it is applied in queue
    order with the rows and survives what they survive.

    Failures never vanish: they are logged when they happen and raised, once, as
    :class:`StoreError` by the next :meth:`flush` or :meth:`close`. A row that cannot be stored
    (no ``t``, an unknown key, a run that does not exist) is dropped alone; the rest of its
    batch is stored. If another writer holds the lock beyond ``busy_timeout_s``, the batch is
    kept and retried a ``flush_interval_s`` later.

    When the file cannot be written at all (:func:`is_cannot_write`: disk full, I/O error,
    read-only) nothing is dropped: the rows are kept in memory, in order, :attr:`health` says
    why, and a commit is retried every ``retry_interval_s`` (oldest rows first, ``batch_rows``
    at a time) until one succeeds; then :attr:`health` is ok again. Beyond ``max_backlog_rows``
    kept rows the oldest rows other than status updates are dropped, counted in
    ``stats.dropped``, named in the health reason and reported by the next :meth:`flush`.

    Args:
        path: the database file (created and migrated if needed).
        flush_interval_s: longest time a row waits to be committed (s).
        batch_rows: commit as soon as this many rows are pending.
        busy_timeout_s: how long a commit waits for another writer's lock (s).
        migrations: the schema's history.
        retry_interval_s: time between commit attempts while the file cannot be written (s).
        max_backlog_rows: most rows kept in memory for the store (500 000 is about 14 h of
            samples at 10 Hz).
        clock: wall clock for :attr:`WriterHealth.since` (s since the epoch).
    """

    def __init__(
        self,
        path: Path | str,
        *,
        flush_interval_s: float = 0.5,
        batch_rows: int = 500,
        busy_timeout_s: float = 5.0,
        migrations: Sequence[Migration] = MIGRATIONS,
        retry_interval_s: float = 1.0,
        max_backlog_rows: int = 500_000,
        clock: Callable[[], float] = time.time,
    ) -> None:
        if flush_interval_s <= 0.0 or batch_rows < 1:
            raise ValueError("flush_interval_s must be > 0 and batch_rows >= 1")
        if retry_interval_s <= 0.0 or max_backlog_rows < 1:
            raise ValueError("retry_interval_s must be > 0 and max_backlog_rows >= 1")
        self.path = Path(path)
        self.flush_interval_s = flush_interval_s
        self.batch_rows = batch_rows
        self.retry_interval_s = retry_interval_s
        self.max_backlog_rows = max_backlog_rows
        self._clock = clock
        self._health = _HEALTHY
        # Thread-only state of a "cannot write" episode: its cause, start and rows dropped.
        self._cause: str | None = None
        self._since: float | None = None
        self._episode_dropped = 0
        self._overflow_unreported = 0  # rows dropped over max_backlog_rows, for the next flush
        self._last_failure = ""
        self._busy_timeout_s = busy_timeout_s
        self._migrations = migrations
        self._queue: queue.SimpleQueue[_Item | _Marker] = queue.SimpleQueue()
        self._errors: list[str] = []
        self._first_error: BaseException | None = None
        self._errors_lock = threading.Lock()
        self._closed = False
        self._failed = False
        self._received = self._committed = self._dropped = 0
        self._batches = self._busy_retries = self._max_batch_rows = 0
        self._max_commit_s = 0.0
        self.thread_ident: int | None = None
        """The writer thread's ident, once it runs (for checking who writes)."""
        ready = _Marker(stop=False)
        self._thread = threading.Thread(
            target=self._run, args=(ready,), name=f"RunWriter({self.path.name})", daemon=True
        )
        self._thread.start()
        ready.done.wait()
        if ready.error is not None:
            self._thread.join()
            if is_cannot_write(ready.error):
                raise _cannot_write(self.path, ready.error) from ready.error
            raise StoreError(f"{self.path}: cannot open for writing: {ready.error}") from (
                ready.error
            )

    # the producer side: never blocks

    def add_sample(self, run_id: int, sample: Mapping[str, Any]) -> None:
        """Enqueue a sample (keys from :data:`SAMPLE_COLUMNS`; ``t`` required)."""
        if self._closed or self._failed:
            self._refuse()
            return
        self._queue.put(("samples", run_id, dict(sample)))

    def add_event(self, run_id: int, event: Event | Mapping[str, Any]) -> None:
        """Enqueue an event: an :class:`~rowpilot.events.Event` or a dict with ``t``, ``kind``
        and optional ``reason``, ``behaviour``, ``data``."""
        if self._closed or self._failed:
            self._refuse()
            return
        self._queue.put(("events", run_id, event if isinstance(event, Event) else dict(event)))

    def add_mapped_row(
        self,
        run_id: int,
        t: float,
        x_m: float | None,
        y_m: float | None,
        lat_deg: float | None = None,
        lon_deg: float | None = None,
    ) -> None:
        """Enqueue a mapped crop-row position: field-frame metres and, if known, WGS 84."""
        if self._closed or self._failed:
            self._refuse()
            return
        self._queue.put(("mapped_rows", run_id, (t, x_m, y_m, lat_deg, lon_deg)))

    def update_run(
        self,
        run_id: int,
        status: RunStatus | str,
        outcome: str | None = None,
        stats: Mapping[str, Any] | None = None,
        ended_at: float | None = None,
    ) -> None:
        """Enqueue a change of a run's status, as :meth:`RunStore.set_status` makes it.

        Applied by the writer thread in queue order with the rows: status changes are stored in
        the order they were enqueued, committed with or after the rows enqueued before them,
        and kept and retried like rows while the file cannot be written, so the run's status is
        right once space returns. A run that does not exist is reported like a dropped row.

        Raises:
            StoreError: not a status, ``stats`` not JSON, or the writer is closed.
        """
        value = _run_status(status).value
        text = None if stats is None else to_json(stats)
        if self._closed or self._failed:
            self._refuse()
            return
        self._queue.put(("runs", run_id, (value, outcome, text, ended_at)))

    def _refuse(self) -> None:
        if self._closed:
            raise StoreError("run writer is closed")
        self._dropped += 1  # the thread died (reported by flush/close): don't pile rows up

    # synchronisation

    def flush(self, timeout_s: float = 10.0) -> None:
        """Wait until everything enqueued before this call is committed.

        While the file cannot be written, waits for the retries to succeed, up to ``timeout_s``;
        the rows stay kept and the retries go on after it gives up.

        Raises:
            CannotWriteError: the file could not be written for all of ``timeout_s``; nothing
                was lost (the message is :attr:`WriterHealth.reason`).
            StoreError: rows were dropped or a commit failed since the last flush, the database
                stayed busy, or the thread died.
            TimeoutError: not committed within ``timeout_s`` although the file can be written.
        """
        if self._closed:
            self._raise_errors()
            return
        marker = _Marker(stop=False)
        self._queue.put(marker)
        self._wait(marker, timeout_s)
        if marker.error is not None:
            self._record(f"flush: {marker.error}", marker.error)
        self._raise_errors()

    def close(self, timeout_s: float = 10.0) -> None:
        """Commit everything enqueued, stop the thread and close its connection.

        While the file cannot be written, one last commit is tried; the rows it cannot store are
        dropped and reported.

        Raises:
            StoreError: as :meth:`flush`; the writer is closed anyway.
            TimeoutError: the thread did not finish within ``timeout_s``.
        """
        if not self._closed:
            self._closed = True
            marker = _Marker(stop=True)
            self._queue.put(marker)
            self._wait(marker, timeout_s)
            self._thread.join(timeout_s)
        self._raise_errors()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def health(self) -> WriterHealth:
        """Whether the store accepts the writer's commits: one attribute read, any thread."""
        return self._health

    @property
    def stats(self) -> WriterStats:
        """A snapshot of the thread's counters."""
        return WriterStats(
            received=self._received,
            committed=self._committed,
            dropped=self._dropped,
            batches=self._batches,
            busy_retries=self._busy_retries,
            max_batch_rows=self._max_batch_rows,
            max_commit_s=self._max_commit_s,
            backlog=self._queue.qsize(),
        )

    def _wait(self, marker: _Marker, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not marker.done.wait(min(0.05, max(0.0, deadline - time.monotonic()))):
            if not self._thread.is_alive():
                self._record("the writer thread has stopped", None)
                return
            if time.monotonic() >= deadline:
                health = self._health
                if not health.ok:
                    raise CannotWriteError(f"{health.reason}; not committed within {timeout_s} s")
                raise TimeoutError(f"run writer did not commit within {timeout_s} s")

    def _record(self, message: str, exc: BaseException | None) -> None:
        _log.error("run writer %s: %s", self.path, message)
        with self._errors_lock:
            self._errors.append(message)
            if self._first_error is None:
                self._first_error = exc

    def _raise_errors(self) -> None:
        with self._errors_lock:
            errors, first = self._errors, self._first_error
            self._errors, self._first_error = [], None
            overflow, self._overflow_unreported = self._overflow_unreported, 0
        if overflow:
            errors.insert(
                0,
                f"{overflow} oldest rows dropped: more than {self.max_backlog_rows} rows waited "
                "for the store",
            )
        if errors:
            shown = "; ".join(errors[:5]) + (
                f"; … {len(errors) - 5} more" if len(errors) > 5 else ""
            )
            raise StoreError(
                f"run writer {self.path}: {len(errors)} problem(s): {shown}"
            ) from first

    # the thread

    def _run(self, ready: _Marker) -> None:
        self.thread_ident = threading.get_ident()
        try:
            conn = connect(self.path, self._busy_timeout_s)
            migrate(conn, self._migrations)
        except BaseException as exc:
            ready.error = exc
            ready.done.set()
            return
        ready.done.set()
        pending: deque[_Pending] = deque()
        waiting: deque[tuple[int, _Marker]] = deque()  # flushes held back by kept rows
        seq = 0
        deadline = math.inf
        try:
            while True:
                timeout = None if not pending else max(0.0, deadline - time.monotonic())
                try:
                    item = self._queue.get(timeout=timeout)
                except queue.Empty:
                    if not self._commit(conn, pending, waiting):
                        deadline = self._retry_deadline()
                    continue
                if isinstance(item, _Marker):
                    committed = self._commit(conn, pending, waiting)
                    if not committed:
                        deadline = self._retry_deadline()
                    if item.stop:
                        self._close_backlog(pending, waiting)
                        item.done.set()
                        return
                    if committed:
                        item.done.set()
                    elif self._cause is not None:
                        waiting.append((seq, item))  # released once the rows before it commit
                    else:
                        item.error = StoreError(
                            f"{self._last_failure}; {len(pending)} rows kept for retry"
                        )
                        item.done.set()
                    continue
                self._received += 1
                row = self._row(item)
                if row is None:
                    continue
                pending.append((seq, *row))
                seq += 1
                if len(pending) == 1:
                    deadline = time.monotonic() + self.flush_interval_s
                if len(pending) > self.max_backlog_rows:
                    self._drop_oldest(pending, waiting)
                if self._cause is not None:
                    self._publish(len(pending))  # no commit per row: the retry timer decides
                elif len(pending) >= self.batch_rows and not self._commit(conn, pending, waiting):
                    deadline = self._retry_deadline()
        except BaseException as exc:  # a bug here must not pass unseen
            self._failed = True
            self._dropped += len(pending)
            self._health = WriterHealth(
                False,
                f"{self.path.name}: the writer thread failed ({exc!r}); restart the server",
                0,
                time.time(),
            )
            _log.exception("run writer %s: thread failed", self.path)
            self._record(f"writer thread failed, {len(pending)} rows lost: {exc!r}", exc)
            for _, marker in waiting:
                marker.done.set()
        finally:
            conn.close()

    def _retry_deadline(self) -> float:
        interval = self.retry_interval_s if self._cause is not None else self.flush_interval_s
        return time.monotonic() + interval

    def _row(self, item: _Item) -> tuple[str, tuple[Any, ...]] | None:
        table, run_id, payload = item
        try:
            if table == "samples":
                return table, sample_params(run_id, payload)
            if table == "events":
                return table, event_params(run_id, payload)
            if table == "runs":
                return table, (run_id, *payload)
            params = (run_id, *(_cell(v) for v in payload))
            if params[1] is None:
                raise StoreError("a mapped row needs a finite t")
            return table, params
        except (StoreError, TypeError, ValueError) as exc:
            self._dropped += 1
            self._record(f"{_what(table)} of run {run_id} dropped: {exc}", exc)
            return None

    def _commit(
        self,
        conn: sqlite3.Connection,
        pending: deque[_Pending],
        waiting: deque[tuple[int, _Marker]],
    ) -> bool:
        """Commit ``pending``, oldest first, ``batch_rows`` at a time, and release the flushes
        waiting for them.

        Returns:
            True when ``pending`` is empty (stored, or dropped and reported); False when rows
            are kept for a retry: the database stayed busy, or the file cannot be written.
        """
        while pending:
            chunk = list(itertools.islice(pending, self.batch_rows))
            failure = self._commit_chunk(conn, chunk)
            if failure is not None:
                if is_cannot_write(failure):
                    self._degrade(failure, len(pending))
                    self._last_failure = f"{self.path.name}: cannot write: {failure}"
                else:
                    self._last_failure = f"database busy for over {self._busy_timeout_s} s"
                return False
            for _ in chunk:
                pending.popleft()
            _release(pending, waiting)
            if self._cause is not None and pending:
                self._publish(len(pending))
        _release(pending, waiting)
        if self._cause is not None:
            self._recover()
        self._episode_dropped = 0
        return True

    def _commit_chunk(
        self, conn: sqlite3.Connection, chunk: list[_Pending]
    ) -> sqlite3.Error | None:
        """Commit ``chunk`` in one transaction, or row by row after a row-specific failure.

        Returns:
            None when every row is stored or dropped and reported; the error when the chunk is
            kept for a retry (busy, or the file cannot be written).
        """
        start = time.monotonic()
        by_table: dict[str, list[tuple[Any, ...]]] = {}
        for _, table, params in chunk:
            by_table.setdefault(table, []).append(params)
        updates = by_table.pop("runs", [])
        try:
            with transaction(conn):
                for table, rows in by_table.items():
                    insert_rows(conn, table, rows)
                for params in updates:  # in queue order; one transaction, so all or none
                    _update_run(conn, *params)
        except sqlite3.Error as exc:
            if _is_busy(exc):
                self._busy_retries += 1
                _log.warning("run writer %s: database busy, %d rows kept", self.path, len(chunk))
                return exc
            if is_cannot_write(exc):
                return exc
            kept = self._commit_one_by_one(conn, chunk)
            if kept is not None:
                return kept
        except NotFoundError:  # a status update of a run that does not exist
            kept = self._commit_one_by_one(conn, chunk)
            if kept is not None:
                return kept
        else:
            self._committed += len(chunk)
            self._batches += 1
            self._max_batch_rows = max(self._max_batch_rows, len(chunk))
        self._max_commit_s = max(self._max_commit_s, time.monotonic() - start)
        return None

    def _commit_one_by_one(
        self, conn: sqlite3.Connection, chunk: list[_Pending]
    ) -> sqlite3.Error | None:
        """After a failed batch: store every row that can be, drop and report the others.

        Returns:
            None when done; the error when the chunk is kept whole for a retry (busy, or the
            file cannot be written), its bad rows reported only once they are dropped.
        """
        stored = 0
        rejected: list[tuple[str, BaseException]] = []
        try:
            with transaction(conn):
                for _, table, params in chunk:
                    try:
                        if table == "runs":
                            _update_run(conn, *params)
                        else:
                            conn.execute(_INSERT_SQL[table], params)
                        stored += 1
                    except (sqlite3.IntegrityError, sqlite3.InterfaceError, NotFoundError) as exc:
                        rejected.append((f"{_what(table)} of run {params[0]} dropped: {exc}", exc))
        except sqlite3.Error as exc:  # the whole transaction is gone
            if _is_busy(exc) or is_cannot_write(exc):
                return exc
            for message, error in rejected:
                self._record(message, error)
            self._dropped += len(chunk)
            self._record(f"{len(chunk) - len(rejected)} more rows lost: {exc}", exc)
            return None
        for message, error in rejected:
            self._record(message, error)
        self._dropped += len(rejected)
        self._committed += stored
        self._batches += 1
        return None

    def _drop_oldest(self, pending: deque[_Pending], waiting: deque[tuple[int, _Marker]]) -> None:
        """Drop the oldest row that is not a status update, to bound the rows kept."""
        # Status updates are few and say how a run ended: keep them, drop telemetry.
        index = next((i for i, (_, table, _) in enumerate(pending) if table != "runs"), None)
        if index is None:
            return
        del pending[index]
        self._dropped += 1
        if self._episode_dropped == 0:
            _log.error(
                "run writer %s: more than %d rows wait for the store; dropping the oldest",
                self.path,
                self.max_backlog_rows,
            )
        self._episode_dropped += 1
        with self._errors_lock:
            self._overflow_unreported += 1
        _release(pending, waiting)

    def _degrade(self, exc: sqlite3.Error, n_pending: int) -> None:
        """Enter (or stay in) the "cannot write" state: rows kept, health not ok."""
        cause = f"{self.path.name}: cannot write: {exc}"
        if self._cause is None:
            self._since = self._clock()
            _log.error(
                "run writer %s: %s; keeping rows in memory (at most %d) and retrying every %s s",
                self.path,
                cause,
                self.max_backlog_rows,
                self.retry_interval_s,
            )
        self._cause = cause
        self._publish(n_pending)

    def _publish(self, n_pending: int) -> None:
        """Replace :attr:`health` with the current "cannot write" state."""
        dropped = (
            f"; {self._episode_dropped} oldest rows dropped, over {self.max_backlog_rows}"
            if self._episode_dropped
            else ""
        )
        self._health = WriterHealth(
            ok=False,
            reason=f"{self._cause} ({n_pending} rows kept, retrying{dropped})",
            pending_rows=n_pending,
            since=self._since,
        )

    def _recover(self) -> None:
        """Leave the "cannot write" state: everything kept is committed."""
        _log.warning(
            "run writer %s: writable again after %.1f s; kept rows stored, %d dropped",
            self.path,
            self._clock() - (self._since or 0.0),
            self._episode_dropped,
        )
        self._cause = self._since = None
        self._episode_dropped = 0
        self._health = _HEALTHY

    def _close_backlog(self, pending: deque[_Pending], waiting: deque[tuple[int, _Marker]]) -> None:
        """At close: report what the last commit could not store, release waiting flushes."""
        if pending:
            self._dropped += len(pending)
            self._record(f"{len(pending)} rows not written at close: {self._last_failure}", None)
            pending.clear()
        _release(pending, waiting)


def _release(pending: deque[_Pending], waiting: deque[tuple[int, _Marker]]) -> None:
    """Let the flushes go whose rows (every row enqueued before them) have left ``pending``."""
    while waiting and (not pending or pending[0][0] >= waiting[0][0]):
        waiting.popleft()[1].done.set()
