"""A run's figures from its samples, headless or live (§4.1, §4.2): the columns recorded at every
control tick (:class:`Samples`, filled by ``step.record``) and, from them, per pass the hoe's
errors to the path in the main field, per headland turn the largest errors and the errors where
the hoe leaves the headland. Stored with a live run's end and in ``rowpilot simulate --report``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Samples:
    """Columns recorded at every control tick."""

    t: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    heading: list[float] = field(default_factory=list)
    est_x: list[float] = field(default_factory=list)
    est_y: list[float] = field(default_factory=list)
    est_heading: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    behaviour: list[str] = field(default_factory=list)
    pass_index: list[int] = field(default_factory=list)
    act_in_mid_field: list[bool] = field(default_factory=list)
    rows_in_view: list[bool] = field(default_factory=list)
    lateral_error: list[float] = field(default_factory=list)
    heading_error: list[float] = field(default_factory=list)
    true_lateral_error: list[float] = field(default_factory=list)
    true_heading_error: list[float] = field(default_factory=list)
    gnss_quality: list[str] = field(default_factory=list)
    turning: list[bool] = field(default_factory=list)
    # FollowRow's errors to its line m (nan without one), whether it has one, and the hoe's
    # errors to the true crop row (nan without a simulated crop).
    row_lateral_error: list[float] = field(default_factory=list)
    row_heading_error: list[float] = field(default_factory=list)
    row_fitted: list[bool] = field(default_factory=list)
    true_row_lateral_error: list[float] = field(default_factory=list)
    true_row_heading_error: list[float] = field(default_factory=list)
    # The hitch's measured height (nan if unknown): the hoe works while it is down.
    hitch_height: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t)


#: Exit errors are averaged over this much hoe travel either side of the headland boundary.
EXIT_WINDOW_M = 0.3


def stats_of(values: list[float], scale: float = 1.0) -> dict[str, float]:
    """Standard deviation, mean, min and max of the values that are not NaN, scaled."""
    vals = [v * scale for v in values if not math.isnan(v)]
    if not vals:
        nan = math.nan
        return {"std": nan, "mean": nan, "min": nan, "max": nan}
    mean = sum(vals) / len(vals)
    var = sum((v - mean) ** 2 for v in vals) / len(vals)
    return {"std": math.sqrt(var), "mean": mean, "min": min(vals), "max": max(vals)}


def mean_of(values: list[float]) -> float:
    """The mean of the values that are not NaN (NaN if none)."""
    vals = [v for v in values if not math.isnan(v)]
    return sum(vals) / len(vals) if vals else math.nan


def pass_and_turn_stats(
    s: Samples, pass_count: int, speed_mps: float
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Per-pass and per-turn figures from a run's samples (headless or live)."""
    n = len(s)
    passes = []
    for k in range(pass_count):
        idx = [
            i
            for i in range(n)
            if s.pass_index[i] == k and s.behaviour[i] == "FollowPath" and s.act_in_mid_field[i]
        ]
        if not idx:
            continue
        passes.append(
            {
                "pass": k + 1,
                "samples": len(idx),
                "t_start_s": s.t[idx[0]],
                "t_end_s": s.t[idx[-1]],
                "lateral_error_cm": stats_of([s.lateral_error[i] for i in idx], 100.0),
                "heading_error_rad": stats_of([s.heading_error[i] for i in idx]),
                "true_lateral_error_cm": stats_of([s.true_lateral_error[i] for i in idx], 100.0),
                "true_heading_error_rad": stats_of([s.true_heading_error[i] for i in idx]),
            }
        )
    turns = []
    i = 0
    while i < n:
        if s.behaviour[i] != "FollowHeadlandPath" or not s.turning[i]:
            i += 1
            continue
        j = i
        while j < n and s.behaviour[j] == "FollowHeadlandPath" and s.turning[j]:
            j += 1
        seg = range(i, j)
        turn: dict[str, Any] = {
            "from_pass": s.pass_index[i] + 1,
            "t_start_s": s.t[i],
            "t_end_s": s.t[j - 1],
            "start_lateral_error_cm": s.lateral_error[i] * 100.0,
            "start_heading_error_rad": s.heading_error[i],
            "max_lateral_error_cm": max(abs(s.lateral_error[q]) for q in seg) * 100.0,
            "max_heading_error_rad": max(abs(s.heading_error[q]) for q in seg),
            "true_max_lateral_error_cm": max(
                (
                    abs(s.true_lateral_error[q])
                    for q in seg
                    if not math.isnan(s.true_lateral_error[q])
                ),
                default=math.nan,
            )
            * 100.0,
        }
        # The hoe leaves the headland: the first sample in the main field after the turn. The
        # exit errors are averaged over the EXIT_WINDOW_M of travel either side of that
        # instant, so one epoch's GNSS scatter does not decide them; the single epoch is kept.
        exit_i = next((q for q in range(j, n) if s.act_in_mid_field[q]), None)
        if exit_i is not None and s.behaviour[exit_i] == "FollowPath":
            dt = s.t[1] - s.t[0] if n > 1 else 1.0
            half = max(1, round(EXIT_WINDOW_M / max(speed_mps, 0.05) / dt))
            window = [
                q
                for q in range(max(j, exit_i - half), min(n, exit_i + half + 1))
                if s.behaviour[q] == "FollowPath"
            ]
            turn["exit_t_s"] = s.t[exit_i]
            turn["exit_lateral_error_cm"] = mean_of([s.lateral_error[q] for q in window]) * 100.0
            turn["exit_heading_error_rad"] = mean_of([s.heading_error[q] for q in window])
            turn["exit_sample_lateral_error_cm"] = s.lateral_error[exit_i] * 100.0
            turn["exit_sample_heading_error_rad"] = s.heading_error[exit_i]
            turn["true_exit_lateral_error_cm"] = (
                mean_of([s.true_lateral_error[q] for q in window]) * 100.0
            )
        else:
            for key in (
                "exit_t_s",
                "exit_lateral_error_cm",
                "exit_heading_error_rad",
                "exit_sample_lateral_error_cm",
                "exit_sample_heading_error_rad",
                "true_exit_lateral_error_cm",
            ):
                turn[key] = None
        turns.append(turn)
        i = j
    return passes, turns
