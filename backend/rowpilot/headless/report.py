"""Paper-style figures of a run (§4.1, §4.2): per pass, the lateral and heading error of the hoe
to the path while it is in the main field, as the GPS measured them and against ground truth;
per headland turn, the largest errors of the robot middle to the headland path and both errors
of the hoe when it leaves the headland.

Missions with the camera add, under ``vision``, the mapped rows' error against the true crop
rows (§4.3, Fig. 10) and the hoe's error against the true crop row (Figs 11–12), per pass and
overall, with the images taken and the detector's measured time."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from rowpilot.geometry import Pose
from rowpilot.headless.simulation import SimResult, VisionRecord
from rowpilot.runs.stats import Samples, pass_and_turn_stats, stats_of
from rowpilot.vision.rowmap import fuse_row


def _mapped_stats(errors_m: np.ndarray) -> dict[str, Any]:
    """RMS, mean and largest |e| (cm) of mapped positions' signed lateral errors."""
    if errors_m.size == 0:
        return {"points": 0, "rms_cm": math.nan, "mean_cm": math.nan, "max_cm": math.nan}
    e = errors_m * 100.0
    return {
        "points": int(e.size),
        "rms_cm": float(np.sqrt(np.mean(e**2))),
        "mean_cm": float(np.mean(e)),
        "max_cm": float(np.max(np.abs(e))),
    }


def _signed_row_errors(
    v: VisionRecord, xs: np.ndarray, ys: np.ndarray, passes: np.ndarray
) -> np.ndarray:
    """Lateral error of mapped positions to the nearest true row (m), positive when the
    position lies left of the row looking along the pass it was mapped on (so a constant
    offset of the camera geometry shows as a mean of one sign on every pass)."""
    if xs.size == 0:
        return np.zeros(0)
    _, lateral, row_heading = v.crop.nearest_rows(xs, ys)
    headings = np.array(v.pass_headings)[np.clip(passes, 0, len(v.pass_headings) - 1)]
    along = np.cos(headings - row_heading) >= 0.0
    return np.where(along, -lateral, lateral)


def _mapped_rows(result: SimResult, v: VisionRecord) -> dict[str, Any]:
    pts = result.mapped_rows
    xs = np.array([m.point.x for m in pts])
    ys = np.array([m.point.y for m in pts])
    passes = np.array([m.pass_index for m in pts], dtype=np.int64)
    front = np.array([m.point.front for m in pts], dtype=bool)
    err = _signed_row_errors(v, xs, ys, passes)
    # The same images mapped again from the true pose at their capture: the camera, the
    # detector and the geometry of c1/c2 alone, without the GNSS's errors.
    captures = {c.seq: c for c in v.camera.captures or []}
    hoe = (v.geometry.hoe_x_m, v.geometry.hoe_y_m)
    tx, ty = [], []
    for m in pts:
        cap = captures.get(m.point.image)
        if cap is None or not cap.detection.rows_found:
            tx.append(math.nan)
            ty.append(math.nan)
            continue
        hx, hy = cap.pose.transform(*hoe)
        c1, c2 = v.geometry.row_points(
            Pose(hx, hy, cap.pose.heading), cap.detection.offset_m, cap.detection.heading_rad
        )
        x, y = c1 if m.point.front else c2
        tx.append(x)
        ty.append(y)
    txa, tya = np.array(tx), np.array(ty)
    ok = np.isfinite(txa)
    true_err = _signed_row_errors(v, txa[ok], tya[ok], passes[ok])
    per_pass = []
    fused_err = []
    for k in sorted(set(passes.tolist())):
        sel = passes == k
        ts = np.array([m.point.t_s for m in pts])[sel]
        line = fuse_row(xs[sel], ys[sel], ts)
        e = _signed_row_errors(v, line[:, 0], line[:, 1], np.full(len(line), k))
        fused_err.append(e)
        per_pass.append({"pass": k + 1, **_mapped_stats(err[sel]), "fused": _mapped_stats(e)})
    fused = np.concatenate(fused_err) if fused_err else np.zeros(0)
    return {
        # The row map: each pass's positions fused into one line (vision/rowmap.py), its
        # vertices (every 10 cm) against the true rows. The acceptance figure.
        "fused": _mapped_stats(fused),
        "overall": _mapped_stats(err),
        "front_c1": _mapped_stats(err[front]),
        "rear_c2": _mapped_stats(err[~front]),
        "from_true_pose": _mapped_stats(true_err),
        "passes": per_pass,
    }


