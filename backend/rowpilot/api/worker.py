"""The server's worker processes: what takes long in pure Python runs there, not here.

Parsing and checking a field file of up to 5 MB takes seconds; reading an hour-long run's
36 000 samples into JSON, or exporting it, a good fraction of one. Done on a thread of the
server they would hold its interpreter lock — in long C calls that no switch interval breaks —
and the e-stop, the telemetry and the control loop would wait. In a worker process they cannot:
the server only hands over the arguments and passes the answer's bytes on. Twenty such calls at
once queue for the workers without holding a thread or a lock.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

T = TypeVar("T")


class WorkerError(RuntimeError):
    """A worker process died under a call (the server answers 503 and starts another)."""


#: How much lower than the server the workers run (``nice``): on a machine of two cores an
#: import's seconds of parsing must not take the core the control loop needs.
WORKER_NICENESS = 10


def _worker_init() -> None:
    """In each worker: below the server's priority; Ctrl-C is for the server, which stops the
    workers itself."""
    os.nice(WORKER_NICENESS)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class WorkerProcess:
    """Worker processes for CPU-heavy pure functions (spawned, not forked: the server has
    threads), started in the background at start-up so the first call does not wait for them.

    Args:
        workers: processes; two, so that reads go on while a large import is checked.
    """

    def __init__(self, workers: int = 2) -> None:
        self.workers = workers
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None

    def _get(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=_worker_init,
                )
            return self._pool

    def warm(self, fn: Callable[[], Any]) -> None:
        """Start the process and import what ``fn`` needs, in the background."""
        self._get().submit(fn)

    def submit(self, fn: Callable[..., T], *args: Any) -> Future[T]:
        """Run ``fn(*args)`` in the worker process."""
        return self._get().submit(fn, *args)

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in a worker process, awaited without blocking the event loop.

        Raises:
            WorkerError: the worker process died (it is replaced for the next call).
        """
        pool = self._get()
        try:
            return await asyncio.wrap_future(pool.submit(fn, *args))
        except BrokenProcessPool as exc:
            with self._lock:
                if self._pool is pool:
                    self._pool = None  # the next call starts new workers
            raise WorkerError(f"a worker process of the server stopped: {exc}") from None

    def close(self) -> None:
        """Stop the worker process."""
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is None:
            return
        # Its processes, before shutdown forgets them: they must not outlive the server.
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.join(timeout=2.0)
            if proc.is_alive():
                proc.terminate()
