"""The field-frame shapes of a derivation (``field/derive.py``): the rows' direction, the main
field shrunk from the boundary (end headlands or a headland ring), the outer passes, and the
land between main field and boundary cut into the two headlands.

Plain geometry in the field frame (x east, y north, metres) with shapely and numpy; a shape
that cannot make a field raises ``FieldError`` saying why.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from shapely import ops
from shapely.geometry import LineString, MultiLineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from rowpilot.field.derive_options import DeriveOptions, TurnRoom
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import DirectionSource, HeadlandLayout

#: Boundary wiggles smaller than this are not edges when the layout is chosen (digitising noise).
LAYOUT_TOLERANCE_M = 0.5
#: An edge within this angle of the rows is a side edge; any other is an end edge.
SIDE_EDGE_ANGLE_DEG = 30.0
#: A boundary this close to its convex hull (area ratio) counts as convex.
CONVEX_AREA_RATIO = 0.995
#: A pass shorter than this is not driven: the robot (2.80 m long) must be on it, heading along
#: it, before it generates its turn 3 m ahead of the headland (§3.4).
MIN_DRIVABLE_PASS_M = 6.0
#: How far the search for the outer passes steps inwards (without a guidance line's grid).
_STEP_M = 0.05


def bearing_deg(u: tuple[float, float]) -> float:
    """The compass bearing (clockwise from north, [0, 360)) of a field-frame direction."""
    return math.degrees(math.atan2(u[0], u[1])) % 360.0


def _unit_of_bearing(deg: float) -> np.ndarray:
    r = math.radians(deg)
    return np.array([math.sin(r), math.cos(r)])


def _longest_edge(poly: Polygon) -> np.ndarray:
    coarse = poly.simplify(LAYOUT_TOLERANCE_M, preserve_topology=True)
    c = np.asarray(coarse.exterior.coords, dtype=float)
    d = np.diff(c, axis=0)
    k = int(np.argmax(np.hypot(d[:, 0], d[:, 1])))
    return d[k] / float(np.hypot(*d[k]))


def row_direction(
    outline: Polygon, guidance: list[tuple[float, float]] | None, opts: DeriveOptions
) -> tuple[np.ndarray, DirectionSource]:
    """The rows' unit direction and where it came from: the guidance line's, else the row
    bearing given, else the longest boundary edge's."""
    if guidance is not None:
        d = np.asarray(guidance[-1]) - np.asarray(guidance[0])
        return d / float(np.hypot(*d)), "guidance line"
    if opts.row_bearing_deg is not None:
        return _unit_of_bearing(opts.row_bearing_deg), "row bearing"
    return _longest_edge(outline), "longest edge"


#: An edge whose inward normal is further than this (a cosine) from square to the rows is an
#: end edge; any other a side edge (within SIDE_EDGE_ANGLE_DEG of the rows).
_END_FACING = math.sin(math.radians(SIDE_EDGE_ANGLE_DEG))

Edge = tuple[np.ndarray, float, np.ndarray]


def _coarse_edges(outline: Polygon) -> list[Edge]:
    """The boundary's edges as the layout sees them, simplified at ``LAYOUT_TOLERANCE_M``,
    counter-clockwise: each edge's start, length and inward unit normal (edges shorter than
    twice the tolerance left out)."""
    coarse = orient(outline.simplify(LAYOUT_TOLERANCE_M, preserve_topology=True), 1.0)
    edges = []
    for p, q in itertools.pairwise(np.asarray(coarse.exterior.coords, dtype=float)):
        d = q - p
        length = float(np.hypot(*d))
        if length >= 2.0 * LAYOUT_TOLERANCE_M:
            edges.append((p, length, np.array([-d[1], d[0]]) / length))
    return edges


def _end_edges(outline: Polygon, edges: list[Edge], u: np.ndarray) -> tuple[int, int] | None:
    """How many end edges face backwards and forwards along the rows (None: not convex)."""
    if outline.area < CONVEX_AREA_RATIO * outline.convex_hull.area:
        return None
    facing = [float(normal @ u) for _, _, normal in edges]
    back = sum(1 for f in facing if f > _END_FACING)  # its inward normal along the rows
    fore = sum(1 for f in facing if f < -_END_FACING)
    return back, fore


def _half_plane(p: np.ndarray, inward: np.ndarray, depth: float, span: float) -> Polygon:
    """The points at least ``depth`` inward of the line through p square to ``inward``."""
    along = np.array([-inward[1], inward[0]])
    a = p + depth * inward
    corners = [a - span * along, a + span * along]
    corners += [corners[1] + span * inward, corners[0] + span * inward]
    return Polygon([tuple(c) for c in corners])


