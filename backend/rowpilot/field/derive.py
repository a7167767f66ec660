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
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from shapely import ops
from shapely.geometry import LineString, MultiLineString, MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from rowpilot.field.errors import FieldError, Supplies, Where
from rowpilot.field.model import (
    Derivation,
    DirectionSource,
    FieldDefinition,
    HeadlandLayout,
    Ring,
    Row,
)
from rowpilot.field.validate import check_lat_lon, dedupe_ring, local_polygon
from rowpilot.geometry import FieldFrame, GeoPoint

#: Without a working width in the settings, a pass hoes this many rows (the paper's three-row
#: bed: 1.5 m at 0.5 m row spacing, §2.2).
ROWS_PER_PASS = 3
#: Boundary wiggles smaller than this are not edges when the layout is chosen (digitising noise).
LAYOUT_TOLERANCE_M = 0.5
#: An edge within this angle of the rows is a side edge; any other is an end edge.
SIDE_EDGE_ANGLE_DEG = 30.0
#: A boundary this close to its convex hull (area ratio) counts as convex.
CONVEX_AREA_RATIO = 0.995
#: The widest headland a derivation accepts (a typo guard: 1 000 for 10).
MAX_HEADLAND_WIDTH_M = 100.0
#: A pass shorter than this is not driven: the robot (2.80 m long) must be on it, heading along
#: it, before it generates its turn 3 m ahead of the headland (§3.4).
MIN_DRIVABLE_PASS_M = 6.0
#: How far the search for the outer passes steps inwards (without a guidance line's grid).
_STEP_M = 0.05


@dataclass(frozen=True, slots=True)
class TurnRoom:
    """The room the robot needs for its headland turns, for a working width.

    Attributes:
        side_m: from an outer pass to a side boundary without headland beyond it (the body's
            sweep beyond the pass in a turn, and the tracking error).
        depth_m: from the main field's end into the headland, along the rows (the turn's
            reach, the rear overhang and the tracking error).
    """

    side_m: float
    depth_m: float


#: The default room, for the paper's robot at 1.5 m working width
#: (``rowpilot.planning.route.turn_room``): its B-spline turn reaches 9.5 m past the main field
#: and sweeps the 1.75 × 2.80 m body 1.47 m beyond the pass it leaves (the smooth turn up to
#: 1.67 m at 1 m/s), plus 0.5 m each for the tracking error in a turn (up to 52 cm, §4.2).
DEFAULT_TURN_ROOM = TurnRoom(side_m=2.2, depth_m=10.0)


@dataclass(frozen=True, slots=True)
class DeriveOptions:
    """What a boundary alone needs to become a field.

    Attributes:
        headland_width_m: headland width, measured square to the boundary.
        row_bearing_deg: the rows' bearing (clockwise from north, degrees); None: the
            guidance line's, else the longest boundary edge's.
        room: the room the robot's turns need, for a working width
            (``rowpilot.planning.route.turn_room``); None: ``DEFAULT_TURN_ROOM``.
    """

    headland_width_m: float
    row_bearing_deg: float | None = None
    room: Callable[[float], TurnRoom] | None = None

    def turn_room(self, working_width_m: float) -> TurnRoom:
        """The room the robot's turns need at a working width."""
        return DEFAULT_TURN_ROOM if self.room is None else self.room(working_width_m)


@dataclass(frozen=True, slots=True)
class OptionNames:
    """How a caller spells the derivation's options, for messages that say what to give."""

    headland_width: str
    row_bearing: str


CLI_OPTIONS = OptionNames("--headland-width M", "--row-bearing DEG")
FORM_OPTIONS = OptionNames("the form field headland_width_m", "row_bearing_deg")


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


def check_options(opts: DeriveOptions, where: Where) -> None:
    """Reject a headland width or bearing that no field can have.

    Raises:
        FieldError: at ``where``, naming the option.
    """
    w = opts.headland_width_m
    if not math.isfinite(w) or w <= 0.0:
        raise FieldError(where, f"the headland width must be a positive number of metres, not {w}")
    if w > MAX_HEADLAND_WIDTH_M:
        raise FieldError(
            where, f"the headland width is {w:g} m: at most {MAX_HEADLAND_WIDTH_M:g} m is accepted"
        )
    b = opts.row_bearing_deg
    if b is not None and not math.isfinite(b):
        raise FieldError(where, f"the row bearing must be a number of degrees, not {b}")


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


def _direction(
    outline: Polygon, guidance: list[tuple[float, float]] | None, opts: DeriveOptions
) -> tuple[np.ndarray, DirectionSource]:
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


def _main_field(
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


def _pass_line(guide: LineString | None, u: np.ndarray, lateral: float, reach: float) -> LineString:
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


def _chord(line: LineString, area: Polygon) -> LineString | None:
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
    chord = _chord(_pass_line(guide, u, lateral, reach), main)
    whole = _chord(_pass_line(guide, u, lateral, reach), outline)
    if chord is None or whole is None:
        return False
    side = _chord(_pass_line(guide, u, lateral + outward * room.side_m, reach), outline)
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


def _outer_passes(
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
            parts = _parts(_pass_line(guide, u, pos, reach), main)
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


def _cross_once(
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
        if len(_parts(_pass_line(guide, u, lo + k * width, reach), main)) > 1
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


def _trim(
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
                _extend(_pass_line(guide, u, lo + k * width, span), span).buffer(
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


def _halves(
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


def _extend(line: BaseGeometry, by: float) -> LineString:
    """A line continued straight beyond both ends along its end tangents."""
    c = np.asarray(getattr(line, "coords", []), dtype=float)
    if len(c) < 2:
        return LineString(c)
    t0 = (c[0] - c[1]) / max(float(np.hypot(*(c[0] - c[1]))), 1e-12)
    t1 = (c[-1] - c[-2]) / max(float(np.hypot(*(c[-1] - c[-2]))), 1e-12)
    return LineString([tuple(c[0] + by * t0), *map(tuple, c), tuple(c[-1] + by * t1)])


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
    u, source = _direction(outline, guidance_xy, opts)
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
    main, layout = _main_field(outline, u, opts, where, zones)
    reach = 4.0 * (outline.length + 1.0)
    guide = _extend(LineString(guidance_xy), reach) if guidance_xy else None
    lo, hi = _outer_passes(
        outline,
        main,
        guide,
        u,
        width,
        room if layout == "end headlands" else None,
        where,
    )
    if guide is not None and guidance_row is not None and guidance_row.curved:
        _cross_once(main, guide, u, lo, hi, width, where)  # cells are planned for straight rows
    main = _trim(main, guide, u, lo, hi, width)
    start_half, far_half = _halves(outline, main, u, where)

    # The rows A→B and C→D: the outer pass on the side the first turn leads away from, and the
    # next one.
    first, sign = (hi, -1.0) if settings.first_turn == "right" else (lo, 1.0)
    rows = []
    for k in range(2 if hi - lo >= width - 1e-9 else 1):
        chord = _chord(_pass_line(guide, u, first + sign * k * width, reach), main)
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
    "DEFAULT_TURN_ROOM",
    "FORM_OPTIONS",
    "MIN_DRIVABLE_PASS_M",
    "DeriveOptions",
    "OptionNames",
    "TurnRoom",
    "bearing_deg",
    "check_options",
    "complete",
    "derive_field",
    "describe",
    "outline_of",
    "rederive",
]
