"""The run store's writes: functions of a connection, each called inside a transaction
(:func:`~rowpilot.runs.schema.transaction`) by :class:`RunStore` or the writer thread."""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from typing import Any

from rowpilot.runs.codecs import (
    ACTIVE_STATUSES,
    EVENT_COLUMNS,
    MAPPED_ROW_COLUMNS,
    SAMPLE_COLUMNS,
    RunStatus,
)
from rowpilot.runs.schema import ConflictError, NotFoundError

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


#: A run that ended before its mission did, and may be taken up again where its work stopped:
#: interrupted (the server stopped or was killed while it ran) or stopped (by the operator, or by
#: StopOutsideField). A completed run has no work left; an aborted one never began.
RESUMABLE = frozenset({RunStatus.INTERRUPTED, RunStatus.STOPPED})


def _reopen_run(conn: sqlite3.Connection, run_id: int) -> None:
    row = conn.execute("SELECT status FROM runs WHERE id = ?", (run_id,)).fetchone()
    if row is None:
        raise NotFoundError(f"no run {run_id}")
    if row[0] not in RESUMABLE:
        raise ConflictError(
            f"run {run_id} is {row[0]}: only a paused, stopped or interrupted run resumes"
        )
    conn.execute(
        "UPDATE runs SET status = ?, outcome = NULL, ended_at = NULL WHERE id = ?",
        (RunStatus.RUNNING.value, run_id),
    )


def _interrupt_active_runs(conn: sqlite3.Connection, outcome: str) -> list[int]:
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
            (RunStatus.INTERRUPTED.value, outcome, run_id),
        )
    return ids
