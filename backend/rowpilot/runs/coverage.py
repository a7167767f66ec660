"""What was really weeded: the hoe's swath over a run, against the planned passes.

The hoe works while it is down (the hitch within ``vehicle.hitch.HITCH_DOWN_TOLERANCE_M`` of
its lowest height): from one sample to the next its bar — the working width across the robot
at the hoe — sweeps a strip, and a run of working samples sweeps one polygon. The **target** is
the planned passes' strips (each pass's path, widened by half the working width either side
with flat ends, inside the main field); the **worked** area is the union of the swept polygons
inside the target; **overlap** what was swept more than once; **gaps** the unworked parts of
the target wider than :data:`GAP_MIN_WIDTH_M` (an opening by half that width drops the slivers
between two passes that the tracking error leaves, narrower than any weed a hoe would miss).
A gap is what the hoe left behind it: of a run that has not yet finished (or was stopped, or is
interrupted), only the passes it went past and the part of its last pass up to the hoe count;
the rest of the target is *remaining*, not missed (:func:`reach`). Over several runs of a field
the worked areas are united and a part of the target is missed where any run went past it.

Pure: numbers in (positions in the field frame, metres), areas and polygons out; ``to_json``
writes the polygons as GeoJSON in WGS84 through the field's frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Point, Polygon, mapping
from shapely.geometry.base import BaseGeometry
from shapely.ops import substring

from rowpilot.geometry import FieldFrame
from rowpilot.vehicle.hitch import HITCH_DOWN_TOLERANCE_M
from rowpilot.vehicle.params import VehicleParams

#: Unworked strips of the target narrower than this are not gaps.
GAP_MIN_WIDTH_M = 0.05
#: A break of more than this between two samples ends a swept polygon (a pause of the recorder,
#: a kill): nothing is assumed worked across it.
MAX_SAMPLE_GAP_S = 1.0
#: Samples without a position but with the hoe down (a fix lost for a moment) are bridged, the
#: hoe worked on the straight between the positions either side, if these lie at most this far
#: apart; farther, nothing is assumed worked across.
BRIDGE_MAX_M = 1.0
#: A swept polygon is one forward sweep of the bar: the hoe going back along its heading by more
#: than this (a robot backing up, or put elsewhere with the hoe down) begins a new one. One
#: polygon turning back over itself would cancel the strip it covers twice.
BACK_TOLERANCE_M = 0.02
#: Two located samples this far apart (within ``MAX_SAMPLE_GAP_S``) tell of a robot put
#: elsewhere, not driven: nothing is assumed worked across.
JUMP_MAX_M = 2.0


@dataclass(frozen=True, slots=True)
class Hoe:
    """The hoe on the robot.

    Attributes:
        width_m: its working width across the robot (the distance between passes).
        x_m, y_m: its middle in the vehicle frame (x forward, y left).
        down_below_m: the hitch height under which it works.
    """

    width_m: float
    x_m: float
    y_m: float
    down_below_m: float

    def at(self, x: float, y: float, heading: float) -> tuple[float, float]:
        """The hoe's middle in the field frame with the robot middle at ``(x, y, heading)``."""
        c, s = math.cos(heading), math.sin(heading)
        return x + c * self.x_m - s * self.y_m, y + s * self.x_m + c * self.y_m

    @classmethod
    def of(cls, vehicle: VehicleParams, width_m: float) -> Hoe:
        """The platform's hoe (its place and hitch) working ``width_m``."""
        return cls(
            width_m, vehicle.hoe_x_m, vehicle.hoe_y_m, vehicle.hitch_min_m + HITCH_DOWN_TOLERANCE_M
        )


@dataclass(frozen=True, slots=True)
class Track:
    """A run's poses, one per control tick (the field frame; nan without a position).

    Attributes:
        t: time of each sample (s).
        x, y, heading: the robot middle's pose.
        hitch_m: the measured hitch height (nan if unknown: not working).
        pass_index: the mission's pass at each sample (None: not known, every pass counts as
            gone past).
        fixed: whether each sample's position was RTK fixed (None: all were); one that was not
            (a float fix scatters by decimetres) counts as no position, the hoe down bridged.
    """

    t: Sequence[float]
    x: Sequence[float]
    y: Sequence[float]
    heading: Sequence[float]
    hitch_m: Sequence[float]
    pass_index: Sequence[int] | None = None
    fixed: Sequence[bool] | None = None


