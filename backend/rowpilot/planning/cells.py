"""Cells: a main field that passes cross more than once (around a no-go zone and its headland,
or a boundary concave across the rows) worked in parts, as in a boustrophedon decomposition.

The pass lines lie one working width apart across the whole field, as for any field. Where a
line crosses the main field in several segments, the segments are grouped into cells: a segment
continues the cell of the segment beside it on the previous line when the two overlap along the
rows and neither line splits or joins there. Each cell is worked as a small field of its own:
its passes in order across it, alternating direction, a U-turn in the headland between them.

The cells are taken in a greedy order from the first pass: next, the cell whose entry is
cheapest to reach — a U-turn when it begins on the line beside the last pass, at the same end;
else a transit through the headland. A transit runs out of the main field along the last pass,
along the contour ``TRANSIT_OFFSET_M`` outside the main field (in the headland ring, or in the
headland around a no-go zone) the shorter way round, and into the next pass along its line, its
corners rounded. Two passes whose contours are not the same ring (a no-go zone's headland does
not reach the field's) cannot be joined without driving over the crop: the order avoids them,
and a field that needs one is refused.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from shapely import ops
from shapely.geometry import LinearRing, LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from rowpilot.field.derive import MIN_DRIVABLE_PASS_M
from rowpilot.field.errors import FieldError
from rowpilot.field.model import Field, TurnDirection

Pt = tuple[float, float]

#: A segment shorter than this is not driven: the robot could not turn onto it and off it.
MIN_SEGMENT_M = MIN_DRIVABLE_PASS_M
#: How far outside the main field a transit runs (robot middle): the 2.80 m robot's half
#: length and a margin, inside a headland at least 10 m deep.
TRANSIT_OFFSET_M = 3.5
#: A transit comes into the next pass along its line from this far out (the paper's f).
APPROACH_M = 8.0
#: ... leaving the contour this far before the point nearest the pass.
LEAD_M = 6.0
#: Corner rounding of a transit: each corner is cut this far along its two legs.
_ROUND_M = 2.0


@dataclass(frozen=True, slots=True)
class Segment:
    """One pass line's piece inside the main field: its line number (from row 1) and its ends
    along the rows (low and high)."""

    line: int
    lo: Pt
    hi: Pt
    s_lo: float
    s_hi: float


@dataclass(frozen=True, slots=True)
class CellPass:
    """A pass of the cell plan, in driving order."""

    cell: int
    line: int
    start: Pt
    end: Pt
    turn: TurnDirection | None
    boundary: tuple[Pt, ...]
    transit: tuple[Pt, ...]


def _segments(
    field: Field, a: np.ndarray, u: np.ndarray, n: np.ndarray, count: int, width: float
) -> list[list[Segment]]:
    """Each pass line's segments inside the main field, long enough to drive, along u."""
    span = 4.0 * (field.main.length + 1.0)
    lines: list[list[Segment]] = []
    for k in range(count):
        origin = a + k * width * n
        hit = LineString([tuple(origin - span * u), tuple(origin + span * u)]).intersection(
            field.main
        )
        parts = [g for g in getattr(hit, "geoms", [hit]) if isinstance(g, LineString)]
        segs = []
        for g in parts:
            c = np.asarray(g.coords, dtype=float)
            s = (c - a) @ u
            i, j = int(np.argmin(s)), int(np.argmax(s))
            if s[j] - s[i] >= MIN_SEGMENT_M:
                segs.append(
                    Segment(
                        k,
                        (float(c[i][0]), float(c[i][1])),
                        (float(c[j][0]), float(c[j][1])),
                        float(s[i]),
                        float(s[j]),
                    )
                )
        lines.append(sorted(segs, key=lambda g: g.s_lo))
    return lines


def decompose(lines: list[list[Segment]]) -> list[list[Segment]]:
    """Group the segments of consecutive lines into cells (boustrophedon decomposition)."""
    cells: list[list[Segment]] = []
    open_: list[int] = []  # indices of the cells the previous line's segments belong to
    prev: list[Segment] = []
    for segs in lines:
        links = [
            [j for j, p in enumerate(prev) if min(g.s_hi, p.s_hi) - max(g.s_lo, p.s_lo) > 0.0]
            for g in segs
        ]
        counts = [sum(j in row for row in links) for j in range(len(prev))]
        now: list[int] = []
        for g, row in zip(segs, links, strict=True):
            if len(row) == 1 and counts[row[0]] == 1:
                c = open_[row[0]]
                cells[c].append(g)
            else:
                cells.append([g])
                c = len(cells) - 1
            now.append(c)
        open_, prev = now, segs
    return cells


