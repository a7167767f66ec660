"""Headlands and rows derived from a boundary alone, as farm software exports a field.

A farm export carries the field's boundary and perhaps a guidance line, never the paper's two
end headlands or surveyed rows. From the boundary and a headland width this module derives
what a survey would have given (paper §3.1, Fig. 2): a main field, two headlands where the
passes end, and the rows A→B and C→D one working width apart.

The rows' direction comes from the file's guidance line if it has one, else from the row bearing
given, else from the longest edge of the boundary. The main field is the boundary shrunk:

- **end headlands**, when the boundary is convex and the passes end on one edge at each end (a
  rectangle, a trapezoid, a parallelogram): the two end edges move in by the headland width; the
  side edges move in by the side margin only, the room the robot's body sweeps beyond the outer
  pass in a headland turn (see ``side_margin_m``);
- a **headland ring** for any other shape: every edge moves in by the headland width.

What lies between the main field and the boundary is cut in two where the main field reaches
furthest to either side, across the rows: the half at the passes' start ends and the half at
their far ends, the two headlands the navigation works with. Each half holds the strips along
the sides that lead to it, so the robot's body may sweep over them in a turn. The outer passes
then lie half a working width inside the main field, and the passes cover it.

Field-frame geometry (x east, y north, metres), converted back to WGS 84 for the definition, so
that a derived field is stored, written and checked as a surveyed one.

This module completes a definition and derives the field from it; the options it is given are
in ``field/derive_options.py``, the field-frame shapes (main field, outer passes, headland
halves) in ``field/derive_geometry.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from shapely import ops
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from rowpilot.field.derive_geometry import (
    CONVEX_AREA_RATIO,
    LAYOUT_TOLERANCE_M,
    MIN_DRIVABLE_PASS_M,
    SIDE_EDGE_ANGLE_DEG,
    Edge,
    bearing_deg,
    cross_once,
    extend_line,
    headland_halves,
    longest_chord,
    main_field,
    outer_passes,
    pass_line,
    row_direction,
    trim_to_passes,
)
from rowpilot.field.derive_options import (
    CLI_OPTIONS,
    DEFAULT_TURN_ROOM,
    FORM_OPTIONS,
    MAX_HEADLAND_WIDTH_M,
    DeriveOptions,
    OptionNames,
    TurnRoom,
    check_options,
)
from rowpilot.field.errors import FieldError, Supplies, Where
from rowpilot.field.model import Derivation, FieldDefinition, Ring, Row
from rowpilot.field.validate import check_lat_lon, dedupe_ring, local_polygon
from rowpilot.geometry import FieldFrame, GeoPoint

#: Without a working width in the settings, a pass hoes this many rows (the paper's three-row
#: bed: 1.5 m at 0.5 m row spacing, §2.2).
ROWS_PER_PASS = 3


def complete(
    defn: FieldDefinition,
    derive: DeriveOptions | None,
    names: OptionNames = CLI_OPTIONS,
    found: str | None = None,
    supplies: Supplies | None = None,
) -> FieldDefinition:
    """A definition with everything a field needs: as read, or with headlands and rows derived
    from its boundary when ``derive`` is given.

    Args:
        defn: as read from a file; ``boundary`` the whole field when it has no headlands.
        derive: the derivation's options, or None to take the file's headlands and rows.
        names: how the caller spells the options (``--headland-width M``, a form field).
        found: what the file holds, as the message starts (default: counted from ``defn``).
        supplies: what in the file's format supplies each piece, for the message.

    Raises:
        FieldError: one message naming everything missing and how to supply it.
    """
    where = Where(defn.boundary.where.file)
    heads, rows = len(defn.headlands), len(defn.rows)
    if found is None:
        found = ", ".join(("1 boundary", count_of(heads, "headland"), count_of(rows, "row")))
    if derive is not None:
        if heads:
            raise FieldError(
                where,
                f"{found}: the file has headlands of its own; leave out "
                f"{names.headland_width} to use them, or remove them from the file to derive "
                "new ones",
            )
        return derive_field(defn, derive)
    extra = len(defn.no_go)  # a field may have a headland round each no-go zone
    if 2 <= heads <= 2 + extra and rows:
        return defn
    if heads == 0:
        ask = f"give {names.headland_width}"
        if not rows:
            ask += f" (and {names.row_bearing}, or a guidance line)"
        raise FieldError(where, f"{found}: {ask} to derive them")
    needs = []
    head_src = f" ({supplies.headland})" if supplies else ""
    if heads == 1:
        needs.append(f"a second end headland{head_src}")
    elif heads > 2:
        needs.append(f"exactly 2 headlands, one at each end of the rows{head_src}")
    if not rows:
        needs.append(f"a surveyed row A→B ({supplies.row})" if supplies else "a surveyed row A→B")
    tail = ""
    if heads != 2:
        tail = f"; or remove the headlands and give {names.headland_width} to derive them"
    raise FieldError(where, f"{found}: this needs {' and '.join(needs)}{tail}")


def count_of(n: int, noun: str) -> str:
    """``no rows``, ``1 row``, ``3 rows``."""
    return f"no {noun}s" if n == 0 else f"1 {noun}" if n == 1 else f"{n} {noun}s"


def _to_ring(poly: Polygon, frame: FieldFrame, where: Where) -> Ring:
    xy = np.asarray(poly.exterior.coords, dtype=float)[:-1]
    lat, lon = frame.to_wgs84(xy[:, 0], xy[:, 1])
    return Ring(tuple(GeoPoint(float(a), float(b)) for a, b in zip(lat, lon, strict=True)), where)


def _to_row(points: list[tuple[float, float]], frame: FieldFrame, where: Where) -> Row:
    xy = np.asarray(points, dtype=float)
    lat, lon = frame.to_wgs84(xy[:, 0], xy[:, 1])
    geo = [GeoPoint(float(a), float(b)) for a, b in zip(lat, lon, strict=True)]
    return Row(geo[0], geo[-1], where, tuple(geo[1:-1]))


def derive_field(defn: FieldDefinition, opts: DeriveOptions) -> FieldDefinition:
    """The field a boundary alone gives: ``defn.boundary`` the whole field as exported, its
    first row (if any) the guidance line; headlands are derived, any in ``defn`` replaced.

    Raises:
        FieldError: the options or the boundary cannot make a field, saying why.
    """
    where = Where(defn.boundary.where.file, feature=defn.boundary.where.feature)
    check_options(opts, where)
    outline_ring = dedupe_ring(defn.boundary)
    for i, p in enumerate(outline_ring.points):
        check_lat_lon(p.lat, p.lon, outline_ring.where_of_vertex(i))
    frame = FieldFrame.around(outline_ring.points)
    outline = local_polygon(outline_ring, frame, "field boundary")
    guidance_row = defn.rows[0] if defn.rows else None
    guidance_xy: list[tuple[float, float]] | None = None
    if guidance_row is not None:
        for p in guidance_row.points:
            check_lat_lon(p.lat, p.lon, guidance_row.where)
        guidance_xy = [frame.point_to_local(p) for p in guidance_row.points]
        if math.dist(guidance_xy[0], guidance_xy[-1]) < 1.0:
            raise FieldError(guidance_row.where, "the guidance line is shorter than 1 m")
    u, source = row_direction(outline, guidance_xy, opts)
    settings = defn.settings
    width = settings.working_width_m or ROWS_PER_PASS * settings.row_spacing_m
    room = opts.turn_room(width)
    if opts.headland_width_m < room.depth_m:
        raise FieldError(
            where,
            f"a headland of {opts.headland_width_m:g} m is too shallow for the robot's turns: "
            f"they reach {room.depth_m:.1f} m past the main field (tracking error included): "
            f"give a headland width of {math.ceil(room.depth_m)} m or more",
        )
    zones = [
        local_polygon(dedupe_ring(z), frame, f"no-go zone {k}")
        for k, z in enumerate(defn.no_go, start=1)
    ]
    main, layout = main_field(outline, u, opts, where, zones)
    reach = 4.0 * (outline.length + 1.0)
    guide = extend_line(LineString(guidance_xy), reach) if guidance_xy else None
    lo, hi = outer_passes(
        outline,
        main,
        guide,
        u,
        width,
        room if layout == "end headlands" else None,
        where,
    )
    if guide is not None and guidance_row is not None and guidance_row.curved:
        cross_once(main, guide, u, lo, hi, width, where)  # cells are planned for straight rows
    main = trim_to_passes(main, guide, u, lo, hi, width)
    start_half, far_half = headland_halves(outline, main, u, where)

    # The rows A→B and C→D: the outer pass on the side the first turn leads away from, and the
    # next one.
    first, sign = (hi, -1.0) if settings.first_turn == "right" else (lo, 1.0)
    rows = []
    for k in range(2 if hi - lo >= width - 1e-9 else 1):
        chord = longest_chord(pass_line(guide, u, first + sign * k * width, reach), main)
        if chord is None:
            break
        pts = [(float(x), float(y)) for x, y in chord.coords]
        if (np.asarray(pts[-1]) - np.asarray(pts[0])) @ u < 0.0:
            pts.reverse()
        label = "row A→B" if k == 0 else "row C→D"
        rows.append(_to_row(pts, frame, Where(where.file, feature=f"derived {label}")))

    derivation = Derivation(
        outline=outline_ring,
        headland_width_m=opts.headland_width_m,
        row_bearing_deg=round(bearing_deg((float(u[0]), float(u[1]))), 6),
        direction_from=source,
        layout=layout,
        guidance=guidance_row,
    )
    file = where.file
    return dataclasses.replace(
        defn,
        boundary=_to_ring(main, frame, Where(file, feature="derived main field")),
        headlands=(
            _to_ring(start_half, frame, Where(file, feature="derived headland 1")),
            _to_ring(far_half, frame, Where(file, feature="derived headland 2")),
            *(
                _to_ring(
                    orient(Polygon(hole), 1.0),
                    frame,
                    Where(file, feature=f"derived headland {k} (around a no-go zone)"),
                )
                for k, hole in enumerate(main.interiors, start=3)
            ),
        ),
        rows=tuple(rows),
        settings=dataclasses.replace(settings, working_width_m=width),
        derived=derivation,
    )


def outline_of(defn: FieldDefinition, frame: FieldFrame) -> list[tuple[float, float]]:
    """The whole boundary of a field in a frame: the one it was derived from, or for a
    surveyed field its main field and headlands together."""
    if defn.derived is not None:
        ring = defn.derived.outline
        return [frame.point_to_local(p) for p in ring.points]
    polys = [
        Polygon([frame.point_to_local(p) for p in ring.points])
        for ring in (defn.boundary, *defn.headlands)
    ]
    merged = ops.unary_union([g.buffer(0.01, join_style="mitre") for g in polys]).buffer(
        -0.01, join_style="mitre"
    )
    if isinstance(merged, MultiPolygon):
        merged = max(merged.geoms, key=lambda g: g.area)
    poly = orient(merged, 1.0).simplify(0.001)
    return [(float(x), float(y)) for x, y in list(poly.exterior.coords)[:-1]]


def rederive(
    defn: FieldDefinition,
    frame: FieldFrame,
    outline_xy: list[tuple[float, float]],
    opts: DeriveOptions,
    name: str | None = None,
    no_go_xy: list[list[tuple[float, float]]] | None = None,
) -> FieldDefinition:
    """A field edited in the console: its boundary moved (field-frame metres of ``frame``),
    its no-go zones drawn anew (``no_go_xy``; None keeps them), its headlands and rows derived
    again. The guidance line stays when the edit gives no
    bearing and the field had one; a surveyed field's rows give the bearing then.

    Raises:
        FieldError: the edit cannot make a field, saying why.
    """
    where = Where(name or defn.name, feature="edited boundary")
    ring = Ring(tuple(frame.point_to_wgs84(x, y) for x, y in outline_xy), where)
    guidance: tuple[Row, ...] = ()
    if opts.row_bearing_deg is None:
        if defn.derived is not None and defn.derived.guidance is not None:
            guidance = (defn.derived.guidance,)
        elif defn.derived is not None:
            opts = dataclasses.replace(opts, row_bearing_deg=defn.derived.row_bearing_deg)
        elif defn.rows:
            a, b = (frame.point_to_local(p) for p in (defn.rows[0].start, defn.rows[0].end))
            opts = dataclasses.replace(
                opts, row_bearing_deg=bearing_deg((b[0] - a[0], b[1] - a[1]))
            )
    no_go = defn.no_go
    if no_go_xy is not None:
        no_go = tuple(
            Ring(
                tuple(frame.point_to_wgs84(x, y) for x, y in zone),
                Where(name or defn.name, feature=f"no-go zone {k}"),
            )
            for k, zone in enumerate(no_go_xy, start=1)
        )
    source = FieldDefinition(name or defn.name, ring, (), guidance, defn.settings, no_go=no_go)
    return derive_field(source, opts)


def describe(derivation: Derivation) -> str:
    """One line for a summary: which layout, how wide, and where the rows' direction came from."""
    return (
        f"{derivation.layout}, {derivation.headland_width_m:g} m, rows at "
        f"{derivation.row_bearing_deg:.1f}° (from the {derivation.direction_from})"
    )


__all__ = [
    "CLI_OPTIONS",
    "CONVEX_AREA_RATIO",
    "DEFAULT_TURN_ROOM",
    "FORM_OPTIONS",
    "LAYOUT_TOLERANCE_M",
    "MAX_HEADLAND_WIDTH_M",
    "MIN_DRIVABLE_PASS_M",
    "ROWS_PER_PASS",
    "SIDE_EDGE_ANGLE_DEG",
    "DeriveOptions",
    "Edge",
    "OptionNames",
    "TurnRoom",
    "bearing_deg",
    "check_options",
    "complete",
    "count_of",
    "derive_field",
    "describe",
    "outline_of",
    "rederive",
]
