"""The crop-row map: the row positions of one pass (FollowRow's c1 and c2, §3.5) fused into one
line per row.

Each position carries the GNSS errors of the moment its image was taken: about 1.5 cm of
position and 0.3° of heading over the 2.7 m (c2) to 5.1 m (c1) lever arm from the antenna, about
2–3 cm in all. Along a row every 10 cm stretch is seen in several images a few seconds apart. A
robust local linear fit over a 2 m window along the row averages those errors down (to about
1.5 cm RMS on the example field). It keeps the row's own wander, whose wavelengths are ten metres
and more, and the Huber weights keep a misdetected image from pulling the line.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class RowMapParams:
    """How a row's positions are fused.

    Attributes:
        window_m: length of the local fit along the row.
        step_m: spacing of the fused line's vertices.
        min_points: fewest positions in a window for a vertex there.
        min_span_m: the window's positions must spread at least this far along the row (no
            vertex from a cluster at one end).
        huber_m: residuals beyond this are down-weighted (Huber).
        iterations: reweighting passes of the robust fit.
    """

    window_m: float = 2.0
    step_m: float = 0.1
    min_points: int = 4
    min_span_m: float = 0.3
    huber_m: float = 0.02
    iterations: int = 3


def row_axis(
    x: FloatArray, y: FloatArray, t: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """The centre and unit direction of a row's positions (their principal axis), pointing the
    way the row was driven when times are given."""
    xy = np.column_stack([x, y])
    centre = xy.mean(axis=0)
    if len(xy) < 2:
        return centre, np.array([1.0, 0.0])
    axis = np.linalg.svd(xy - centre, full_matrices=False)[2][0]
    if t is not None and float(np.dot((xy - centre) @ axis, t - t.mean())) < 0.0:
        axis = -axis
    return centre, axis


def fuse_row(
    x: Sequence[float] | FloatArray,
    y: Sequence[float] | FloatArray,
    t: Sequence[float] | FloatArray | None = None,
    params: RowMapParams | None = None,
) -> FloatArray:
    """One row's mapped positions (field frame) fused into a line.

    Args:
        x, y: the positions (m).
        t: their times, to orient the line the way it was driven (optional).
        params: the fit.

    Returns:
        The fused line's vertices, shape (M, 2), in order along the row; empty (0, 2) when
        there are too few positions.
    """
    p = params or RowMapParams()
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(xa) & np.isfinite(ya)
    xa, ya = xa[ok], ya[ok]
    ta = None if t is None else np.asarray(t, dtype=float)[ok]
    if len(xa) < p.min_points:
        return np.zeros((0, 2))
    centre, axis = row_axis(xa, ya, ta)
    normal = np.array([-axis[1], axis[0]])
    rel = np.column_stack([xa, ya]) - centre
    u, v = rel @ axis, rel @ normal
    order = np.argsort(u, kind="stable")
    u, v = u[order], v[order]
    half = p.window_m / 2.0
    grid = np.arange(u[0], u[-1] + 1e-9, p.step_m)
    lo = np.searchsorted(u, grid - half, side="left")
    hi = np.searchsorted(u, grid + half, side="right")
    out = []
    for g, a, b in zip(grid, lo, hi, strict=True):
        if b - a < p.min_points:
            continue
        uu, vv = u[a:b] - g, v[a:b]
        if uu[-1] - uu[0] < p.min_span_m:
            continue
        w = np.ones(len(uu))
        level = 0.0
        for _ in range(p.iterations):
            sw, su, sv = w.sum(), (w * uu).sum(), (w * vv).sum()
            suu, suv = (w * uu * uu).sum(), (w * uu * vv).sum()
            det = sw * suu - su * su
            if det <= 1e-12:
                level, slope = sv / sw, 0.0
            else:
                level = (suu * sv - su * suv) / det
                slope = (sw * suv - su * sv) / det
            r = np.abs(vv - (level + slope * uu))
            w = np.where(r <= p.huber_m, 1.0, p.huber_m / np.maximum(r, 1e-12))
        out.append(centre + g * axis + level * normal)
    return np.array(out) if out else np.zeros((0, 2))


_A = 6378137.0
_E2 = 6.69437999014e-3  # WGS84 first eccentricity squared


def near_wgs84(
    px: FloatArray,
    py: FloatArray,
    x: FloatArray,
    y: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """WGS84 of points ``(px, py)`` (field frame) that lie within centimetres of positions
    known in both frames: each from its nearest known position, offset on the ellipsoid's radii
    of curvature there (the field frame is north-aligned at the field, so over a few centimetres
    this is exact to well under a millimetre).

    Returns:
        Latitudes and longitudes (degrees); NaN where no known position has WGS84.
    """
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(lat) & np.isfinite(lon)
    if not ok.any() or len(px) == 0:
        nan = np.full(len(px), np.nan)
        return nan, nan.copy()
    kx, ky, klat, klon = x[ok], y[ok], lat[ok], lon[ok]
    d2 = (px[:, None] - kx[None, :]) ** 2 + (py[:, None] - ky[None, :]) ** 2
    i = np.argmin(d2, axis=1)
    phi = np.radians(klat[i])
    s2 = np.sin(phi) ** 2
    n = _A / np.sqrt(1.0 - _E2 * s2)  # prime vertical radius
    m = _A * (1.0 - _E2) / (1.0 - _E2 * s2) ** 1.5  # meridian radius
    out_lat = klat[i] + np.degrees((py - ky[i]) / m)
    out_lon = klon[i] + np.degrees((px - kx[i]) / (n * np.cos(phi)))
    return out_lat, out_lon
