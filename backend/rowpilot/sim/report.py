"""Paper-style figures of a run (§4.1, §4.2): per pass, the lateral and heading error of the hoe
to the path while it is in the main field, as the GPS measured them and against ground truth;
per headland turn, the largest errors of the robot middle to the headland path and both errors
of the hoe when it leaves the headland."""

from __future__ import annotations

import math
from typing import Any

from rowpilot.sim.simulation import Samples, SimResult

#: Exit errors are averaged over this much hoe travel either side of the headland boundary.
EXIT_WINDOW_M = 0.3


def _stats(values: list[float], scale: float = 1.0) -> dict[str, float]:
    vals = [v * scale for v in values if not math.isnan(v)]
    if not vals:
        nan = math.nan
        return {"std": nan, "mean": nan, "min": nan, "max": nan}
    mean = sum(vals) / len(vals)
    var = sum((v - mean) ** 2 for v in vals) / len(vals)
    return {"std": math.sqrt(var), "mean": mean, "min": min(vals), "max": max(vals)}


def _mean(values: list[float]) -> float:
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
                "lateral_error_cm": _stats([s.lateral_error[i] for i in idx], 100.0),
                "heading_error_rad": _stats([s.heading_error[i] for i in idx]),
                "true_lateral_error_cm": _stats([s.true_lateral_error[i] for i in idx], 100.0),
                "true_heading_error_rad": _stats([s.true_heading_error[i] for i in idx]),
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
            turn["exit_lateral_error_cm"] = _mean([s.lateral_error[q] for q in window]) * 100.0
            turn["exit_heading_error_rad"] = _mean([s.heading_error[q] for q in window])
            turn["exit_sample_lateral_error_cm"] = s.lateral_error[exit_i] * 100.0
            turn["exit_sample_heading_error_rad"] = s.heading_error[exit_i]
            turn["true_exit_lateral_error_cm"] = (
                _mean([s.true_lateral_error[q] for q in window]) * 100.0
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


def build_report(result: SimResult) -> dict[str, Any]:
    """The run's figures under the keys of ``rowpilot simulate --report``."""
    passes, turns = pass_and_turn_stats(result.samples, result.pass_count, result.config.speed_mps)
    c = result.config
    return {
        "settings": {
            "seed": c.seed,
            "speed_mps": c.speed_mps,
            "first_turn": c.first_turn,
            "generator": c.generator,
            "gnss_rate_hz": c.gnss.rate_hz,
            "rtk_sigma_m": c.gnss.sigma_rtk_fixed_m,
            "heading_sigma_deg": c.gnss.heading_sigma_deg,
            "roll_deg": c.roll_deg,
        },
        "passes": passes,
        "turns": turns,
        "stopped_outside_field": result.stopped_outside_field,
        "stop_outside_field_events": [
            e.to_json() for e in result.events if e.kind.value == "stop_outside_field"
        ],
        "emergency": result.emergency,
        "passes_completed": result.passes_completed,
        "pass_count": result.pass_count,
        "mission_complete": result.mission_complete,
        "sim_time_s": result.sim_time_s,
        "wall_time_s": result.wall_time_s,
        "real_time_factor": result.sim_time_s / result.wall_time_s if result.wall_time_s else None,
    }


def _f(v: float | None, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _cols(st: dict[str, float], fmt: str) -> str:
    return " ".join(_f(st[k], fmt) for k in ("std", "mean", "min", "max"))


def report_lines(r: dict[str, Any]) -> list[str]:
    """The report as a table in the paper's form."""
    lines = [
        "Straight passes: the hoe to its path in the main field (GPS-measured, and truth)",
        f"{'pass':>4}  {'lateral error cm':^31}  {'heading error rad':^35}  "
        f"{'true lateral cm':^31}",
        f"{'':>4}  "
        + "  ".join(
            " ".join(f"{k:>{w}}" for k in ("std", "mean", "min", "max")) for w in (7, 8, 7)
        ),
    ]
    for p in r["passes"]:
        lines.append(
            f"{p['pass']:>4}  {_cols(p['lateral_error_cm'], '7.2f')}  "
            f"{_cols(p['heading_error_rad'], '8.4f')}  {_cols(p['true_lateral_error_cm'], '7.2f')}"
        )
    lines += [
        "",
        "Headland turns: the robot middle to the headland path; the hoe to the next pass when it",
        "leaves the headland (GPS-measured, and truth)",
        f"{'turn':>4} {'max lat cm':>10} {'max head rad':>12} {'exit lat cm':>11} "
        f"{'exit head rad':>13} {'true exit lat cm':>16}",
    ]
    for t in r["turns"]:
        lines.append(
            f"{t['from_pass']:>4} {_f(t['max_lateral_error_cm'], '10.1f')} "
            f"{_f(t['max_heading_error_rad'], '12.3f')} {_f(t['exit_lateral_error_cm'], '11.2f')} "
            f"{_f(t['exit_heading_error_rad'], '13.4f')} "
            f"{_f(t['true_exit_lateral_error_cm'], '16.2f')}"
        )
    stops = r["stop_outside_field_events"]
    lines += [
        "",
        f"StopOutsideField events: {len(stops)}"
        + "".join(f"\n  t={e['t']:.1f} s: {e['reason']}" for e in stops),
        f"emergency stops: {', '.join(f'{k}: {v}' for k, v in r['emergency'].items()) or 'none'}",
        f"passes completed: {r['passes_completed']} of {r['pass_count']}",
        f"simulated time: {r['sim_time_s']:.1f} s, wall time: {r['wall_time_s']:.2f} s "
        f"({_f(r['real_time_factor'], '.0f')}x real time)",
    ]
    return lines