def main_field(
    outline: Polygon,
    u: np.ndarray,
    opts: DeriveOptions,
    where: Where,
    zones: list[Polygon] | None = None,
) -> tuple[Polygon, HeadlandLayout]:
    """The boundary with its ends (end headlands) or all its edges (headland ring) moved in by
    the headland width, and each no-go zone grown by it (its own headland, for the turns
    there); the sides are trimmed to the outer passes later."""
    width = opts.headland_width_m
    layout: HeadlandLayout
    edges = _coarse_edges(outline)
    if zones:
        main: BaseGeometry = outline.buffer(-width, join_style="mitre", mitre_limit=10.0)
        main = main.difference(ops.unary_union([z.buffer(width) for z in zones]))
        layout = "headland ring"
    elif _end_edges(outline, edges, u) == (1, 1):
        layout = "end headlands"
        main = outline
        span = 10.0 * (outline.length + width)
        c = np.asarray(outline.exterior.coords, dtype=float)
        s = c @ u
        for p, inward in ((c[int(np.argmin(s))], u), (c[int(np.argmax(s))], -u)):
            edge = _end_edge_normal(outline, edges, p, inward)
            main = main.intersection(_half_plane(edge[0], edge[1], width, span))
    else:
        layout = "headland ring"
        main = outline.buffer(-width, join_style="mitre", mitre_limit=10.0)
    parts = [g for g in getattr(main, "geoms", [main]) if isinstance(g, Polygon) and g.area > 1.0]
    if not parts:
        raise FieldError(
            where,
            f"a headland of {width:g} m leaves no main field: the field is "
            f"{_extent(outline, u):.1f} m long along the rows and "
            f"{_extent(outline, np.array([-u[1], u[0]])):.1f} m across them",
        )
    if len(parts) > 1:
        why = (
            "a no-go zone's headland reaches across it, or the boundary narrows"
            if zones
            else "the boundary is concave where it narrows"
        )
        raise FieldError(
            where,
            f"a headland of {width:g} m splits the main field into {len(parts)} parts ({why}): "
            "give a smaller --headland-width, or split the field in your farm software",
        )
    return orient(parts[0], 1.0), layout


def pass_line(guide: LineString | None, u: np.ndarray, lateral: float, reach: float) -> LineString:
    """The line ``lateral`` metres left of the guidance line (or of the direction line through
    the origin), long enough to cross the whole field."""
    if guide is None:
        n = np.array([-u[1], u[0]])
        return LineString([tuple(lateral * n - reach * u), tuple(lateral * n + reach * u)])
    if lateral == 0.0:
        return guide
    line = guide.offset_curve(lateral, join_style="round")
    return line if isinstance(line, LineString) else LineString()


def _parts(line: LineString, area: Polygon) -> list[LineString]:
    """The parts of a line inside an area (longer than a centimetre)."""
    hit = line.intersection(area)
    return [
        g for g in getattr(hit, "geoms", [hit]) if isinstance(g, LineString) and g.length > 0.01
    ]


def longest_chord(line: LineString, area: Polygon) -> LineString | None:
    """The longest part of a line inside an area."""
    parts = _parts(line, area)
    return max(parts, key=lambda g: g.length) if parts else None


def _clear_of_sides(
    outline: Polygon,
    main: Polygon,
    guide: LineString | None,
    u: np.ndarray,
    lateral: float,
    outward: float,
    room: TurnRoom,
    reach: float,
) -> bool:
    """Whether the robot on the pass at ``lateral`` keeps ``room.side_m`` from the boundary on
    the ``outward`` side, along the pass and ``room.depth_m`` beyond its ends (its turns)."""
    chord = longest_chord(pass_line(guide, u, lateral, reach), main)
    whole = longest_chord(pass_line(guide, u, lateral, reach), outline)
    if chord is None or whole is None:
        return False
    side = longest_chord(pass_line(guide, u, lateral + outward * room.side_m, reach), outline)
    if side is None:
        return False
    ends = np.asarray(chord.coords, dtype=float)[[0, -1]] @ u
    field_ends = np.asarray(whole.coords, dtype=float)[[0, -1]] @ u
    lo, hi = min(ends), max(ends)
    # The turn reaches room.depth_m past the main field, but not into the last metre of the
    # field's end (where a skewed end edge, not the side, is the limit).
    lo = max(lo - room.depth_m, min(field_ends) + 1.0)
    hi = min(hi + room.depth_m, max(field_ends) - 1.0)
    s = np.asarray(side.coords, dtype=float)[[0, -1]] @ u
    return bool(min(s) <= lo + 1e-6 and max(s) >= hi - 1e-6)


