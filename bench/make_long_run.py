"""A one-hour completed run on the example field, for bench/bench_replay.mjs.

Writes into a run store (created if missing) the example field and ONE run of one hour at 10 Hz
(36 000 samples) through the store's own API — ``RunStore.create_run``, ``RunWriter.add_sample``
/ ``add_event`` / ``flush``, ``RunStore.set_status`` — so the rows are what ``rowpilot serve``
would have written. The robot drives the field's planned passes back and forth (0..5, 4..0,
1..5, ...), turning on the paper's headland paths (``generate_turn``, as FollowHeadlandPath
generates them, with a ``headland_path`` event each); positions carry a smooth lateral error
and GNSS noise, lat/lon come from the field frame, flags, the transmitted behaviour and the
Table 1 bitmask follow the hoe and camera positions, wheel angles the path's curvature. The
run ends ``completed`` with the statistics ``live/`` stores (``pass_and_turn_stats``).

Run: .venv/bin/python bench/make_long_run.py DB.sqlite   (prints one JSON line: ids, counts)
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from rowpilot.events import Event, EventKind
from rowpilot.field import build_field
from rowpilot.field.geojson import to_geojson
from rowpilot.field.io import read_definition
from rowpilot.planning.headland import TurnLimits
from rowpilot.planning.mission import PassLine, headland_edges
from rowpilot.planning.passes import plan_passes
from rowpilot.planning.turn_choice import (
    HeadlandParams,
    generate_turn,
    ideal_turn_start,
)
from rowpilot.runs.stats import Samples, pass_and_turn_stats
from rowpilot.runs.store import WHEEL_ANGLE_COLUMNS, RunStatus, RunStore, RunWriter
from rowpilot.supervisor import decide, encode_state
from rowpilot.vehicle.kinematics import DriveCommand, wheel_setpoints
from rowpilot.vehicle.params import VehicleParams

EXAMPLE = Path(__file__).resolve().parents[1] / "fields" / "wageningen-2008"
RATE_HZ = 10.0
DURATION_S = 3600.0
NOMINAL_SPEED = 0.3


def _ar1(rng: np.random.Generator, n: int, tau_s: float, sigma: float) -> np.ndarray:
    """A smooth random process: first-order autoregressive, time constant tau, std sigma."""
    a = math.exp(-1.0 / (RATE_HZ * tau_s))
    w = rng.normal(0.0, sigma * math.sqrt(1.0 - a * a), n)
    out = np.empty(n)
    acc = rng.normal(0.0, sigma)
    for i in range(n):
        acc = a * acc + w[i]
        out[i] = acc
    return out


def _legs(n_passes: int, count: int) -> list[int]:
    """Plan pass indices driven back and forth: 0..n-1, n-2..0, 1..n-1, ..."""
    order, k, step = [], 0, 1
    for _ in range(count):
        order.append(k)
        if not 0 <= k + step < n_passes:
            step = -step
        k += step
    return order


def _line(points: list[tuple[float, float]], a: tuple[float, float], b: tuple[float, float]):
    n = max(2, int(math.dist(a, b) / 0.05))
    for i in range(1, n + 1):
        f = i / n
        points.append((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])))


def build(db: Path, seed: int = 1) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    vehicle = VehicleParams()
    defn = read_definition(EXAMPLE)
    field = build_field(defn)
    plan = plan_passes(field)
    edges = headland_edges(field)
    params = HeadlandParams()
    limits = TurnLimits(1.0, 1.0)  # unused by the paper generator
    ww = plan.working_width_m

    # --- the path of the robot middle: straight passes and headland turns ------------------
    def legs_path(count: int):
        order = _legs(len(plan.passes), count)
        pts: list[tuple[float, float]] = []
        kind: list[int] = []  # per point: mission index k for a pass, -(k + 1) for the turn after k
        turns = []
        p0 = plan.passes[order[0]]
        u = (math.cos(p0.heading_rad), math.sin(p0.heading_rad))
        ahead = 0.2 - vehicle.hoe_x_m  # Mission.start_pose: the hoe 0.2 m inside
        pos = (p0.start[0] + ahead * u[0], p0.start[1] + ahead * u[1])
        pts.append(pos)
        kind.append(0)
        for k, j in enumerate(order):
            p = plan.passes[j]
            ux, uy = math.cos(p.heading_rad), math.sin(p.heading_rad)
            if k == len(order) - 1:
                # The last pass: on until the hoe has left the main field, then stand still.
                stop = 0.3 - vehicle.hoe_x_m
                n0 = len(pts)
                _line(pts, pos, (p.end[0] + stop * ux, p.end[1] + stop * uy))
                kind.extend([k] * (len(pts) - n0))
                break
            nxt = plan.passes[order[k + 1]]
            cross = ux * (nxt.start[1] - p.end[1]) - uy * (nxt.start[0] - p.end[0])
            turn = "left" if cross > 0 else "right"
            line = PassLine(k, p.start, p.end, p.end_headland, turn, True)
            boundary = edges[p.end_headland]
            start = ideal_turn_start(line, boundary, params)
            assert start is not None
            a, heading = start
            n0 = len(pts)
            _line(pts, pos, a)
            kind.extend([k] * (len(pts) - n0))
            ht = generate_turn(line, boundary, ww, a, heading, params, limits)
            turns.append((k, len(pts) - 1, ht, line))
            n0 = len(pts)
            for q in ht.path[1:]:
                if math.dist(q, pts[-1]) > 1e-6:
                    pts.append((float(q[0]), float(q[1])))
            kind.extend([-(k + 1)] * (len(pts) - n0))
            pos = pts[-1]
        return order, np.array(pts), np.array(kind), turns

    # As many passes as fit in the hour at about the nominal speed.
    count = 6
    while True:
        _, xy, _, _ = legs_path(count + 1)
        if np.sum(np.hypot(*np.diff(xy, axis=0).T)) > NOMINAL_SPEED * (DURATION_S - 10.0):
            break
        count += 1
    order, xy, kind, turns = legs_path(count)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s_pts = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s_pts[-1])

    # --- time: 36 000 samples at 10 Hz, start, drive, stop --------------------------------
    n = int(DURATION_S * RATE_HZ)
    t = np.round(np.arange(1, n + 1) / RATE_HZ, 1)
    ramp = np.clip(t / 2.0, 0.0, 1.0) * np.clip((t[-1] - 1.0 - t) / 2.0, 0.0, 1.0)
    f = ramp * (1.0 + _ar1(rng, n, 3.0, 0.015))
    s_raw = np.cumsum(f) / RATE_HZ
    speed_set = length / s_raw[-1]  # the setpoint that drives the path in the hour
    v = f * speed_set
    s = s_raw * speed_set
    x = np.interp(s, s_pts, xy[:, 0])
    y = np.interp(s, s_pts, xy[:, 1])
    tang = np.unwrap(np.arctan2(np.gradient(xy[:, 1]), np.gradient(xy[:, 0])))
    heading_path = np.interp(s, s_pts, tang)
    curv_pts = np.gradient(tang) / np.maximum(np.gradient(s_pts), 1e-6)
    curv = np.convolve(np.interp(s, s_pts, curv_pts), np.ones(5) / 5, mode="same")
    idx = np.clip(np.searchsorted(s_pts, s, side="right") - 1, 0, len(kind) - 1)
    seg_kind = kind[idx]
    turning = seg_kind < 0
    leg = np.where(turning, -seg_kind - 1, seg_kind)

    # --- errors: smooth true offsets, GNSS noise on what was measured ---------------------
    gps = np.array(["rtk_fixed"] * n, dtype=object)
    for start_s in (940.0, 2710.0):  # two spells of RTK float
        gps[(t >= start_s) & (t < start_s + 14.0)] = "rtk_float"
    float_fix = gps == "rtk_float"
    true_lat = _ar1(rng, n, 4.0, 0.012) + turning * _ar1(rng, n, 6.0, 0.05)
    true_head = _ar1(rng, n, 2.0, 0.006) + turning * _ar1(rng, n, 3.0, 0.03)
    noise = np.where(float_fix, 0.05, 0.008)
    lat_err = true_lat + rng.normal(0.0, 1.0, n) * noise
    head_err = true_head + rng.normal(0.0, math.radians(0.3), n)
    nx, ny = -np.sin(heading_path), np.cos(heading_path)
    x = x + nx * lat_err
    y = y + ny * lat_err
    heading = np.mod(heading_path + head_err + math.pi, 2 * math.pi) - math.pi
    lat, lon = field.frame.to_wgs84(x, y)

    # --- perception: the hoe and the camera in the main field; Table 1 ---------------------
    ch, sh = np.cos(heading), np.sin(heading)
    act = shapely.contains_xy(field.main, x + vehicle.hoe_x_m * ch, y + vehicle.hoe_x_m * sh)
    cam = shapely.contains_xy(field.main, x + vehicle.camera_x_m * ch, y + vehicle.camera_x_m * sh)
    rows = cam & (np.abs(lat_err) < 0.25)
    decisions = {(a, r): decide(True, a, r) for a in (False, True) for r in (False, True)}
    masks = {
        key: encode_state({k: {"released": v[0], "suppressed": v[1]} for k, v in d.items()})
        for key, d in decisions.items()
    }
    # FollowHeadlandPath transmits when not suppressed (act 0, rows 0); FollowPath otherwise.
    behaviour = np.where(~act & ~rows, "FollowHeadlandPath", "FollowPath").astype(object)
    # The mission's pass: the next one once the robot heads along it (Navigator._along).
    pass_index = leg.copy()
    for k, _, _, _ in turns:
        nxt = order[k + 1]
        h_next = plan.passes[nxt].heading_rad
        d = np.abs(np.mod(heading - h_next + math.pi, 2 * math.pi) - math.pi)
        pass_index[(leg == k) & turning & (d < math.radians(60.0))] = k + 1
    pass_index = np.maximum.accumulate(pass_index)
    moving_end = np.nonzero(ramp > 0)[0][-1]
    setpoint = np.where(np.arange(n) <= moving_end, speed_set, 0.0)
    speed = np.maximum(0.0, v + rng.normal(0.0, 0.004, n) * (v > 0))
    speed[-5:] = 0.0

    # --- wheel angles: four-wheel opposite steering for the curvature, a crab correction ----
    wb = vehicle.wheelbase_m
    wheels = np.empty((n, 4))
    prev = (0.0, 0.0, 0.0, 0.0)
    crab = np.clip(-2.0 * true_lat - 0.5 * true_head, -0.2, 0.2)
    for i in range(n):
        delta = math.atan(curv[i] * wb / 2.0)
        cmd = DriveCommand(max(float(v[i]), 0.01), delta + crab[i], -delta + crab[i])
        prev = wheel_setpoints(cmd, vehicle, prev).angles_rad
        wheels[i] = prev
    wheels += rng.normal(0.0, math.radians(0.3), (n, 4))

    # --- write it as the server does ------------------------------------------------------
    store = RunStore(db)
    existing = [r for r in store.list_fields() if r["name"] == defn.name]
    field_id = existing[0]["id"] if existing else store.add_field(defn.name, to_geojson(defn))
    started_at = time.time() - DURATION_S - 60.0
    settings = {
        "first_turn": plan.first_turn,
        "speed_mps": round(speed_set, 4),
        "passes": count,
        "field_name": field.name,
    }
    run_id = store.create_run(field_id, settings, started_at)
    writer = RunWriter(db)
    events: list[Event] = []
    prev_key: tuple[bool, bool] | None = None
    turn_at = {i_pt: (k, ht, line) for k, i_pt, ht, line in turns}
    turn_pts = sorted(turn_at)
    next_turn = 0
    samples = Samples()
    for i in range(n):
        ti = float(t[i])
        a_i, r_i = bool(act[i]), bool(rows[i])
        key = (a_i, r_i)
        if key != prev_key:
            old = prev_key or (False, False)
            events.append(
                Event(
                    ti,
                    EventKind.PERCEPTION,
                    ", ".join(
                        f"{name} {int(o)}→{int(nw)}"
                        for name, o, nw in zip(
                            ("ActInMidField", "RowsInViewOfCam"), old, key, strict=True
                        )
                        if o != nw
                    )
                    or "Autonomous 0→1",
                    None,
                    {"Autonomous": 1, "ActInMidField": int(a_i), "RowsInViewOfCam": int(r_i)},
                )
            )
            why = f"Autonomous=1 ActInMidField={int(a_i)} RowsInViewOfCam={int(r_i)}"
            for name, (rel, sup) in decisions[key].items():
                before = decisions[prev_key][name] if prev_key else (False, False)
                if before[0] != rel:
                    kind_ = EventKind.RELEASED if rel else EventKind.UNRELEASED
                    events.append(Event(ti, kind_, f"Table 1 with {why}", name))
                if before[1] != sup:
                    kind_ = EventKind.SUPPRESSED if sup else EventKind.UNSUPPRESSED
                    events.append(Event(ti, kind_, f"Table 1 with {why}", name))
            if a_i and (prev_key is None or not prev_key[0]):
                events.append(
                    Event(
                        ti,
                        EventKind.PASS_STARTED,
                        f"hoe entered the main field on pass {pass_index[i] + 1}",
                        None,
                        {"pass": int(pass_index[i])},
                    )
                )
            if prev_key is not None and not a_i and prev_key[0]:
                events.append(
                    Event(
                        ti,
                        EventKind.PASS_COMPLETED,
                        f"hoe left the main field at the end of pass {leg[i] + 1}",
                        None,
                        {"pass": int(leg[i])},
                    )
                )
                if leg[i] == count - 1:
                    events.append(Event(ti, EventKind.MISSION_COMPLETE, f"all {count} passes done"))
            prev_key = key
        if i and pass_index[i] > pass_index[i - 1]:
            events.append(
                Event(
                    ti,
                    EventKind.PASS_STARTED,
                    f"turned towards pass {pass_index[i] + 1}",
                    None,
                    {"pass": int(pass_index[i])},
                )
            )
        if next_turn < len(turn_pts) and s[i] >= s_pts[turn_pts[next_turn]]:
            k, ht, line = turn_at[turn_pts[next_turn]]
            next_turn += 1
            pts = ht.points
            events.append(
                Event(
                    ti,
                    EventKind.HEADLAND_PATH,
                    f"headland path generated {params.generate_within_m:.2f} m before headland "
                    f"{line.end_headland + 1}, turning {line.turn} ({params.generator})",
                    "FollowHeadlandPath",
                    {
                        "points": {c: list(getattr(pts, c)) for c in "abcdef"},
                        "path": [list(q) for q in ht.path],
                        "turn": line.turn,
                        "generator": params.generator,
                        "pass": line.index,
                    },
                )
            )
        wheel = wheels[i]
        writer.add_sample(
            run_id,
            {
                "t": ti,
                "x": float(x[i]),
                "y": float(y[i]),
                "heading": float(heading[i]),
                "lat": float(lat[i]),
                "lon": float(lon[i]),
                "speed_mps": float(speed[i]),
                "speed_setpoint_mps": float(setpoint[i]),
                "lateral_error_m": float(lat_err[i]),
                "heading_error_rad": float(head_err[i]),
                "gps_quality": str(gps[i]),
                "behaviour": str(behaviour[i]),
                "pass_index": int(pass_index[i]),
                "act_in_mid_field": a_i,
                "rows_in_view": r_i,
                "mode": "autonomous",
                "estop": False,
                "behaviours": masks[key],
                **{c: float(w) for c, w in zip(WHEEL_ANGLE_COLUMNS, wheel, strict=True)},
            },
        )
        for e in events:
            writer.add_event(run_id, e)
        events.clear()
        samples.t.append(ti)
        samples.x.append(float(x[i]))
        samples.y.append(float(y[i]))
        samples.heading.append(float(heading[i]))
        samples.est_x.append(float(x[i]))
        samples.est_y.append(float(y[i]))
        samples.est_heading.append(float(heading[i]))
        samples.speed.append(float(speed[i]))
        samples.behaviour.append(str(behaviour[i]))
        samples.pass_index.append(int(pass_index[i]))
        samples.act_in_mid_field.append(a_i)
        samples.rows_in_view.append(r_i)
        samples.lateral_error.append(float(lat_err[i]))
        samples.heading_error.append(float(head_err[i]))
        samples.true_lateral_error.append(float(true_lat[i]))
        samples.true_heading_error.append(float(true_head[i]))
        samples.gnss_quality.append(str(gps[i]))
        samples.turning.append(bool(turning[i]))
    outcome = f"all {count} passes done"
    end = Event(
        float(t[-1]), EventKind.MODE, f"run completed: {outcome}", None, {"status": "completed"}
    )
    writer.add_event(run_id, end)
    passes, turns_stats = pass_and_turn_stats(samples, count, speed_set)
    stats = {
        "passes": passes,
        "turns": turns_stats,
        "passes_completed": count,
        "pass_count": count,
        "stopped_outside_field": False,
        "emergency": {},
    }
    writer.flush(timeout_s=60.0)
    writer.close()
    store.set_status(
        run_id,
        RunStatus.COMPLETED,
        outcome=outcome,
        stats=stats,
        ended_at=started_at + DURATION_S,
    )
    run = store.get_run(run_id)
    store.close()
    assert run is not None
    return {
        "run_id": run_id,
        "field_id": field_id,
        "samples": run["sample_count"],
        "events": run["event_count"],
        "passes": count,
        "turns": len(turns),
        "path_m": round(length, 1),
        "speed_mps": round(speed_set, 4),
        "t_first": run["t_first"],
        "t_last": run["t_last"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("db", type=Path, help="the run store (SQLite file; created if missing)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(json.dumps(build(args.db, args.seed)))


if __name__ == "__main__":
    main()
