"""Reading a time window of a run's samples, decimated inside SQLite: the SQL behind
:meth:`~rowpilot.runs.store.RunStore.samples` and ``events``."""

from __future__ import annotations

import sqlite3
from typing import Any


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