def _row_following(s: Samples, driver: str, pass_count: int) -> dict[str, Any]:
    """The hoe against the true crop row while ``driver`` is transmitted and the hoe is in the
    main field; and FollowRow's own errors to its line m over the same samples."""

    def block(idx: list[int]) -> dict[str, Any]:
        lat = stats_of([s.true_row_lateral_error[i] for i in idx], 100.0)
        vals = [abs(s.true_row_lateral_error[i]) for i in idx]
        vals = [x for x in vals if not math.isnan(x)]
        return {
            "samples": len(idx),
            "lateral_error_cm": {**lat, "max_abs": max(vals) * 100.0 if vals else math.nan},
            "heading_error_rad": stats_of([s.true_row_heading_error[i] for i in idx]),
            "measured_lateral_error_cm": stats_of([s.row_lateral_error[i] for i in idx], 100.0),
            "measured_heading_error_rad": stats_of([s.row_heading_error[i] for i in idx]),
        }

    n = len(s)
    every = [i for i in range(n) if s.behaviour[i] == driver and s.act_in_mid_field[i]]
    passes = []
    for k in range(pass_count):
        idx = [i for i in every if s.pass_index[i] == k]
        if idx:
            passes.append({"pass": k + 1, **block(idx)})
    return {"behaviour": driver, "overall": block(every), "passes": passes}


