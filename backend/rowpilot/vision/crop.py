"""The simulated crop (issue 6): sugar beet rows as sown by hand-steered drill, deterministic
from a seed.

Rows run parallel to the surveyed row A→B, ``row_spacing_m`` apart across the whole main field,
one of them on A–B's nominal line. Each row is its nominal straight line plus a smooth lateral
wander (a sum of random-phase sinusoids of wavelengths 10–30 m, like manual steering at
sowing); the rows of one drill pass (``drill_rows`` of them) wander together, as the drill is
rigid, and the next drill pass wanders on its own. Rows stop at the main field's boundary: the
headlands carry no crop. Plants (four-true-leaf sugar beet) stand every ``plant_spacing_m``
along a row with jitter and gaps; weeds grow between the rows.

All coordinates are in the field frame (x east, y north, metres); lateral positions are positive
to the LEFT looking along A→B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

if TYPE_CHECKING:
    from rowpilot.field.model import Field

#: Kinds of plant in ``Plants.kind``.
CROP, WEED = 0, 1
#: Side of a bucket of the plants' spatial grid.
BUCKET_M = 1.0


@dataclass(frozen=True, slots=True)
class CropParams:
    """How the crop was sown and what grows on the field.

    Attributes:
        row_spacing_m: distance between rows; sugar beet at 0.5 m (paper §2.2).
        plant_spacing_m: in-row distance between plants, about 18 cm (issue 6).
        plant_jitter_along_m, plant_jitter_across_m: standard deviation of a plant's position
            along and across its row.
        missing_fraction: share of plant positions without a plant (gaps); 1 gives bare rows.
        weeds_per_m2: weed density between the rows.
        weed_row_clearance_m: weeds grow at least this far from a row's centre line.
        wander_amplitude_m: largest lateral wander of a row from its nominal line.
        wander_wavelengths_m: wavelengths of the wander's sinusoids (each varied ±15 % per
            drill pass).
        drill_rows: rows sown in one drill pass, which share their wander.
        plant_size_m: range of a crop plant's diameter (four true leaves: 6–12 cm).
        weed_size_m: range of a weed's diameter.
        seed: random seed of the layout.
    """

    row_spacing_m: float = 0.5
    plant_spacing_m: float = 0.18
    plant_jitter_along_m: float = 0.03
    plant_jitter_across_m: float = 0.008
    missing_fraction: float = 0.08
    weeds_per_m2: float = 3.0
    weed_row_clearance_m: float = 0.06
    wander_amplitude_m: float = 0.03
    wander_wavelengths_m: tuple[float, ...] = (11.0, 17.0, 29.0)
    drill_rows: int = 6
    plant_size_m: tuple[float, float] = (0.06, 0.12)
    weed_size_m: tuple[float, float] = (0.02, 0.06)
    seed: int = 0


@dataclass(frozen=True, slots=True)
class Wander:
    """A row's lateral wander: sum of sinusoids of the along-row coordinate (from A)."""

    amplitudes_m: tuple[float, ...] = ()
    wavelengths_m: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()

    def __call__(self, u: np.ndarray | float) -> np.ndarray:
        """Lateral displacement (m, positive left) at along-row coordinates ``u``."""
        u = np.asarray(u, dtype=float)
        out = np.zeros_like(u)
        for a, lam, ph in zip(self.amplitudes_m, self.wavelengths_m, self.phases_rad, strict=True):
            out += a * np.sin(2.0 * math.pi * u / lam + ph)
        return out

    def slope(self, u: np.ndarray | float) -> np.ndarray:
        """d(lateral)/du at ``u``."""
        u = np.asarray(u, dtype=float)
        out = np.zeros_like(u)
        for a, lam, ph in zip(self.amplitudes_m, self.wavelengths_m, self.phases_rad, strict=True):
            k = 2.0 * math.pi / lam
            out += a * k * np.cos(k * u + ph)
        return out


