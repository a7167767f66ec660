"""The one writer of the run store's high-rate rows, :class:`RunWriter`: its producer side
(rows onto a queue, never blocking), flush and close, its stats and health. What its thread
does is in :mod:`rowpilot.runs.writer_thread`."""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rowpilot.events import Event
from rowpilot.runs.codecs import RunStatus, _run_status, to_json
from rowpilot.runs.schema import (
    MIGRATIONS,
    CannotWriteError,
    Migration,
    StoreError,
    _cannot_write,
    is_cannot_write,
)
from rowpilot.runs.writer_thread import (
    _HEALTHY,
    WriterHealth,
    _Item,
    _Marker,
    _WriterThread,
)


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


class RunWriter(_WriterThread):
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
