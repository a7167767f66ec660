"""Runs: the SQLite store of fields, runs and their telemetry, and its exports.

:class:`RunWriter` is the one writer of high-rate rows (a thread fed by a queue);
:class:`RunStore` reads from any thread and writes the rare rows. ``export`` turns a stored run
into GeoJSON, CSV or MCAP (import it explicitly: it needs the ``mcap`` package).
"""

from rowpilot.runs.codecs import (
    BOOL_SAMPLE_COLUMNS,
    EVENT_COLUMNS,
    MAPPED_ROW_COLUMNS,
    SAMPLE_COLUMNS,
    RunStatus,
)
from rowpilot.runs.schema import (
    MIGRATIONS,
    ConflictError,
    Migration,
    NotFoundError,
    StoreError,
    connect,
    migrate,
    schema_version,
    transaction,
)
from rowpilot.runs.store import RunStore
from rowpilot.runs.writer import RunWriter, WriterStats

__all__ = [
    "BOOL_SAMPLE_COLUMNS",
    "EVENT_COLUMNS",
    "MAPPED_ROW_COLUMNS",
    "MIGRATIONS",
    "SAMPLE_COLUMNS",
    "ConflictError",
    "Migration",
    "NotFoundError",
    "RunStatus",
    "RunStore",
    "RunWriter",
    "StoreError",
    "WriterStats",
    "connect",
    "migrate",
    "schema_version",
    "transaction",
]