def _ring_of(rings: list[LinearRing], p: Pt) -> int:
    pt = Point(p)
    return min(range(len(rings)), key=lambda i: rings[i].distance(pt))


def _arc(ring: LinearRing, p: Pt, q: Pt) -> list[Pt]:
    """The shorter way along a ring from the point nearest p to the point nearest q."""
    length = ring.length
    sp, sq = ring.project(Point(p)), ring.project(Point(q))
    fwd = (sq - sp) % length
    if fwd <= length / 2.0:
        a, b, reverse = sp, sp + fwd, False
    else:
        a, b, reverse = sq, sq + (length - fwd), True
    coords = np.asarray(ring.coords, dtype=float)[:-1]
    stations = [ring.project(Point(c)) for c in coords]
    order = sorted(range(len(coords)), key=lambda i: stations[i])
    out = [(a % length, ring.interpolate(a % length))]
    for lap in (0.0, length):
        for i in order:
            s = stations[i] + lap
            if a < s < b:
                out.append((s, Point(coords[i])))
    out.append((b, ring.interpolate(b % length)))
    out.sort(key=lambda t: t[0])
    pts = [(float(g.x), float(g.y)) for _, g in out]
    return pts[::-1] if reverse else pts


def _round(path: list[Pt]) -> list[Pt]:
    """Corners cut ``_ROUND_M`` along both legs and joined by a quadratic Bézier (the robot's
    smallest path radius is 0.65 m)."""
    if len(path) < 3:
        return path
    out = [path[0]]
    for i in range(1, len(path) - 1):
        p0, p1, p2 = (np.asarray(path[j], dtype=float) for j in (i - 1, i, i + 1))
        d0, d1 = np.hypot(*(p1 - p0)), np.hypot(*(p2 - p1))
        if d0 < 1e-6 or d1 < 1e-6:
            continue
        r = min(_ROUND_M, 0.45 * d0, 0.45 * d1)
        a = p1 + (p0 - p1) * (r / d0)
        b = p1 + (p2 - p1) * (r / d1)
        for t in np.linspace(0.0, 1.0, 7):
            q = (1 - t) ** 2 * a + 2 * (1 - t) * t * p1 + t**2 * b
            out.append((float(q[0]), float(q[1])))
    out.append(path[-1])
    return out


def _window(ring: LinearRing, p: Pt, half: float) -> tuple[Pt, ...]:
    """The boundary around a pass end: ``half`` metres of the ring either way."""
    s = ring.project(Point(p))
    length = ring.length
    pts = [ring.interpolate((s + d) % length) for d in np.linspace(-half, half, 41)]
    return tuple((float(g.x), float(g.y)) for g in pts)


