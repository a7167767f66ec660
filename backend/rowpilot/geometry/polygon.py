"""Point-in-polygon by ray crossing (paper §3.6, after Burrough & McDonnell 1998), for the hot
checks of the reactive layer: plain floats, no object per point."""

from __future__ import annotations

from collections.abc import Sequence

Ring = Sequence[tuple[float, float]]


def point_in_ring(x: float, y: float, ring: Ring) -> bool:
    """Whether (x, y) lies inside a closed ring (closing vertex implicit); points exactly on an
    edge may count either way."""
    inside = False
    n = len(ring)
    x1, y1 = ring[n - 1]
    for i in range(n):
        x2, y2 = ring[i]
        if (y1 > y) != (y2 > y):
            cross_x = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < cross_x:
                inside = not inside
        x1, y1 = x2, y2
    return inside


def all_inside(points: Sequence[tuple[float, float]], rings: Sequence[Ring]) -> bool:
    """Whether every point lies inside at least one of the rings."""
    return all(any(point_in_ring(px, py, r) for r in rings) for px, py in points)


def first_outside(
    points: Sequence[tuple[float, float]], rings: Sequence[Ring]
) -> tuple[float, float] | None:
    """The first point inside none of the rings, or None."""
    for px, py in points:
        if not any(point_in_ring(px, py, r) for r in rings):
            return (px, py)
    return None


def distance_to_ring(x: float, y: float, ring: Ring) -> float:
    """Distance from (x, y) to the nearest edge of a closed ring."""
    best = float("inf")
    n = len(ring)
    x1, y1 = ring[n - 1]
    for i in range(n):
        x2, y2 = ring[i]
        dx, dy = x2 - x1, y2 - y1
        len2 = dx * dx + dy * dy
        t = 0.0 if len2 == 0.0 else max(0.0, min(1.0, ((x - x1) * dx + (y - y1) * dy) / len2))
        ex, ey = x1 + t * dx - x, y1 + t * dy - y
        d2 = ex * ex + ey * ey
        if d2 < best:
            best = d2
        x1, y1 = x2, y2
    return best**0.5


def inside_with_hysteresis(
    points: Sequence[tuple[float, float]], ring: Ring, previous: bool, band_m: float
) -> bool:
    """Whether all points are inside the ring, with a hysteresis band along the boundary.

    False as soon as a point lies outside by at least ``band_m``; True when every point lies
    inside by at least ``band_m``; otherwise (a point within the band) the previous state holds,
    so position noise at the boundary cannot make the answer flicker.
    """
    clear = True
    for px, py in points:
        far = distance_to_ring(px, py, ring) >= band_m
        if not point_in_ring(px, py, ring):
            if far:
                return False
            clear = False
        elif not far:
            clear = False
    return True if clear else previous