def outer_passes(
    outline: Polygon,
    main: Polygon,
    guide: LineString | None,
    u: np.ndarray,
    width: float,
    room: TurnRoom | None,
    where: Where,
) -> tuple[float, float]:
    """The lateral positions of the two outer passes: half a working width inside the main
    field (on the guidance line's grid if there is one), moved in until the pass is long enough
    to drive and, without a headland beside it (``room``), the robot's turns clear the side."""
    n = np.array([-u[1], u[0]])
    reach = 4.0 * (outline.length + 1.0)
    lateral = [_lateral(guide, n, p) for p in np.asarray(main.exterior.coords, dtype=float)]
    step = width if guide is not None else _STEP_M
    found = []
    for edge, inward in ((min(lateral), 1.0), (max(lateral), -1.0)):
        pos = edge + inward * width / 2.0
        if guide is not None:  # the passes lie a whole number of working widths off the line
            pos = inward * width * math.ceil(round(pos * inward / width, 9))
        while (pos - edge) * inward <= (max(lateral) - min(lateral)) + 1e-9:
            parts = _parts(pass_line(guide, u, pos, reach), main)
            long = [g for g in parts if g.length >= MIN_DRIVABLE_PASS_M]
            # A line crossing the main field twice (beside a dent, around a no-go zone) is
            # worked in parts: cells (planning/cells.py).
            if long and (
                room is None or _clear_of_sides(outline, main, guide, u, pos, -inward, room, reach)
            ):
                break
            pos += inward * step
        else:
            raise FieldError(
                where,
                f"the main field has no pass of {width:g} m working width at least "
                f"{MIN_DRIVABLE_PASS_M:g} m long"
                + (f" and {room.side_m:.2f} m clear of the side" if room else ""),
            )
        found.append(pos)
    if found[0] > found[1] + 1e-9:
        raise FieldError(
            where,
            f"the main field is too narrow for a pass of {width:g} m working width"
            + (f" {room.side_m:.2f} m clear of both sides" if room else ""),
        )
    return found[0], found[1]


def cross_once(
    main: Polygon,
    guide: LineString | None,
    u: np.ndarray,
    lo: float,
    hi: float,
    width: float,
    where: Where,
) -> None:
    """Refuse a main field that curved passes between the outer ones cross more than once (a
    boundary concave across them: a U, a deep bay), naming where: cells are planned for straight
    passes only."""
    reach = 4.0 * (main.length + 1.0)
    twice = [
        k
        for k in range(round((hi - lo) / width) + 1)
        if len(_parts(pass_line(guide, u, lo + k * width, reach), main)) > 1
    ]
    if twice:
        raise FieldError(
            where,
            f"passes {min(twice) + 1} to {max(twice) + 1} (of {round((hi - lo) / width) + 1}, "
            "counted across the rows) would cross the main field twice: the boundary is "
            "concave across the curved rows, and working a field of curved passes in parts "
            "(cells) is not supported yet; give --row-bearing (straight rows are worked in "
            "cells), or split the field in your farm software",
        )


def trim_to_passes(
    main: Polygon, guide: LineString | None, u: np.ndarray, lo: float, hi: float, width: float
) -> Polygon:
    """The main field between the outer passes' swaths: the part the passes cover."""
    n = np.array([-u[1], u[0]])
    span = 4.0 * (main.length + 1.0)
    if guide is None:
        a, b = (lo - width / 2.0) * n, (hi + width / 2.0) * n
        strip = Polygon(
            [tuple(a - span * u), tuple(a + span * u), tuple(b + span * u), tuple(b - span * u)]
        )
    else:
        count = round((hi - lo) / width) + 1
        strip = ops.unary_union(
            [
                extend_line(pass_line(guide, u, lo + k * width, span), span).buffer(
                    width / 2.0 + 1e-3, cap_style="flat"
                )
                for k in range(count)
            ]
        )
    trimmed = main.intersection(strip)
    parts = [g for g in getattr(trimmed, "geoms", [trimmed]) if isinstance(g, Polygon)]
    return orient(max(parts, key=lambda g: g.area), 1.0)


def _extent(poly: Polygon, d: np.ndarray) -> float:
    s = np.asarray(poly.exterior.coords, dtype=float) @ d
    return float(s.max() - s.min())


