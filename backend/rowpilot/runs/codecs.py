"""Rows of the run store and their values: the columns of samples, events and mapped rows,
the run statuses, a value as a cell or as JSON, a dict as a row and a row read back as a
dict."""

from __future__ import annotations

import json
import math
import numbers
import sqlite3
from collections.abc import Mapping
from enum import StrEnum
from typing import Any

from rowpilot.events import Event
from rowpilot.runs.schema import StoreError


class RunStatus(StrEnum):
    """The state of a run."""

    RUNNING = "running"
    PAUSED = "paused"
    COMPLETED = "completed"
    STOPPED = "stopped"
    ABORTED = "aborted"
    INTERRUPTED = "interrupted"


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
    # v4
    "hitch_m",
    "true_x",
    "true_y",
    "true_heading",
    # v5
    "passes_done",
    "pass_entered",
    "turn_leg",
)
"""Columns of a sample, in table order (after ``run_id``); also the keys a sample dict may have.

``behaviours`` is the supervisor's state as a bitmask (:func:`rowpilot.supervisor.encode_state`:
bit 2i released, bit 2i + 1 suppressed, for behaviour i of ``supervisor.BEHAVIOURS``);
``wheel_*_rad`` are the measured wheel angles, front left, front right, rear left, rear right
(NULL for a silent wheel module); ``hitch_m`` the hitch's measured height; ``true_*`` the
simulator's true pose of the robot middle (NULL for a real robot); ``passes_done`` and
``pass_entered`` the mission's cursor with ``pass_index`` (passes completed; the hoe entered the
main field on the current pass), ``turn_leg`` the leg of a turn planned in legs being driven
(NULL otherwise), from which an interrupted run resumes."""

WHEEL_ANGLE_COLUMNS: tuple[str, ...] = (
    "wheel_fl_rad",
    "wheel_fr_rad",
    "wheel_rl_rad",
    "wheel_rr_rad",
)
"""The measured wheel angle columns, in the vehicle's wheel order (``vehicle.params.WHEELS``)."""

BOOL_SAMPLE_COLUMNS = frozenset({"act_in_mid_field", "rows_in_view", "estop", "pass_entered"})
"""Sample columns stored as 0/1 and read back as ``bool``."""

EVENT_COLUMNS: tuple[str, ...] = ("t", "kind", "behaviour", "reason", "data")
"""Columns of an event (after ``run_id``); ``data`` is JSON."""

MAPPED_ROW_COLUMNS: tuple[str, ...] = ("t", "x", "y", "lat", "lon")
"""Columns of a mapped crop-row position (after ``run_id``)."""

_SAMPLE_NAMES = frozenset(SAMPLE_COLUMNS)
_EVENT_NAMES = frozenset({*EVENT_COLUMNS, "t_s"})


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


# --- rows read back ------------------------------------------------------------------------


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
