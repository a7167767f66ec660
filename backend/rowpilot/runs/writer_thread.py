"""What runs on the run writer's thread: queued items turned into rows and committed in
batches inside ``BEGIN IMMEDIATE``, row by row after a bad row, kept and retried while the
file cannot be written; and the writer's health that this decides."""

from __future__ import annotations

import itertools
import logging
import math
import queue
import sqlite3
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rowpilot.runs import schema, writes
from rowpilot.runs.codecs import _cell, event_params, sample_params
from rowpilot.runs.schema import (
    Migration,
    NotFoundError,
    StoreError,
    _is_busy,
    connect,
    is_cannot_write,
    migrate,
)
from rowpilot.runs.writes import _INSERT_SQL, _update_run

_log = logging.getLogger("rowpilot.runs.store")  # the run store's one logger, for all its modules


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


class _WriterThread:
    """The side of :class:`~rowpilot.runs.writer.RunWriter` that runs on its thread.

    A base class of ``RunWriter`` only: ``RunWriter.__init__`` sets the attributes declared
    here and starts :meth:`_run` on a daemon thread.
    """

    path: Path
    flush_interval_s: float
    batch_rows: int
    retry_interval_s: float
    max_backlog_rows: int
    thread_ident: int | None
    _clock: Callable[[], float]
    _health: WriterHealth
    _cause: str | None
    _since: float | None
    _episode_dropped: int
    _overflow_unreported: int
    _last_failure: str
    _busy_timeout_s: float
    _migrations: Sequence[Migration]
    _queue: queue.SimpleQueue[_Item | _Marker]
    _errors: list[str]
    _first_error: BaseException | None
    _errors_lock: threading.Lock
    _failed: bool
    _received: int
    _committed: int
    _dropped: int
    _batches: int
    _busy_retries: int
    _max_batch_rows: int
    _max_commit_s: float

    def _record(self, message: str, exc: BaseException | None) -> None:
        _log.error("run writer %s: %s", self.path, message)
        with self._errors_lock:
            self._errors.append(message)
            if self._first_error is None:
                self._first_error = exc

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
            with schema.transaction(conn):
                for table, rows in by_table.items():
                    writes.insert_rows(conn, table, rows)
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
            with schema.transaction(conn):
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