@dataclass(frozen=True)
class Coverage:
    """A run's worked area against its target.

    Attributes:
        target: the planned passes' strips inside the main field (their union).
        pass_targets: each planned pass's strip, in driving order.
        worked: what the hoe swept inside the target.
        gaps: the unworked parts of the target wider than ``GAP_MIN_WIDTH_M``.
        overlap_m2: area swept more than once.
        swept_m2: all that the hoe swept, inside the target or not.
    """

    target: BaseGeometry
    pass_targets: tuple[BaseGeometry, ...]
    worked: BaseGeometry
    gaps: tuple[Polygon, ...]
    overlap_m2: float
    swept_m2: float

    @property
    def target_area_m2(self) -> float:
        """Area of the target."""
        return float(self.target.area)

    @property
    def worked_area_m2(self) -> float:
        """Area worked inside the target."""
        return float(self.worked.area)

    @property
    def fraction(self) -> float:
        """Worked part of the target (0 for an empty target)."""
        a = self.target_area_m2
        return self.worked_area_m2 / a if a > 0.0 else 0.0

    def pass_fractions(self) -> list[float]:
        """The worked part of each planned pass's strip."""
        return [
            float(p.intersection(self.worked).area / p.area) if p.area > 0.0 else 0.0
            for p in self.pass_targets
        ]

    def to_json(self, frame: FieldFrame) -> dict[str, object]:
        """The figures, the gaps and the worked area, polygons as GeoJSON in WGS84."""
        passes = [
            {
                "index": k,
                "fraction": round(f, 6),
                "target_area_m2": round(float(p.area), 4),
                "worked_area_m2": round(float(p.intersection(self.worked).area), 4),
            }
            for k, (p, f) in enumerate(zip(self.pass_targets, self.pass_fractions(), strict=True))
        ]
        gaps = [
            _feature(
                frame, g, {"area_m2": round(float(g.area), 4), "width_m": round(width_of(g), 4)}
            )
            for g in self.gaps
        ]
        return {
            "target_area_m2": round(self.target_area_m2, 4),
            "worked_area_m2": round(self.worked_area_m2, 4),
            "fraction": round(self.fraction, 6),
            "overlap_m2": round(self.overlap_m2, 4),
            "swept_area_m2": round(self.swept_m2, 4),
            "passes": passes,
            "gaps": {"type": "FeatureCollection", "features": gaps},
            "worked": {
                "type": "FeatureCollection",
                "features": [
                    _feature(frame, self.worked, {"area_m2": round(self.worked_area_m2, 4)})
                ]
                if not self.worked.is_empty
                else [],
            },
        }


def pass_strip(points: Sequence[tuple[float, float]], width_m: float) -> Polygon:
    """A pass's strip: its path widened by half the working width either side, flat ends."""
    return LineString(points).buffer(width_m / 2.0, cap_style="flat", join_style="mitre")


def swept(track: Track, hoe: Hoe, max_gap_s: float = MAX_SAMPLE_GAP_S) -> list[BaseGeometry]:
    """The polygons the hoe's bar swept, one per run of consecutive working samples."""
    out: list[BaseGeometry] = []
    left: list[tuple[float, float]] = []
    right: list[tuple[float, float]] = []
    half = hoe.width_m / 2.0
    last_t = -math.inf
    last_hoe = (math.nan, math.nan)
    blind = False  # samples with the hoe down and no position since the last located one

    def close() -> None:
        if len(left) >= 2:
            ring = [*left, *reversed(right)]
            out.append(shapely.make_valid(Polygon(ring)))
        left.clear()
        right.clear()

    fixed = track.fixed if track.fixed is not None else [True] * len(track.t)
    for t, x, y, h, hitch, good in zip(
        track.t, track.x, track.y, track.heading, track.hitch_m, fixed, strict=True
    ):
        down = math.isfinite(hitch) and hitch <= hoe.down_below_m
        if t - last_t > max_gap_s or not down:
            close()
            blind = False
        last_t = t
        if not down:
            continue
        if not (good and math.isfinite(x) and math.isfinite(y) and math.isfinite(h)):
            blind = True
            continue
        hx, hy = hoe.at(x, y, h)
        c, s = math.cos(h), math.sin(h)
        step = math.dist(last_hoe, (hx, hy)) if left else 0.0
        back = (hx - last_hoe[0]) * c + (hy - last_hoe[1]) * s < -BACK_TOLERANCE_M
        if left and (back or step > (BRIDGE_MAX_M if blind else JUMP_MAX_M)):
            close()
        blind = False
        left.append((hx - s * half, hy + c * half))
        right.append((hx + s * half, hy - c * half))
        last_hoe = (hx, hy)
    close()
    return out


