"""The run store's SQLite file: its schema and migrations, connections and transactions,
and the store's errors (what "cannot write" and "busy" mean among them)."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

Migration = Callable[[sqlite3.Connection], None]
"""A schema step: DDL and data changes on a connection already inside a transaction."""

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


def _is_busy(exc: sqlite3.Error) -> bool:
    code = getattr(exc, "sqlite_errorcode", None)
    if code is not None:
        return (code & 0xFF) in (_SQLITE_BUSY, _SQLITE_LOCKED)
    return "locked" in str(exc) or "busy" in str(exc)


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


_V4 = (
    "ALTER TABLE samples ADD COLUMN hitch_m REAL",
    "ALTER TABLE samples ADD COLUMN true_x REAL",
    "ALTER TABLE samples ADD COLUMN true_y REAL",
    "ALTER TABLE samples ADD COLUMN true_heading REAL",
)


def _v4(conn: sqlite3.Connection) -> None:
    """Version 4: samples get the hitch's measured height (the hoe works while it is down) and
    the simulator's true pose (NULL for a real robot, and in the samples of older runs), from
    which a run's worked area is made. Frozen."""
    for statement in _V4:
        conn.execute(statement)


_V5 = (
    "ALTER TABLE samples ADD COLUMN passes_done INTEGER",
    "ALTER TABLE samples ADD COLUMN pass_entered INTEGER",
    "ALTER TABLE samples ADD COLUMN turn_leg INTEGER",
)


def _v5(conn: sqlite3.Connection) -> None:
    """Version 5: samples get the rest of the mission's cursor — the passes completed, whether
    the hoe has entered the main field on the current pass (``pass_index``), the leg of a turn
    planned in legs — so that
    an interrupted run resumes where it was, from its last stored sample (NULL in the samples of
    older runs). Frozen."""
    for statement in _V5:
        conn.execute(statement)


MIGRATIONS: tuple[Migration, ...] = (_v1, _v2, _v3, _v4, _v5)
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