@dataclass(frozen=True, slots=True)
class CropRow:
    """One true crop row.

    Attributes:
        index: position in ``CropField.rows`` (rows ordered from right to left of A→B).
        offset_m: nominal lateral position from the surveyed row A–B (positive left).
        start, end: the nominal line's ends on the main field's boundary (field frame).
        heading_rad: nominal direction start→end, that of A→B (CCW from east).
        u_start_m: along-row coordinate of ``start``, measured from A.
        wander: the lateral wander about the nominal line.
    """

    index: int
    offset_m: float
    start: tuple[float, float]
    end: tuple[float, float]
    heading_rad: float
    u_start_m: float
    wander: Wander

    @property
    def length_m(self) -> float:
        """Length of the nominal line inside the main field."""
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    def lateral(self, s: np.ndarray | float) -> np.ndarray:
        """The row's lateral displacement (m, positive left) at arc length ``s`` from start."""
        return self.wander(self.u_start_m + np.asarray(s, dtype=float))

    def points(self, s: np.ndarray | float) -> np.ndarray:
        """True row points (N, 2) at arc lengths ``s`` from start (field frame)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        c, sn = math.cos(self.heading_rad), math.sin(self.heading_rad)
        lat = self.lateral(s)
        return np.column_stack((self.start[0] + c * s - sn * lat, self.start[1] + sn * s + c * lat))


@dataclass(frozen=True)
class Plants:
    """Plants as parallel arrays (field frame).

    Attributes:
        x, y: centre (m).
        size_m: diameter.
        orientation_rad: rotation of the leaf layout (CCW from east).
        kind: ``CROP`` (0) or ``WEED`` (1).
    """

    x: np.ndarray
    y: np.ndarray
    size_m: np.ndarray
    orientation_rad: np.ndarray
    kind: np.ndarray

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def subset(self, idx: np.ndarray) -> Plants:
        """The plants at indices (or a boolean mask) ``idx``."""
        return Plants(
            self.x[idx], self.y[idx], self.size_m[idx], self.orientation_rad[idx], self.kind[idx]
        )

    @staticmethod
    def empty() -> Plants:
        """No plants."""
        z = np.zeros(0)
        return Plants(z, z.copy(), z.copy(), z.copy(), np.zeros(0, dtype=np.uint8))


@dataclass(frozen=True)
class _Buckets:
    """A uniform grid over the plants, sorted by cell, for box queries."""

    x0: float
    y0: float
    nx: int
    ny: int
    starts: np.ndarray  # (nx * ny + 1,) first plant index of each cell

    @staticmethod
    def build(x: np.ndarray, y: np.ndarray) -> tuple[_Buckets, np.ndarray]:
        """The grid and the order that sorts the plants by cell."""
        if x.size == 0:
            return _Buckets(0.0, 0.0, 1, 1, np.zeros(2, dtype=np.int64)), np.zeros(0, np.int64)
        x0, y0 = float(x.min()), float(y.min())
        nx = int((x.max() - x0) // BUCKET_M) + 1
        ny = int((y.max() - y0) // BUCKET_M) + 1
        cell = ((y - y0) // BUCKET_M).astype(np.int64) * nx + ((x - x0) // BUCKET_M).astype(
            np.int64
        )
        order = np.argsort(cell, kind="stable")
        starts = np.searchsorted(cell[order], np.arange(nx * ny + 1))
        return _Buckets(x0, y0, nx, ny, starts), order

    def candidates(self, xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
        """Indices of the plants in the cells the box touches."""
        cx0 = max(int((xmin - self.x0) // BUCKET_M), 0)
        cx1 = min(int((xmax - self.x0) // BUCKET_M), self.nx - 1)
        cy0 = max(int((ymin - self.y0) // BUCKET_M), 0)
        cy1 = min(int((ymax - self.y0) // BUCKET_M), self.ny - 1)
        if cx0 > cx1 or cy0 > cy1:
            return np.zeros(0, dtype=np.int64)
        parts = [
            np.arange(self.starts[cy * self.nx + cx0], self.starts[cy * self.nx + cx1 + 1])
            for cy in range(cy0, cy1 + 1)
        ]
        return np.concatenate(parts)


@dataclass(frozen=True)
class CropField:
    """The true crop of a main field: rows and plants.

    Build it with :meth:`for_field` (or :meth:`bare_soil` for a field without plants).

    Attributes:
        main: the main field polygon.
        origin: the surveyed row's start A (field frame).
        heading_rad: direction A→B.
        params: how the crop was sown.
        rows: the true rows, right to left of A→B (``rows[surveyed_row]`` lies on A–B).
        surveyed_row: index of the row on A–B's nominal line.
        plants: crop plants and weeds, sorted by grid cell.
    """

    main: Polygon
    origin: tuple[float, float]
    heading_rad: float
    params: CropParams
    rows: tuple[CropRow, ...]
    surveyed_row: int
    plants: Plants
    _buckets: _Buckets = field(repr=False)

    @classmethod
    def for_field(
        cls, fld: Field, params: CropParams = CropParams(), seed: int | None = None
    ) -> CropField:
        """The crop of a field's main area; ``seed`` (default ``params.seed``) fixes it all."""
        a, b = fld.rows[0].start, fld.rows[0].end
        return cls.build(fld.main, a, b, params, seed)

    @classmethod
    def bare_soil(cls, fld: Field, params: CropParams = CropParams()) -> CropField:
        """The same rows (for truth queries) on bare soil: no plants, no weeds."""
        return cls.for_field(fld, replace(params, missing_fraction=1.0, weeds_per_m2=0.0))

    @classmethod
    def build(
        cls,
        main: Polygon,
        a: tuple[float, float],
        b: tuple[float, float],
        params: CropParams = CropParams(),
        seed: int | None = None,
    ) -> CropField:
        """The crop of a polygon with rows parallel to A→B, one of them on A–B."""
        if params.row_spacing_m <= 0.0 or params.plant_spacing_m <= 0.0:
            raise ValueError("row_spacing_m and plant_spacing_m must be positive")
        rng = np.random.default_rng(params.seed if seed is None else seed)
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        ux, uy = math.cos(heading), math.sin(heading)
        nx, ny = -uy, ux
        verts = np.asarray(main.exterior.coords, dtype=float)
        t_v = (verts[:, 0] - a[0]) * nx + (verts[:, 1] - a[1]) * ny
        u_v = (verts[:, 0] - a[0]) * ux + (verts[:, 1] - a[1]) * uy
        sp = params.row_spacing_m
        k_lo, k_hi = math.ceil(t_v.min() / sp - 1e-9), math.floor(t_v.max() / sp + 1e-9)
        reach = float(u_v.max() - u_v.min()) + 10.0
        u_lo = float(u_v.min()) - 5.0
        group_wander: dict[int, Wander] = {}
        rows: list[CropRow] = []
        surveyed = 0
        for k in range(k_lo, k_hi + 1):
            t = k * sp
            p0 = (a[0] + u_lo * ux + t * nx, a[1] + u_lo * uy + t * ny)
            line = LineString([p0, (p0[0] + reach * ux, p0[1] + reach * uy)])
            inter = line.intersection(main)
            if inter.is_empty or inter.length < 0.5:
                continue
            coords = np.asarray(shapely.get_coordinates(inter), dtype=float)
            us = (coords[:, 0] - a[0]) * ux + (coords[:, 1] - a[1]) * uy
            u0, u1 = float(us.min()), float(us.max())
            group = (k - k_lo) // max(params.drill_rows, 1)
            if group not in group_wander:
                group_wander[group] = _random_wander(rng, params)
            if k == 0:
                surveyed = len(rows)
            rows.append(
                CropRow(
                    index=len(rows),
                    offset_m=t,
                    start=(a[0] + u0 * ux + t * nx, a[1] + u0 * uy + t * ny),
                    end=(a[0] + u1 * ux + t * nx, a[1] + u1 * uy + t * ny),
                    heading_rad=heading,
                    u_start_m=u0,
                    wander=group_wander[group],
                )
            )
        plants = _sow(rows, main, (a[0], a[1]), heading, params, rng)
        buckets, order = _Buckets.build(plants.x, plants.y)
        return cls(
            main,
            (a[0], a[1]),
            heading,
            params,
            tuple(rows),
            surveyed,
            plants.subset(order),
            buckets,
        )

    # -- rows ---------------------------------------------------------------------------------

    def _along_across(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        dx, dy = x - self.origin[0], y - self.origin[1]
        return dx * c + dy * s, -dx * s + dy * c

    def row_polyline(self, k: int, step_m: float = 0.05) -> np.ndarray:
        """The true row ``k`` from start to end as an (N, 2) polyline (field frame)."""
        row = self.rows[k]
        n = max(math.ceil(row.length_m / step_m), 1)
        return row.points(np.linspace(0.0, row.length_m, n + 1))

    def nearest_rows(
        self, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`nearest_row`: arrays of row index, signed lateral, row heading.

        Rows are taken as extended beyond their ends; with no rows the index is -1 and the
        lateral and heading NaN.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u, t = self._along_across(x, y)
        if not self.rows:
            nan = np.full(u.shape, np.nan)
            return np.full(u.shape, -1, dtype=np.int64), nan, nan.copy()
        best_k, best_lat = _nearest(self.rows, u, t)
        heading = self.heading_rad + np.arctan(self._slope_of(best_k, u))
        return best_k, best_lat, heading

    def _slope_of(self, k: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.zeros(np.broadcast(k, u).shape)
        for idx in np.unique(k):
            sel = k == idx
            out[sel] = self.rows[int(idx)].wander.slope(np.broadcast_to(u, out.shape)[sel])
        return out

    def nearest_row(self, x: float, y: float) -> tuple[int, float, float]:
        """The true row nearest a point.

        Returns:
            (index into ``rows``, signed lateral distance in m — positive when the row lies to
            the LEFT of the point looking along the row direction A→B —, the row's heading at
            that point in rad, CCW from east). Rows are taken as extended beyond their ends.
        """
        k, lat, heading = self.nearest_rows(np.array([x]), np.array([y]))
        return int(k[0]), float(lat[0]), float(heading[0])

    def true_row_lateral(self, k: int, x: float, y: float) -> float:
        """Signed lateral distance (m) from a point to row ``k`` (positive: row to the left)."""
        u, t = self._along_across(np.array([x]), np.array([y]))
        row = self.rows[k]
        return float(row.offset_m + row.wander(u)[0] - t[0])

    def row_u(self, x: float, y: float) -> float:
        """Along-row coordinate of a point, measured from A along A→B."""
        u, _ = self._along_across(np.array([x]), np.array([y]))
        return float(u[0])

    # -- plants -------------------------------------------------------------------------------

    def indices_in_box(self, xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
        """Indices into ``plants`` of the plants whose centre lies in the box."""
        idx = self._buckets.candidates(xmin, ymin, xmax, ymax)
        p = self.plants
        px, py = p.x[idx], p.y[idx]
        return idx[(px >= xmin) & (px <= xmax) & (py >= ymin) & (py <= ymax)]

    def plants_in_box(self, xmin: float, ymin: float, xmax: float, ymax: float) -> Plants:
        """The plants whose centre lies in the box (field frame)."""
        return self.plants.subset(self.indices_in_box(xmin, ymin, xmax, ymax))


def _nearest(
    rows: tuple[CropRow, ...] | list[CropRow], u: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest true row and its signed lateral (row minus point, + left)."""
    offsets = np.array([r.offset_m for r in rows])
    base = np.searchsorted(offsets, t)
    best_k = np.zeros(u.shape, dtype=np.int64)
    best_lat = np.full(u.shape, np.inf)
    for d in (-2, -1, 0, 1):
        k = np.clip(base + d, 0, len(rows) - 1)
        pos = offsets[k].copy()
        for idx in np.unique(k):
            sel = k == idx
            pos[sel] += rows[int(idx)].wander(u[sel])
        lat = pos - t
        better = np.abs(lat) < np.abs(best_lat)
        best_k = np.where(better, k, best_k)
        best_lat = np.where(better, lat, best_lat)
    return best_k, best_lat


def _random_wander(rng: np.random.Generator, params: CropParams) -> Wander:
    lams = tuple(float(lam * rng.uniform(0.85, 1.15)) for lam in params.wander_wavelengths_m)
    weights = rng.uniform(0.5, 1.0, len(lams))
    amps = tuple(float(w) for w in params.wander_amplitude_m * weights / max(weights.sum(), 1e-12))
    phases = tuple(float(p) for p in rng.uniform(0.0, 2.0 * math.pi, len(lams)))
    return Wander(amps, lams, phases)


def _sow(
    rows: list[CropRow],
    main: Polygon,
    a: tuple[float, float],
    heading: float,
    params: CropParams,
    rng: np.random.Generator,
) -> Plants:
    """Crop plants along every row and weeds between them, inside the main field."""
    xs, ys, kinds = [], [], []
    c, s = math.cos(heading), math.sin(heading)
    for row in rows:
        n = int(row.length_m / params.plant_spacing_m) + 1
        s_nom = rng.uniform(0.0, params.plant_spacing_m) + params.plant_spacing_m * np.arange(n)
        ja = np.clip(rng.normal(0.0, 1.0, n), -2.5, 2.5) * params.plant_jitter_along_m
        jc = np.clip(rng.normal(0.0, 1.0, n), -2.5, 2.5) * params.plant_jitter_across_m
        keep = rng.uniform(0.0, 1.0, n) >= params.missing_fraction
        sa = (s_nom + ja)[keep]
        lat = row.lateral(sa) + jc[keep]
        xs.append(row.start[0] + c * sa - s * lat)
        ys.append(row.start[1] + s * sa + c * lat)
        kinds.append(np.full(sa.shape, CROP, dtype=np.uint8))
    x0, y0, x1, y1 = main.bounds
    n_weeds = int(rng.poisson(max(params.weeds_per_m2, 0.0) * (x1 - x0) * (y1 - y0)))
    wx, wy = rng.uniform(x0, x1, n_weeds), rng.uniform(y0, y1, n_weeds)
    if rows and n_weeds:
        dx, dy = wx - a[0], wy - a[1]
        u, t = dx * c + dy * s, -dx * s + dy * c
        _, lat = _nearest(rows, u, t)
        dist = np.abs(lat)
        clear = dist >= params.weed_row_clearance_m
        wx, wy = wx[clear], wy[clear]
    xs.append(wx)
    ys.append(wy)
    kinds.append(np.full(wx.shape, WEED, dtype=np.uint8))
    x = np.concatenate(xs) if xs else np.zeros(0)
    y = np.concatenate(ys) if ys else np.zeros(0)
    kind = np.concatenate(kinds) if kinds else np.zeros(0, dtype=np.uint8)
    inside = shapely.contains_xy(main, x, y)
    x, y, kind = x[inside], y[inside], kind[inside]
    lo, hi = params.plant_size_m
    wlo, whi = params.weed_size_m
    size = np.where(kind == CROP, rng.uniform(lo, hi, x.shape), rng.uniform(wlo, whi, x.shape))
    orient = rng.uniform(0.0, 2.0 * math.pi, x.shape)
    return Plants(x, y, size, orient, kind)
