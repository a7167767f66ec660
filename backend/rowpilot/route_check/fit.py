"""The route check's answer: each pass and turn of the route and how it fits (:class:`Stretch`),
the whole route (:class:`RouteFit`), in words, as the lines of ``rowpilot field check`` (the
``route:`` line) and as JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

StretchKind = Literal["pass", "turn"]


@dataclass(frozen=True, slots=True)
class Stretch:
    """One pass or one turn of the route and how it fits.

    Attributes:
        kind: ``pass`` or ``turn``.
        index: the pass's index in driving order (0-based); for a turn, the pass it follows.
        turn_type: a turn's type as generated (``paper``, ``smooth``, ``transit``, ...); None
            for a pass.
        headland: the headland a turn is driven in (1-based, as users count); None for a pass.
        clearance_m: the smallest clearance of the contour widened by the allowance: positive
            is room left, negative how far it falls short. ``-inf`` when the turn cannot be
            built.
        contour_clearance_m: the same for the bare contour (negative: how far it sticks out).
        at: where the worst point is (field frame, m).
        along_m: how far the robot middle has come along the stretch when it is there.
        allowance_m: the tracking error allowed for (``route.TRACKING_ALLOWANCE_M``).
        length_m: the robot middle's travel over the stretch.
        time_s: how long the stretch takes at the speed.
        depth_m: for a turn, how far the contour reaches past the main field; None for a pass.
        outline: the area the contour sweeps, one ring simplified to ``OUTLINE_TOLERANCE_M``
            (empty unless asked for).
        problem: why the turn cannot be built, or None.
    """

    kind: StretchKind
    index: int
    turn_type: str | None
    headland: int | None
    clearance_m: float
    contour_clearance_m: float
    at: tuple[float, float]
    along_m: float
    allowance_m: float
    length_m: float
    time_s: float
    depth_m: float | None = None
    outline: tuple[tuple[float, float], ...] = ()
    problem: str | None = None

    @property
    def label(self) -> str:
        """``pass 3``, ``turn 15``: 1-based, as users count (turn k follows pass k)."""
        return f"{self.kind} {self.index + 1}"

    @property
    def fits(self) -> bool:
        """Whether the widened contour stays where the robot may be."""
        return self.problem is None and self.clearance_m >= 0.0

    def shortfall(self) -> str:
        """What is wrong with a stretch that does not fit, in words with its place."""
        if self.problem is not None:
            return f"{self.label} cannot be built: {self.problem}"
        where = f"at ({self.at[0]:.2f}, {self.at[1]:.2f})"
        short = -self.clearance_m
        if self.contour_clearance_m < 0.0:
            return (
                f"{self.label} sticks out {-self.contour_clearance_m:.2f} m {where} "
                f"({short:.2f} m with its {self.allowance_m:.2f} m tracking allowance)"
            )
        return (
            f"{self.label} clears only {self.contour_clearance_m:.2f} m {where} "
            f"({short:.2f} m short of its {self.allowance_m:.2f} m tracking allowance)"
        )

    def to_json(self) -> dict[str, Any]:
        """JSON-ready form (as ``GET /api/fields/{id}/route`` gives each stretch)."""
        return {
            "kind": self.kind,
            "index": self.index,
            "label": self.label,
            "turn_type": self.turn_type,
            "headland": self.headland,
            "clearance_m": _finite(self.clearance_m),
            "contour_clearance_m": _finite(self.contour_clearance_m),
            "at": list(self.at),
            "along_m": self.along_m,
            "allowance_m": self.allowance_m,
            "length_m": self.length_m,
            "time_s": self.time_s,
            "depth_m": self.depth_m,
            "fits": self.fits,
            "problem": self.problem,
            "words": None if self.fits else self.shortfall(),
            "outline": [list(p) for p in self.outline],
        }

    def line(self) -> str:
        """One line for ``rowpilot field check``."""
        name = self.label
        if self.kind == "turn":
            what = self.turn_type or "no turn"
            name += f" ({what}, headland {self.headland})"
        if self.problem is not None:
            return f"  {name}: cannot be built: {self.problem}"
        out = (
            f"  {name}: clearance {self.clearance_m:.2f} m at {self.along_m:.1f} m along, "
            f"{self.length_m:.1f} m long, {self.time_s:.0f} s"
        )
        if self.depth_m is not None:
            out += f", {self.depth_m:.1f} m deep"
        return out if self.fits else out + ", does not fit"


@dataclass(frozen=True, slots=True)
class RouteFit:
    """The route check's answer: every stretch in driving order.

    Attributes:
        stretches: pass 1, turn 1, pass 2, ... in driving order.
        margin_m: the boundary margin the allowed region was grown by.
        generator: the headland turn generator checked.
        speed_mps: the speed the turns were generated for and the times are at.
        unchecked: the passes (first, last; 0-based) beyond the plan that were not swept one by
            one, and the turns to them: they follow a pass beyond the plan that lies wholly
            outside where the robot may be, further out still; None when all were swept.
    """

    stretches: tuple[Stretch, ...]
    margin_m: float
    generator: str
    speed_mps: float
    unchecked: tuple[int, int] | None = None

    @property
    def fits(self) -> bool:
        """Whether every stretch fits."""
        return self.unchecked is None and all(s.fits for s in self.stretches)

    @property
    def misfits(self) -> tuple[Stretch, ...]:
        """The stretches that do not fit, in driving order."""
        return tuple(s for s in self.stretches if not s.fits)

    @property
    def smallest_index(self) -> int:
        """The index in ``stretches`` of the one with the least clearance (the first of
        equals)."""
        return min(range(len(self.stretches)), key=lambda i: self.stretches[i].clearance_m)

    @property
    def smallest(self) -> Stretch:
        """The stretch with the least clearance."""
        return self.stretches[self.smallest_index]

    def shortfall(self) -> str:
        """Every misfit's words, in driving order, ``; ``-separated (empty when it fits)."""
        words = [s.shortfall() for s in self.misfits]
        if self.unchecked is not None:
            first, last = self.unchecked
            which = f"pass {first + 1}" if first == last else f"passes {first + 1}–{last + 1}"
            words.append(f"{which} beyond the plan, further out still, not swept one by one")
        return "; ".join(words)

    def route_line(self) -> str:
        """``route: fits, smallest clearance 0.21 m at turn 15``, or ``route: does not fit:``
        and every misfit."""
        if self.fits:
            s = self.smallest
            return f"route: fits, smallest clearance {s.clearance_m:.2f} m at {s.label}"
        return f"route: does not fit: {self.shortfall()}"

    def lines(self) -> list[str]:
        """A line per stretch, then the ``route:`` line."""
        return [*(s.line() for s in self.stretches), self.route_line()]

    def to_json(self) -> dict[str, Any]:
        """JSON-ready form (``rowpilot field check --json``'s ``route``)."""
        return {
            "fits": self.fits,
            "line": self.route_line(),
            "margin_m": self.margin_m,
            "generator": self.generator,
            "speed_mps": self.speed_mps,
            "smallest": self.smallest_index,
            "misfits": [i for i, s in enumerate(self.stretches) if not s.fits],
            "unchecked_passes": list(self.unchecked) if self.unchecked is not None else None,
            "stretches": [s.to_json() for s in self.stretches],
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None