def _end_edge_normal(
    outline: Polygon, edges: list[Edge], extreme: np.ndarray, inward: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A point on the end edge at ``extreme`` (the outline's furthest vertex along -inward) and
    that edge's inward normal: of the edges facing ``inward``, the longest."""
    facing = [(length, p, normal) for p, length, normal in edges if normal @ inward > _END_FACING]
    if not facing:  # cannot happen for a layout with an end edge at each end
        return extreme, inward
    _, p, normal = max(facing, key=lambda e: e[0])
    # The edge's line through its furthest point from the field, so that no part of the end
    # sticks into the main field where the boundary wiggles.
    s = float(min((np.asarray(outline.exterior.coords) - p) @ normal))
    return p + s * normal, normal


#: Vertices this close across the rows share the extreme (an edge along the rows, turned a
#: fraction of a millimetre by the projection).
_TIE_M = 0.05


def headland_halves(
    outline: Polygon, main: Polygon, u: np.ndarray, where: Where
) -> tuple[Polygon, Polygon]:
    """The land between main field and boundary, cut in two where the main field reaches
    furthest across the rows: the half at the passes' start ends, then the far half."""
    n = np.array([-u[1], u[0]])
    ring = outline.difference(Polygon(main.exterior))  # around no-go zones: their own headlands
    coords = np.asarray(main.exterior.coords, dtype=float)[:-1]
    across = coords @ n
    reach = 4.0 * (outline.length + 1.0)
    cuts = []
    for k, sign in ((int(np.argmin(across)), -1.0), (int(np.argmax(across)), 1.0)):
        # Where an edge along the rows is the extreme, cut at the middle of the longest one.
        tied = np.abs(across - across[k]) < _TIE_M
        m = len(coords)
        edges = [i for i in range(m) if tied[i] and tied[(i + 1) % m]]
        p = coords[k]
        if edges:
            i = max(edges, key=lambda i: float(np.hypot(*(coords[(i + 1) % m] - coords[i]))))
            p = 0.5 * (coords[i] + coords[(i + 1) % m])
        cuts.append(LineString([tuple(p - 0.01 * sign * n), tuple(p + sign * reach * n)]))
    pieces = [g for g in ops.split(ring, MultiLineString(cuts)).geoms if isinstance(g, Polygon)]
    # Which end a piece belongs to: the ends of lines along the rows across the main field
    # vote (a piece without a vote, where the boundary is concave, joins the piece it touches).
    votes = np.zeros((len(pieces), 2))
    lo, hi = float(across.min()), float(across.max())
    for t in np.linspace(0.0, 1.0, 41)[1:-1]:
        c = (lo + t * (hi - lo)) * n
        line = LineString([tuple(c - reach * u), tuple(c + reach * u)])
        hit = line.intersection(main)
        for seg in getattr(hit, "geoms", [hit]):
            if not isinstance(seg, LineString) or seg.length <= 0.0:
                continue
            ends = np.asarray(seg.coords, dtype=float)
            s_along = ends @ u
            for column, end in enumerate(
                (ends[int(np.argmin(s_along))], ends[int(np.argmax(s_along))])
            ):
                pt = Point(float(end[0]), float(end[1]))
                votes[min(range(len(pieces)), key=lambda i: pieces[i].distance(pt)), column] += 1
    start: list[Polygon] = []
    far: list[Polygon] = []
    for g, (v_start, v_far) in zip(pieces, votes, strict=True):
        if v_start != v_far:
            (start if v_start > v_far else far).append(g)
    out = []
    for group in (start, far):
        merged = ops.unary_union(group) if group else None
        if not isinstance(merged, Polygon) or merged.area <= 1.0:
            raise FieldError(where, "cannot derive a headland at both ends of the rows")
        out.append(orient(merged, 1.0))
    return out[0], out[1]


def _lateral(guide: LineString | None, n: np.ndarray, p: np.ndarray) -> float:
    """How far left of the guidance line (or of the direction line through the origin) a
    point lies."""
    if guide is None:
        return float(p @ n)
    pt = Point(float(p[0]), float(p[1]))
    s = guide.project(pt)
    a = np.asarray(guide.interpolate(max(0.0, s - 0.05)).coords[0])
    b = np.asarray(guide.interpolate(min(guide.length, s + 0.05)).coords[0])
    t = b - a
    q = p - a
    side = 1.0 if float(t[0] * q[1] - t[1] * q[0]) >= 0.0 else -1.0
    return side * float(guide.distance(pt))


def extend_line(line: BaseGeometry, by: float) -> LineString:
    """A line continued straight beyond both ends along its end tangents."""
    c = np.asarray(getattr(line, "coords", []), dtype=float)
    if len(c) < 2:
        return LineString(c)
    t0 = (c[0] - c[1]) / max(float(np.hypot(*(c[0] - c[1]))), 1e-12)
    t1 = (c[-1] - c[-2]) / max(float(np.hypot(*(c[-1] - c[-2]))), 1e-12)
    return LineString([tuple(c[0] + by * t0), *map(tuple, c), tuple(c[-1] + by * t1)])
