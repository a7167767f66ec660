"""WGS84 <-> local metric field frame (paper §3.1).

The field frame is a transverse Mercator projection centred on the field, so grid north equals
true north at the field and the scale error over a few kilometres is far below a millimetre.
As in the paper, the origin is then moved to the minimum corner of the surveyed boundaries:
x east, y north, metres.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from pyproj import CRS, Transformer

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS84 position in decimal degrees."""

    lat: float
    lon: float


def wrap_lon(lon_deg: float) -> float:
    """Wrap a longitude to [-180, 180)."""
    return (lon_deg + 180.0) % 360.0 - 180.0


def _circular_mean_deg(values: Iterable[float]) -> float:
    angles = np.radians(np.fromiter(values, dtype=float))
    return math.degrees(math.atan2(np.sin(angles).mean(), np.cos(angles).mean()))


@functools.lru_cache(maxsize=64)
def _transformers(
    lat0_deg: float, lon0_deg: float, thread_id: int
) -> tuple[Transformer, Transformer]:
    """Forward and inverse transformers of a centred tmerc (cached: building one costs ~5 ms)."""
    crs = CRS.from_proj4(
        f"+proj=tmerc +lat_0={lat0_deg!r} +lon_0={lon0_deg!r} +k=1 "
        "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
    )
    geo = CRS.from_epsg(4326)
    return (
        Transformer.from_crs(geo, crs, always_xy=True),
        Transformer.from_crs(crs, geo, always_xy=True),
    )


@dataclass(frozen=True)
class FieldFrame:
    """A local tangent transverse Mercator frame with its origin at the field's minimum corner.

    Attributes:
        lat0_deg: latitude of the projection centre.
        lon0_deg: central meridian.
        x0_m: easting of the field origin in the projection (subtracted from projected x).
        y0_m: northing of the field origin in the projection.
    """

    lat0_deg: float
    lon0_deg: float
    x0_m: float = 0.0
    y0_m: float = 0.0

    def _pair(self) -> tuple[Transformer, Transformer]:
        # pyproj transformers are not shared between threads: one pair per thread.
        return _transformers(self.lat0_deg, self.lon0_deg, threading.get_ident())

    @classmethod
    def around(cls, points: Iterable[GeoPoint]) -> FieldFrame:
        """The frame centred on ``points`` with its origin at their minimum x and y."""
        pts = list(points)
        if not pts:
            raise ValueError("a field frame needs at least one point")
        lat0 = float(np.mean([p.lat for p in pts]))
        lon0 = _circular_mean_deg(p.lon for p in pts)
        centred = cls(lat0, lon0)
        xs, ys = centred.to_local([p.lat for p in pts], [p.lon for p in pts])
        return cls(lat0, lon0, float(xs.min()), float(ys.min()))

    def to_local(
        self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """WGS84 degrees to field-frame metres (vectorised)."""
        lon = np.asarray(lon_deg, dtype=float)
        lat = np.asarray(lat_deg, dtype=float)
        # Centre the longitudes on the central meridian so fields across the antimeridian work.
        lon = self.lon0_deg + ((lon - self.lon0_deg + 180.0) % 360.0 - 180.0)
        x, y = self._pair()[0].transform(lon, lat)
        return np.asarray(x, dtype=float) - self.x0_m, np.asarray(y, dtype=float) - self.y0_m

    def to_wgs84(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Field-frame metres to WGS84 (lat, lon) degrees, longitude wrapped to [-180, 180)."""
        x = np.asarray(x_m, dtype=float) + self.x0_m
        y = np.asarray(y_m, dtype=float) + self.y0_m
        lon, lat = self._pair()[1].transform(x, y)
        lon = (np.asarray(lon, dtype=float) + 180.0) % 360.0 - 180.0
        return np.asarray(lat, dtype=float), lon

    def point_to_local(self, p: GeoPoint) -> tuple[float, float]:
        """One WGS84 point to field-frame metres (scalar fast path, no arrays)."""
        lon = self.lon0_deg + ((p.lon - self.lon0_deg + 180.0) % 360.0 - 180.0)
        x, y = self._pair()[0].transform(lon, p.lat)
        return x - self.x0_m, y - self.y0_m

    def point_to_wgs84(self, x_m: float, y_m: float) -> GeoPoint:
        """One field-frame point to WGS84 (scalar fast path, no arrays)."""
        lon, lat = self._pair()[1].transform(x_m + self.x0_m, y_m + self.y0_m)
        return GeoPoint(lat, (lon + 180.0) % 360.0 - 180.0)
