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

This module holds :class:`RunStore` and re-exports every public name of the store
(``__all__``), so one import serves. The rest lives beside it by job:
:mod:`~rowpilot.runs.schema` (the file, migrations, transactions, errors),
:mod:`~rowpilot.runs.codecs` (columns, values, rows), :mod:`~rowpilot.runs.writes` (writes as
functions of a connection), :mod:`~rowpilot.runs.decimation` (windows of samples),
:mod:`~rowpilot.runs.writer` and :mod:`~rowpilot.runs.writer_thread` (the one writer).
"""

from __future__ import annotations

import json
import queue
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rowpilot.runs.codecs import (
    ACTIVE_STATUSES,
    BOOL_SAMPLE_COLUMNS,
    EVENT_COLUMNS,
    MAPPED_ROW_COLUMNS,
    SAMPLE_COLUMNS,
    WHEEL_ANGLE_COLUMNS,
    RunStatus,
    _from_json,
    _run_dict,
    _run_status,
    _sample_dicts,
    event_params,
    sample_params,
    to_json,
)
from rowpilot.runs.decimation import _decimated, _window
from rowpilot.runs.schema import (
    MIGRATIONS,
    CannotWriteError,
    ConflictError,
    Migration,
    NotFoundError,
    StoreError,
    _raising_cannot_write,
    connect,
    is_cannot_write,
    migrate,
    schema_version,
    transaction,
)
from rowpilot.runs.writer import RunWriter, WriterStats
from rowpilot.runs.writer_thread import WriterHealth
from rowpilot.runs.writes import (
    _delete_field,
    _insert_field,
    _insert_run,
    _interrupt_active_runs,
    _next_version,
    _reopen_run,
    _update_run,
    insert_rows,
)

__all__ = [
    "ACTIVE_STATUSES",
    "BOOL_SAMPLE_COLUMNS",
    "EVENT_COLUMNS",
    "MAPPED_ROW_COLUMNS",
    "MIGRATIONS",
    "SAMPLE_COLUMNS",
    "WHEEL_ANGLE_COLUMNS",
    "CannotWriteError",
    "ConflictError",
    "Migration",
    "NotFoundError",
    "RunStatus",
    "RunStore",
    "RunWriter",
    "StoreError",
    "WriterHealth",
    "WriterStats",
    "connect",
    "event_params",
    "insert_rows",
    "is_cannot_write",
    "migrate",
    "sample_params",
    "schema_version",
    "to_json",
    "transaction",
]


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

    def reopen_run(self, run_id: int) -> None:
        """An interrupted run running again (its end forgotten), as it resumes.

        Raises:
            NotFoundError: no such run.
            ConflictError: the run is not interrupted.
        """
        with self._write() as conn:
            _reopen_run(conn, run_id)

    def interrupt_active_runs(
        self, outcome: str = "interrupted: the server stopped before the run ended"
    ) -> list[int]:
        """Mark runs left running or paused (by a crash, a kill, a power cut) as interrupted,
        ended at their last sample (``started_at`` plus the span of the samples' ``t``): their
        last sample holds the mission's cursor they resume from.

        Call once at start-up, before any new run starts.

        Returns:
            The ids of the runs interrupted.
        """
        with self._write() as conn:
            return _interrupt_active_runs(conn, outcome)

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
