"""Interruptions of a headless run (``rowpilot simulate --interrupt T:KIND``), and the operator
who resumes after each as a user of the console would.

At simulated time T, one of:

* ``estop``: the console's emergency stop; after :data:`DOWN_S` the operator resets it and
  resumes (the robot holds until the hoe is down).
* ``link``: the operator link lost (StopOnEmergency's ``link`` source); back after
  :data:`DOWN_S`, reset, resumed.
* ``rtk-float``: the fix drops to RTK float for :data:`DOWN_S`; the GNSS policy holds the robot
  (or slows it) and goes back to work once RTK has been fixed long enough; nobody acts.
* ``rtk-loss``: no fix for :data:`DOWN_S`; StopOnEmergency stops the robot after 1 s; the
  operator resets and resumes once the fix is back.
* ``crash``: the process dies: the samples the writer had not committed (the last
  :data:`UNFLUSHED_S`) are lost, the navigation system with all it knew; a new one takes the run
  up where the mission stood, the simulator putting the robot back at the last stored sample's
  measured pose (as the served resume does; see ``Simulation._restart`` for where it differs).

The report gives each interruption, when work went on, and the join: how far the hoe's first
worked point after it lies from its last before (by the simulator's truth).
"""

from __future__ import annotations

from dataclasses import dataclass

KINDS = ("estop", "rtk-float", "rtk-loss", "link", "crash")
#: How long an interruption lasts before the operator (or the fix) ends it.
DOWN_S = 8.0
#: What a kill loses: the samples the writer had not committed (its flush interval).
UNFLUSHED_S = 0.5


@dataclass(frozen=True, slots=True)
class Interrupt:
    """One interruption at simulated time ``t_s``."""

    t_s: float
    kind: str


def parse_interrupt(text: str) -> Interrupt:
    """``T:KIND`` (``--interrupt``), e.g. ``60:estop``.

    Raises:
        ValueError: not of that form, a time that is not a positive number, an unknown kind.
    """
    t, sep, kind = text.partition(":")
    if not sep:
        raise ValueError(f"--interrupt {text!r}: give T:KIND, e.g. 60:estop")
    try:
        t_s = float(t)
    except ValueError:
        raise ValueError(f"--interrupt {text!r}: {t!r} is not a time in seconds") from None
    if not t_s > 0.0 or t_s != t_s or t_s == float("inf"):
        raise ValueError(f"--interrupt {text!r}: the time must be a positive number of seconds")
    if kind not in KINDS:
        raise ValueError(f"--interrupt {text!r}: KIND is one of {', '.join(KINDS)}, not {kind!r}")
    return Interrupt(t_s, kind)


__all__ = ["DOWN_S", "KINDS", "UNFLUSHED_S", "Interrupt", "parse_interrupt"]