def reach(
    pass_paths: Sequence[Sequence[tuple[float, float]]], track: Track, hoe: Hoe
) -> list[float]:
    """How far along each pass a run went (m; ``inf``: all of it): the passes before the one
    it was on last all of it, that one up to the furthest the hoe came along it, those after
    none. Without pass indices every pass counts as gone past."""
    n = len(pass_paths)
    if track.pass_index is None:
        return [math.inf] * n
    last = max((k for k in track.pass_index if 0 <= k < n), default=-1)
    out = [math.inf if k < last else 0.0 for k in range(n)]
    if last >= 0:
        line = LineString(pass_paths[last])
        far = 0.0
        for x, y, h, k in zip(track.x, track.y, track.heading, track.pass_index, strict=True):
            if k == last and math.isfinite(x) and math.isfinite(y) and math.isfinite(h):
                far = max(far, float(line.project(Point(hoe.at(x, y, h)))))
        out[last] = math.inf if far >= line.length - 1e-6 else far
    return out


def went_past(
    pass_paths: Sequence[Sequence[tuple[float, float]]], main: Polygon, track: Track, hoe: Hoe
) -> BaseGeometry:
    """The part of the passes' strips (in the run's driving order) that a run went past."""
    passed = [
        pass_strip(path, hoe.width_m) if far == math.inf else _strip_to(path, far, hoe.width_m)
        for path, far in zip(pass_paths, reach(pass_paths, track, hoe), strict=True)
        if far > 0.0
    ]
    return shapely.union_all(passed).intersection(main) if passed else Polygon()


def coverage(
    pass_paths: Sequence[Sequence[tuple[float, float]]],
    main: Polygon,
    track: Track,
    hoe: Hoe,
) -> Coverage:
    """A run's coverage of its planned passes (their paths in driving order) in the main
    field, from the poses it drove and the hitch's height."""
    return field_coverage(pass_paths, main, [(track, pass_paths)], hoe)


def field_coverage(
    pass_paths: Sequence[Sequence[tuple[float, float]]],
    main: Polygon,
    runs: Sequence[tuple[Track, Sequence[Sequence[tuple[float, float]]]]],
    hoe: Hoe,
) -> Coverage:
    """The coverage of a field's planned passes by several runs, each its track and its own
    passes in its driving order (what its pass indices count)."""
    targets = tuple(pass_strip(p, hoe.width_m).intersection(main) for p in pass_paths)
    target = shapely.union_all(targets) if targets else Polygon()
    pieces = [piece for track, _ in runs for piece in swept(track, hoe)]
    union = shapely.union_all(pieces) if pieces else Polygon()
    swept_m2 = float(sum(p.area for p in pieces))
    worked = union.intersection(target)
    # What was swept twice: the pieces' areas beyond their union (a piece does not overlap
    # itself: make_valid keeps one layer of a bar that turns back over its own strip).
    overlap = max(0.0, swept_m2 - float(union.area))
    behind = [went_past(paths, main, track, hoe) for track, paths in runs]
    missed = shapely.union_all(behind).intersection(target).difference(union)
    opened = missed.buffer(-GAP_MIN_WIDTH_M / 2.0).buffer(GAP_MIN_WIDTH_M / 2.0, join_style="mitre")
    gaps = tuple(g for g in _polygons(opened.intersection(missed)) if g.area > 1e-6)
    return Coverage(target, targets, worked, gaps, overlap, swept_m2)


#: Along a pass, a cross-section of its strip counts as worked when this share of it is.
WORKED_SHARE = 0.9


