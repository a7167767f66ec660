"""Time, injected: logic asks a clock, never the wall. Tests and the simulator step it."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """A source of the current time in seconds."""

    def now(self) -> float:
        """Current time, seconds."""
        ...


class SimClock:
    """Simulated time, advanced in whole steps (kept as a step count to avoid drift)."""

    __slots__ = ("_steps", "dt_s")

    def __init__(self, dt_s: float) -> None:
        self.dt_s = dt_s
        self._steps = 0

    def now(self) -> float:
        """Current simulated time."""
        return self._steps * self.dt_s

    @property
    def steps(self) -> int:
        """Steps taken so far."""
        return self._steps

    def advance(self, steps: int = 1) -> float:
        """Advance by whole steps; returns the new time."""
        self._steps += steps
        return self._steps * self.dt_s


class WallClock:
    """Real time (monotonic), for hardware and the live server."""

    def now(self) -> float:
        """Seconds from an arbitrary origin."""
        return time.monotonic()
