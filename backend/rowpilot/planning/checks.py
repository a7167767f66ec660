"""Invariants every pass plan must hold; used by the planner's tests and by callers that load
plans from elsewhere. Each violation is a sentence naming the pass and the broken invariant."""

from __future__ import annotations

import math

from shapely.geometry import LineString, Point

from rowpilot.field.model import Field
from rowpilot.geometry import normalize_angle
from rowpilot.planning.passes import PassPlan, opposite


def plan_violations(field: Field, plan: PassPlan, tol_m: float = 1e-3) -> list[str]:
    """All broken invariants of ``plan`` over ``field``; empty when the plan is sound."""
    out: list[str] = []
    if not plan.passes:
        return ["plan has no passes"]
    row_heading = field.row_heading_rad
    width = plan.working_width_m
    boundary = field.main.exterior
    for k, p in enumerate(plan.passes):
        if p.index != k:
            out.append(f"pass {k}: index {p.index} is out of driving order")
        want = row_heading if k % 2 == 0 else row_heading + math.pi
        err = abs(normalize_angle(p.heading_rad - want))
        if err > 1e-6:
            out.append(f"pass {k}: heading is {math.degrees(err):.4f}° off the row direction")
        if abs(p.offset_m - k * width) > tol_m:
            out.append(f"pass {k}: offset {p.offset_m:.4f} m, expected {k * width:.4f} m")
        line = LineString([p.start, p.end])
        if line.difference(field.main.buffer(tol_m)).length > tol_m:
            out.append(f"pass {k}: leaves the main field")
        for name, pt in (("start", p.start), ("end", p.end)):
            if boundary.distance(Point(pt)) > tol_m:
                out.append(f"pass {k}: {name} is not on the main field boundary")
        h = field.headlands[p.end_headland]
        if h.distance(Point(p.end)) > 0.6:
            out.append(f"pass {k}: does not end at headland {p.end_headland + 1}")
        last = k == len(plan.passes) - 1
        if last and p.turn is not None:
            out.append(f"pass {k}: the last pass has a turn")
        if not last:
            if p.turn != plan.headland_turns[p.end_headland]:
                out.append(f"pass {k}: turn {p.turn} differs from its headland's direction")
            nxt = plan.passes[k + 1]
            if nxt.end_headland == p.end_headland:
                out.append(f"pass {k + 1}: ends in the same headland as pass {k}")
            gap = math.dist(p.end, nxt.start)
            if gap < width - tol_m:
                out.append(f"pass {k + 1}: starts {gap:.3f} m from the end of pass {k}")
    turns = set(plan.headland_turns.values())
    if len(plan.headland_turns) == 2 and len(turns) != 2:
        out.append("both headlands have the same turning direction")
    first_h = plan.passes[0].end_headland
    if plan.headland_turns[first_h] != plan.first_turn:
        out.append("the first headland's turn is not the first turn")
    for h, t in plan.headland_turns.items():
        if h != first_h and t != opposite(plan.first_turn):
            out.append(f"headland {h + 1}: turn {t} should be the opposite of the first turn")
    return out
