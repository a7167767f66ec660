"""The live loop's storage side: what a run stores goes to the one writer (samples, events,
mapped rows, status transitions), and a run's end statistics are computed on a thread of their
own. Called under the loop's lock, except ``flush``, which waits and so is called outside it.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import replace
from typing import Any

from rowpilot.events import Event
from rowpilot.geometry import FieldFrame
from rowpilot.live.frame import TelemetryFrame
from rowpilot.live.run import LiveRun
from rowpilot.live.telemetry import stored_sample
from rowpilot.navigator import MappedRowPoint, Navigator
from rowpilot.robot import Actuation, Sensed
from rowpilot.runs.stats import pass_and_turn_stats
from rowpilot.runs.store import StoreError

log = logging.getLogger("rowpilot")


class Recorder:
    """Hands what a run stores to the writer (or, without one, a run's status to the store).

    Args:
        store: the run store, or None.
        writer: the store's one writer (a queue in front of it), or None.
    """

    def __init__(self, store: Any = None, writer: Any = None) -> None:
        self.store = store
        self.writer = writer
        # The thread storing the last run's end statistics, joined before the store closes.
        self.ending: threading.Thread | None = None
        # A run resumed on a new clock (after a restart): what is added to its times, so that
        # its samples and events go on after those it stored before.
        self.t_offset: dict[int, float] = {}

    def _shifted(self, run_id: int, event: Event) -> Event:
        off = self.t_offset.get(run_id, 0.0)
        return event if off == 0.0 else replace(event, t_s=event.t_s + off)

    def record(
        self,
        run: LiveRun,
        sensed: Sensed,
        act: Actuation,
        nav: Navigator,
        frame: TelemetryFrame,
        events: list[Event],
    ) -> None:
        """Queue a tick's sample (from its telemetry frame) and its events with the run."""
        if self.writer is not None:
            sample = stored_sample(sensed, act, nav, run, frame)
            off = self.t_offset.get(run.id, 0.0)
            if off:
                sample["t"] += off
            self.writer.add_sample(run.id, sample)
            for e in events:
                self.writer.add_event(run.id, self._shifted(run.id, e))

    def add_event(self, run_id: int, event: Event) -> None:
        """Queue an event with a run."""
        if self.writer is not None:
            self.writer.add_event(run_id, self._shifted(run_id, event))

    def add_mapped_rows(self, run_id: int, frame: FieldFrame, points: list[MappedRowPoint]) -> None:
        """Queue the row positions mapped in a tick with a run (local and WGS84)."""
        if self.writer is not None:
            off = self.t_offset.get(run_id, 0.0)
            for m in points:
                geo = frame.point_to_wgs84(m.point.x, m.point.y)
                self.writer.add_mapped_row(
                    run_id, m.point.t_s + off, m.point.x, m.point.y, float(geo.lat), float(geo.lon)
                )

    def end_run(self, run: LiveRun, status: str, outcome: str, summary: dict[str, Any]) -> None:
        """Queue a run's end, then compute and store its statistics off the loop."""
        ended_at = time.time()
        self.update_run(run.id, status, outcome=outcome, ended_at=ended_at)
        if self.store is not None:
            # The statistics are computed off the loop: over an hour-long run they take a
            # noticeable time. The status is queued already, in the order of the transitions.
            self.ending = threading.Thread(
                target=self._store_stats,
                args=(run, status, summary),
                name=f"run-{run.id}-end",
                daemon=True,
            )
            self.ending.start()

    def _store_stats(self, run: LiveRun, status: str, summary: dict[str, Any]) -> None:
        try:
            passes, turns = pass_and_turn_stats(
                run.samples, run.mission.pass_count, run.settings["speed_mps"]
            )
            stats = {"passes": passes, "turns": turns, **summary}
            self.update_run(run.id, status, stats=stats)
        except Exception:
            log.exception("could not store the end of run %s", run.id)

    def update_run(
        self,
        run_id: int,
        status: str,
        *,
        outcome: str | None = None,
        stats: dict[str, Any] | None = None,
        ended_at: float | None = None,
    ) -> None:
        """Queue a run's status for the one writer, behind everything queued before it: the
        store sees the transitions in the order the loop made them, and gets them once it can
        write again if it cannot now."""
        if self.writer is not None:
            self.writer.update_run(run_id, status, outcome=outcome, stats=stats, ended_at=ended_at)
        elif self.store is not None:
            self.store.set_status(run_id, status, outcome=outcome, stats=stats, ended_at=ended_at)

    def health(self) -> dict[str, Any]:
        """The run store's health as telemetry shows it."""
        problem = self.problem()
        return {"ok": problem is None, "reason": problem}

    def problem(self) -> str | None:
        """Why the run store cannot write now, or None."""
        health = self.writer.health if self.writer is not None else None
        return None if health is None or health.ok else health.reason or "unknown"

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait (outside the lock) until the writer has stored what is queued; False when the
        store cannot write now (it keeps the rows and retries)."""
        if self.writer is None:
            return True
        if not self.writer.health.ok:
            return False  # it keeps what is queued and retries; no use waiting here
        try:
            self.writer.flush(timeout_s=timeout_s)
        except (StoreError, TimeoutError) as exc:
            log.warning("run store: %s", exc)
            return False
        return True
