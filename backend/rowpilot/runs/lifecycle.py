"""A run's lifecycle as one state machine: the statuses, the transitions, and why one is refused.

``running`` ⇄ ``paused`` until the run ends ``completed``, ``stopped``, ``interrupted`` or
``aborted``; an interrupted run (the server stopped or was killed while it ran) is taken up
again by ``Commands.resume_stored`` (a new life of the same run, from its stored cursor:
``runs/resume.py``). A pause
carries its reason (the operator, an emergency stop, a store that cannot write); a reset of the
emergency stop never resumes a run — only the operator does (IEC 60204-1, ISO 13850: a reset
allows a restart, it does not start anything). The control loop applies these transitions one at
a time under its lock and hands each to the one store writer in that order.
"""

from __future__ import annotations

from enum import StrEnum

from rowpilot.runs.codecs import ACTIVE_STATUSES, RunStatus


class RunAction(StrEnum):
    """What may happen to a run in progress."""

    PAUSE = "pause"
    RESUME = "resume"
    FINISH = "finish"


class PauseCause(StrEnum):
    """Why a run is paused."""

    OPERATOR = "operator"
    EMERGENCY = "emergency"
    STORE = "store"


TERMINAL = frozenset(RunStatus) - ACTIVE_STATUSES

#: (status, action) → the status after it.
TRANSITIONS: dict[tuple[str, RunAction], str] = {
    ("running", RunAction.PAUSE): "paused",
    ("paused", RunAction.RESUME): "running",
}


class TransitionError(ValueError):
    """A transition the run's status does not allow, with the reason."""


def next_status(run_id: int, status: str, action: RunAction, end: str | None = None) -> str:
    """The status after ``action`` (``end``: the terminal status a FINISH goes to).

    Raises:
        TransitionError: the run's status does not allow it.
    """
    if action is RunAction.FINISH:
        if status not in ACTIVE_STATUSES or end not in TERMINAL:
            raise TransitionError(f"run {run_id} is {status}: it cannot end {end}")
        return end
    after = TRANSITIONS.get((status, action))
    if after is None:
        if action is RunAction.PAUSE:
            raise TransitionError(f"run {run_id} is {status}, not running: nothing to pause")
        raise TransitionError(f"run {run_id} is {status}, not paused: nothing to resume")
    return after
