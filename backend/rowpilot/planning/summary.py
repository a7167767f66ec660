"""A plain-data summary of a field and its pass plan, for the CLI and the API."""

from __future__ import annotations

from typing import Any

from rowpilot.field.model import Field
from rowpilot.geometry import bearing_deg
from rowpilot.planning.passes import PassPlan


def summarize(field: Field, plan: PassPlan) -> dict[str, Any]:
    """Areas, row bearing, widths and the passes of a field, JSON-ready."""
    origin = field.frame.point_to_wgs84(0.0, 0.0)
    natural = field.natural_first_turn()
    return {
        "name": field.name,
        "origin": {"lat": origin.lat, "lon": origin.lon},
        "main_area_m2": field.main.area,
        "headland_areas_m2": [h.area for h in field.headlands],
        "row_bearing_deg": bearing_deg(field.row_heading_rad),
        "rows": len(field.rows),
        "row_spacing_m": field.settings.row_spacing_m,
        "working_width_m": field.working_width_m,
        "speed_mps": field.settings.speed_mps,
        "first_turn": plan.first_turn,
        "first_headland": plan.passes[0].end_headland + 1,
        "first_turn_leads_into_field": plan.first_turn == natural or len(plan.passes) > 1,
        "headland_turns": {str(k + 1): v for k, v in plan.headland_turns.items()},
        "headlands": _headlands(field),
        "boundary_margin_m": field.settings.margin_m,
        "passes": len(plan.passes),
        "total_pass_length_m": plan.total_length_m,
        "uncovered_behind_first_row_m": plan.uncovered_behind_m,
        "uncovered_beyond_last_pass_m": plan.uncovered_beyond_m,
        "pass_plan": [
            {
                "index": p.index,
                "start": list(p.start),
                "end": list(p.end),
                "path": [list(q) for q in p.path],
                "offset_m": p.offset_m,
                "length_m": p.length_m,
                "heading_rad": p.heading_rad,
                "end_headland": p.end_headland + 1,
                "turn": p.turn,
                "cell": p.cell,
                "transit": [list(q) for q in plan.transits.get(p.index, ())],
            }
            for p in plan.passes
        ],
        "cells": len(plan.cells) if plan.in_cells else 1,
        "transits": len(plan.transits),
        "no_go_zones": len(field.no_go),
    }


def _headlands(field: Field) -> dict[str, Any]:
    d = field.definition.derived
    if d is None:
        return {
            "layout": "surveyed",
            "headland_width_m": None,
            "row_bearing_deg": None,
            "direction_from": None,
        }
    return {
        "layout": d.layout,
        "headland_width_m": d.headland_width_m,
        "row_bearing_deg": d.row_bearing_deg,
        "direction_from": d.direction_from,
    }


def summary_lines(s: dict[str, Any]) -> list[str]:
    """The summary as the lines ``rowpilot field check`` prints."""
    o = s["origin"]
    ns = "N" if o["lat"] >= 0 else "S"
    ew = "E" if o["lon"] >= 0 else "W"
    lines = [
        f"field: {s['name']}",
        f"origin: {abs(o['lat']):.7f} {ns}, {abs(o['lon']):.7f} {ew} (x east, y north, metres)",
        f"main field area: {s['main_area_m2']:.1f} m² ({s['main_area_m2'] / 1e4:.4f} ha)",
    ]
    for k, a in enumerate(s["headland_areas_m2"], start=1):
        lines.append(f"headland {k} area: {a:.1f} m²")
    h = s["headlands"]
    if h["layout"] == "surveyed":
        lines.append("headlands: as surveyed")
    else:
        lines.append(
            f"headlands: derived from the boundary, {h['layout']} {h['headland_width_m']:g} m "
            + (
                "at both ends of the rows (the side margins join them)"
                if h["layout"] == "end headlands"
                else "all round, cut in two where the passes end"
            )
            + f"; rows from the {h['direction_from']}"
        )
    lines += [
        f"row bearing: {round(s['row_bearing_deg'], 2) % 360.0:.2f}° (A→B, clockwise from north)",
        f"surveyed rows: {s['rows']}",
        f"row spacing: {s['row_spacing_m']:.2f} m",
        f"working width: {s['working_width_m']:.3f} m",
        f"speed: {s['speed_mps']:.2f} m/s",
        f"first turn: {s['first_turn']} at headland {s['first_headland']} ("
        + (
            "each cell's turns follow from it"
            if s["cells"] > 1
            else ", ".join(f"headland {k}: {v}" for k, v in sorted(s["headland_turns"].items()))
        )
        + ")",
        *(
            [f"no-go zones: {s['no_go_zones']} (each with its own headland; outside the field)"]
            if s["no_go_zones"]
            else []
        ),
        *(
            [
                f"cells: {s['cells']} (the main field is worked in parts, one after another, "
                f"with {s['transits']} transit(s) through the headland between them)"
            ]
            if s["cells"] > 1
            else []
        ),
        *(
            [
                f"boundary margin: {s['boundary_margin_m']:.2f} m (StopOutsideField lets the "
                "robot reach this far beyond the field and headlands)"
            ]
            if s["boundary_margin_m"] > 0.0
            else []
        ),
        f"passes: {s['passes']}",
        f"total pass length: {s['total_pass_length_m']:.1f} m",
    ]
    if not s["first_turn_leads_into_field"]:
        lines.append(
            f"warning: first turn {s['first_turn']} leads out of the field; the robot will stop "
            "outside the field at the first headland"
        )
    behind, beyond = s["uncovered_behind_first_row_m"], s["uncovered_beyond_last_pass_m"]
    lines.append(
        f"uncovered margins: {behind:.2f} m behind the first row, "
        f"{beyond:.2f} m beyond the last pass"
    )
    for width, text in ((behind, "behind the first row"), (beyond, "beyond the last pass")):
        if width >= s["working_width_m"]:
            lines.append(f"warning: {width:.2f} m of main field {text} is not covered by any pass")
    return lines