def plan_cells(
    field: Field, turn: TurnDirection, count: int, a: np.ndarray, u: np.ndarray, n: np.ndarray
) -> list[CellPass]:
    """The passes of a field worked in cells, in driving order (see the module's doc).

    Args:
        field: the field; its main field may have holes.
        turn: the first turn: passes are laid out to that side of row 1 (``n`` points there).
        count: how many pass lines cross the field.
        a, u, n: row 1's start, its direction, and the unit vector to the turn side.

    Raises:
        FieldError: no segment long enough to drive, or two cells only a drive over the crop
            could join.
    """
    width = field.working_width_m
    cells = decompose(_segments(field, a, u, n, count, width))
    if not cells:
        raise FieldError(field.definition.boundary.where, "no pass crosses the main field")
    contour = field.main.buffer(TRANSIT_OFFSET_M, join_style="round")
    polys = list(getattr(contour, "geoms", [contour]))
    rings = [LinearRing(p.exterior.coords) for p in polys]
    rings += [LinearRing(r.coords) for p in polys for r in p.interiors]
    boundary_rings = [LinearRing(field.main.exterior.coords)] + [
        LinearRing(r.coords) for r in field.main.interiors
    ]

    def ends(seg: Segment, up: bool) -> tuple[Pt, Pt]:
        return (seg.lo, seg.hi) if up else (seg.hi, seg.lo)

    def transit(end: Pt, d_out: np.ndarray, start: Pt, d_in: np.ndarray) -> list[Pt] | None:
        p1 = (end[0] + TRANSIT_OFFSET_M * d_out[0], end[1] + TRANSIT_OFFSET_M * d_out[1])
        q1 = (start[0] - TRANSIT_OFFSET_M * d_in[0], start[1] - TRANSIT_OFFSET_M * d_in[1])
        i, j = _ring_of(rings, p1), _ring_of(rings, q1)
        if i != j:
            return None
        # Leave the contour before the next pass and come in along it from APPROACH_M out,
        # as the paper's turn does (e and f 6.5 m and 8 m past the boundary): the robot is on
        # the line, heading along it, when the hoe enters the main field.
        arc = _arc(rings[i], p1, q1)
        line = LineString(arc) if len(arc) > 1 else None
        if line is not None and line.length > LEAD_M:
            cut = ops.substring(line, 0.0, line.length - LEAD_M)
            arc = [(float(x), float(y)) for x, y in cut.coords]
        else:
            arc = arc[:1]
        f = (start[0] - APPROACH_M * d_in[0], start[1] - APPROACH_M * d_in[1])
        return _round([end, *arc, f, start])

    order: list[tuple[int, bool, bool]] = []  # cell, lines ascending, first pass along u
    done = {0}
    order.append((0, True, True))
    pos_end: Pt
    last_seg = cells[0][-1]
    last_up = len(cells[0]) % 2 == 1  # the last pass of cell 0 runs along u if odd
    pos_end = last_seg.hi if last_up else last_seg.lo
    transits: dict[int, list[Pt]] = {}
    while len(done) < len(cells):
        best: tuple[float, int, bool, bool, list[Pt] | None] | None = None
        d_out = u if last_up else -u
        for c, segs in enumerate(cells):
            if c in done:
                continue
            for ascending in (True, False):
                first = segs[0] if ascending else segs[-1]
                for along in (True, False):
                    start, _ = ends(first, along)
                    d_in = u if along else -u
                    adjacent = abs(first.line - last_seg.line) == 1 and along != last_up
                    near_end = math.dist(start, pos_end) < 3.0 * width + 1.0
                    if adjacent and near_end:
                        cost, path = 0.0, None
                    else:
                        path = transit(pos_end, d_out, start, d_in)
                        if path is None:
                            continue
                        cost = sum(math.dist(p, q) for p, q in itertools.pairwise(path))
                    if best is None or cost < best[0]:
                        best = (cost, c, ascending, along, path)
        if best is None:
            left = [c for c in range(len(cells)) if c not in done]
            raise FieldError(
                field.definition.boundary.where,
                f"the main field falls into {len(cells)} parts (cells) around its no-go zones "
                f"and bays, and {len(left)} of them cannot be reached from the others through "
                "the headland: give a wider --headland-width, so that a no-go zone's headland "
                "reaches the field's",
            )
        _, c, ascending, along, path = best
        if path is not None:
            transits[len(order) - 1] = path
        order.append((c, ascending, along))
        done.add(c)
        segs = cells[c] if ascending else cells[c][::-1]
        last_seg = segs[-1]
        last_up = along if len(segs) % 2 == 1 else not along
        pos_end = last_seg.hi if last_up else last_seg.lo

    out: list[CellPass] = []
    flat: list[tuple[int, Segment, bool]] = []
    for idx, (c, ascending, along) in enumerate(order):
        segs = cells[c] if ascending else cells[c][::-1]
        for i, seg in enumerate(segs):
            flat.append((idx, seg, along if i % 2 == 0 else not along))
    cell_transit = {}
    for idx in transits:  # after the last pass of the idx-th cell in the order
        last = max(i for i, (o, _, _) in enumerate(flat) if o == idx)
        cell_transit[last] = transits[idx]
    for i, (idx, seg, up) in enumerate(flat):
        start, end = ends(seg, up)
        turn_i: TurnDirection | None = None
        if i + 1 < len(flat) and i not in cell_transit:
            nxt = flat[i + 1][1]
            h = u if up else -u
            side = np.asarray(nxt.lo) - np.asarray(seg.lo)
            turn_i = "left" if float(h[0] * side[1] - h[1] * side[0]) > 0.0 else "right"
        b = boundary_rings[_ring_of(boundary_rings, end)]
        out.append(
            CellPass(
                order[idx][0],
                seg.line,
                start,
                end,
                turn_i,
                _window(b, end, 3.0 * width + 6.0),
                tuple(cell_transit.get(i, ())),
            )
        )
    return out


def cell_polygons(field: Field, passes: list[CellPass], width: float) -> dict[int, Polygon]:
    """Each cell's part of the main field: its passes' swaths, clipped to the main field."""
    swaths: dict[int, list[BaseGeometry]] = {}
    for p in passes:
        swaths.setdefault(p.cell, []).append(
            LineString([p.start, p.end]).buffer(width / 2.0 + 1e-3, cap_style="flat")
        )
    out = {}
    for c, parts in swaths.items():
        area = ops.unary_union(parts).intersection(field.main.buffer(1e-6))
        polys = [g for g in getattr(area, "geoms", [area]) if isinstance(g, Polygon)]
        out[c] = max(polys, key=lambda g: g.area)
    return out