def _percentiles(values: list[float]) -> dict[str, float] | None:
    vals = [v for v in values if not math.isnan(v)]
    if not vals:
        return None
    a = np.array(vals)
    return {
        "p50": float(np.percentile(a, 50)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
        "mean": float(a.mean()),
    }


def vision_report(result: SimResult) -> dict[str, Any] | None:
    """The ``vision`` part of the report (None for a mission without the camera)."""
    v = result.vision
    if v is None:
        return None
    cam = v.camera
    captures = cam.captures or []
    p = cam.params
    driver = "FollowRow" if v.mission == "follow-rows" else "FollowPath"
    return {
        "mission": v.mission,
        "detector": v.vision,
        "camera_rate_hz": p.rate_hz,
        "modelled_processing_s": {
            "mean": p.processing_s,
            "min": p.processing_s - p.processing_jitter_s,
            "max": p.processing_s + p.processing_jitter_s,
        },
        "images": len(captures),
        "images_with_rows": sum(1 for c in captures if c.detection.rows_found),
        "images_added": v.images_added,
        "mapped_beyond_field": v.beyond_field,
        "detector_ms": _percentiles(cam.measured_ms),
        "mapped_rows": _mapped_rows(result, v),
        "row_following": _row_following(result.samples, driver, result.pass_count),
    }


def _with_turn_types(turns: list[dict[str, Any]], generated: list[dict[str, object]]) -> None:
    """Each turn's type (``paper``, ``smooth``, ``spin``, ``transit``), the length of the path
    the robot middle was to drive and the time it took, from the last path generated at the end
    of its pass."""
    by_pass: dict[int, dict[str, object]] = {}
    for data in generated:
        k = data.get("pass")
        if isinstance(k, int):
            by_pass[k] = data
    for t in turns:
        g = by_pass.get(int(t["from_pass"]) - 1)
        path = g.get("path") if g is not None else None
        t["type"] = g.get("generator") if g is not None else None
        t["path_length_m"] = (
            sum(math.dist(p, q) for p, q in itertools.pairwise(path))
            if isinstance(path, list) and len(path) > 1
            else None
        )
        t["duration_s"] = t["t_end_s"] - t["t_start_s"]


def build_report(result: SimResult) -> dict[str, Any]:
    """The run's figures under the keys of ``rowpilot simulate --report``."""
    passes, turns = pass_and_turn_stats(result.samples, result.pass_count, result.config.speed_mps)
    _with_turn_types(turns, result.headland_paths)
    c = result.config
    return {
        "settings": {
            **({"mission": c.mission, "vision": c.vision} if c.mission != "gps" else {}),
            "seed": c.seed,
            "speed_mps": c.speed_mps,
            "first_turn": c.first_turn,
            "generator": c.generator,
            "gnss_rate_hz": c.gnss.rate_hz,
            "rtk_sigma_m": c.gnss.sigma_rtk_fixed_m,
            "heading_sigma_deg": c.gnss.heading_sigma_deg,
            "roll_deg": c.roll_deg,
            "slope_deg": c.slope_deg,
            "roll_compensation": c.roll_compensation,
            "gnss_nmea": c.gnss_nmea,
            "can": c.can,
            "steer_on": c.steer_on,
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
        **({"vision": vision} if (vision := vision_report(result)) is not None else {}),
        **({"coverage": result.coverage} if result.coverage else {}),
        "interruptions": result.interruptions,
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
        f"{'exit head rad':>13} {'true exit lat cm':>16} {'type':>7} {'time s':>6}",
    ]
    for t in r["turns"]:
        lines.append(
            f"{t['from_pass']:>4} {_f(t['max_lateral_error_cm'], '10.1f')} "
            f"{_f(t['max_heading_error_rad'], '12.3f')} {_f(t['exit_lateral_error_cm'], '11.2f')} "
            f"{_f(t['exit_heading_error_rad'], '13.4f')} "
            f"{_f(t['true_exit_lateral_error_cm'], '16.2f')} {t.get('type') or '-':>7} "
            f"{_f(t.get('duration_s'), '6.1f')}"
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
    for i in r.get("interruptions", []):
        back = i.get("resumed_t_s")
        join = i.get("join_m")
        lines.append(
            f"interrupted ({i['kind']}) at t={i['t_s']:.1f} s, "
            + (f"resumed at t={back:.1f} s" if back is not None else "not resumed")
            + (
                f", the hoe worked on {100.0 * join:.1f} cm from where it stopped"
                if join is not None
                else ""
            )
        )
    if "coverage" in r:
        lines += ["", *coverage_lines(r["coverage"])]
    if "vision" in r:
        lines += ["", *vision_lines(r["vision"])]
    return lines


def coverage_lines(c: dict[str, Any]) -> list[str]:
    """The worked area in words: the target, the part worked, the gaps."""
    lines = []
    for label, figs in (("GPS-measured", c), ("true", c.get("true"))):
        if figs is None:
            continue
        gaps = figs["gaps"]["features"]
        widest = max((g["properties"]["width_m"] for g in gaps), default=0.0)
        lines.append(
            f"worked area ({label}): {figs['worked_area_m2']:.1f} of {figs['target_area_m2']:.1f}"
            f" m² ({100.0 * figs['fraction']:.1f} %), overlap {figs['overlap_m2']:.2f} m², "
            f"{len(gaps)} gaps over 5 cm (widest {100.0 * widest:.0f} cm)"
        )
    return lines


def _m(st: dict[str, Any]) -> str:
    return (
        f"{st['points']:>6} {_f(st['rms_cm'], '7.2f')} {_f(st['mean_cm'], '7.2f')} "
        f"{_f(st['max_cm'], '7.2f')}"
    )


def vision_lines(v: dict[str, Any]) -> list[str]:
    """The ``vision`` part of the report as text."""
    ms = v["detector_ms"]
    lines = [
        f"Vision ({v['mission']}, {v['detector']} detector): {v['images']} images at "
        f"{v['camera_rate_hz']:g} Hz, {v['images_with_rows']} with rows, "
        f"{v['images_added']} added to C"
        + (f"; detector {ms['p50']:.2f} ms p50, {ms['p95']:.2f} ms p95 (wall clock)" if ms else ""),
        "Mapped rows: lateral distance to the nearest true row (cm) of the positions in C, and of"
        " the row map (each pass's positions fused, vertices every 10 cm)",
        f"{'':>14} {'points':>6} {'rms':>7} {'mean':>7} {'max':>7}   "
        f"{'vertices':>8} {'rms':>7} {'mean':>7} {'max':>7}",
    ]
    mr = v["mapped_rows"]
    for p in mr["passes"]:
        lines.append(f"{'pass ' + str(p['pass']):>14} {_m(p)}   {_m(p['fused']):>32}")
    lines += [
        f"{'all':>14} {_m(mr['overall'])}   {_m(mr['fused']):>32}",
        f"{'front c1':>14} {_m(mr['front_c1'])}",
        f"{'rear c2':>14} {_m(mr['rear_c2'])}",
        f"{'true pose':>14} {_m(mr['from_true_pose'])}",
        "",
        f"Row following: the hoe against the true crop row while {v['row_following']['behaviour']}"
        " drives in the main field",
        f"{'':>6} {'samples':>7}  {'lateral error cm':^31}  {'max|e|':>6}  {'heading std rad':>15}",
        f"{'':>6} {'':>7}  " + " ".join(f"{k:>7}" for k in ("std", "mean", "min", "max")),
    ]
    rf = v["row_following"]
    for p in [*rf["passes"], {"pass": "all", **rf["overall"]}]:
        lat = p["lateral_error_cm"]
        lines.append(
            f"{p['pass']!s:>6} {p['samples']:>7}  {_cols(lat, '7.2f')}  "
            f"{_f(lat['max_abs'], '6.2f')}  {_f(p['heading_error_rad']['std'], '15.4f')}"
        )
    return lines