def worked_from_start_m(
    path: Sequence[tuple[float, float]],
    target: BaseGeometry,
    worked: BaseGeometry,
    width_m: float,
    step_m: float = 0.1,
) -> float:
    """How far from its start a pass (its path, its strip ``target``) is worked without a
    break, by cross-sections of the strip every ``step_m``, then to a centimetre between the
    last worked and the first that is not (less than :data:`WORKED_SHARE` of it worked): 0,
    its start is not worked; its length, all of it."""
    line = LineString(path)
    length = float(line.length)

    def worked_at(station: float) -> bool:
        p = line.interpolate(station)
        q = line.interpolate(max(0.0, station - 0.01))
        r = line.interpolate(min(length, station + 0.01))
        hx, hy = r.x - q.x, r.y - q.y
        norm = math.hypot(hx, hy) or 1.0
        nx, ny = -hy / norm * width_m / 2.0, hx / norm * width_m / 2.0
        cross = LineString([(p.x - nx, p.y - ny), (p.x + nx, p.y + ny)]).intersection(target)
        return cross.length <= 1e-6 or cross.intersection(worked).length >= (
            WORKED_SHARE * cross.length
        )

    s = 0.0
    while s < length:
        station = min(s + step_m, length)
        if not worked_at(station):
            lo, hi = s, station  # worked at lo (or the start), not at hi
            while hi - lo > 0.01:
                mid = (lo + hi) / 2.0
                lo, hi = (mid, hi) if worked_at(mid) else (lo, mid)
            return lo if s > 0.0 or worked_at(0.0) else 0.0
        s = station
    return length


def _strip_to(points: Sequence[tuple[float, float]], along_m: float, width_m: float) -> Polygon:
    """A pass's strip from its start up to ``along_m`` along it."""
    part = substring(LineString(points), 0.0, along_m)
    if not isinstance(part, LineString) or part.length <= 0.0:
        return Polygon()
    return pass_strip(list(part.coords), width_m)


def coverage_json(
    pass_paths: Sequence[Sequence[tuple[float, float]]],
    main: Polygon,
    frame: FieldFrame,
    hoe: Hoe,
    measured: Track,
    truth: Track | None = None,
) -> dict[str, object]:
    """The coverage from the measured poses as JSON, with the figures from the true poses
    under ``true`` (None: no truth)."""
    out = coverage(pass_paths, main, measured, hoe).to_json(frame)
    if truth is not None:
        t = coverage(pass_paths, main, truth, hoe).to_json(frame)
        keys = ("target_area_m2", "worked_area_m2", "fraction", "overlap_m2", "passes", "gaps")
        out["true"] = {k: t[k] for k in keys}
    return out


def width_of(poly: Polygon) -> float:
    """A polygon's narrow side: its minimum rotated rectangle's shorter side."""
    rect = poly.minimum_rotated_rectangle
    if not isinstance(rect, Polygon):
        return 0.0
    xs, ys = rect.exterior.coords.xy
    a = math.dist((xs[0], ys[0]), (xs[1], ys[1]))
    b = math.dist((xs[1], ys[1]), (xs[2], ys[2]))
    return min(a, b)


def _polygons(geom: BaseGeometry) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for part in getattr(geom, "geoms", ()) for g in _polygons(part)]


def _feature(frame: FieldFrame, geom: BaseGeometry, props: dict[str, object]) -> dict[str, object]:
    """A GeoJSON Feature of a field-frame geometry in WGS84 (lon, lat)."""

    def to_wgs84(xy: np.ndarray) -> np.ndarray:
        lat, lon = frame.to_wgs84(xy[:, 0], xy[:, 1])
        return np.column_stack((lon, lat))

    return {
        "type": "Feature",
        "properties": {k: v for k, v in props.items() if v is not None},
        "geometry": mapping(shapely.transform(geom, to_wgs84)),
    }


__all__ = [
    "GAP_MIN_WIDTH_M",
    "HITCH_DOWN_TOLERANCE_M",
    "Coverage",
    "Hoe",
    "Track",
    "coverage",
    "coverage_json",
    "field_coverage",
    "pass_strip",
    "reach",
    "swept",
    "went_past",
    "width_of",
]
