"""Crop row detection in one image of the row camera (issue 6; paper §3.5, after Bakker et al.
2008): εδ_img, εθ_img, the processing time Δt and a confidence.

The method, in the ground plane:

1. The image is warped once to a bird's-eye grid on flat ground (the camera's homography,
   precomputed per camera): 1 cm across the rows, 2 cm along them, from the image border nearest
   the robot to the far border, ``half_width_m`` each side of the camera's centre line.
2. Vegetation: normalised excess green (2G − R − B)/(R + G + B + k), which shadows and uneven
   light leave almost unchanged, thresholded with Otsu over the visible cells. Bare soil, where
   Otsu would split noise, is refused by a floor on the threshold, a contrast test between the
   two classes and a minimum vegetation fraction; where the fixed floor leaves too little
   vegetation or contrast, a lower floor and contrast measured against this image's soil (its
   median excess green and the spread about it, the soil being most of the ground), so that
   seedlings that barely stand out from their soil are still seen.
3. A comb of parallel rows ``row_spacing_m`` apart: for each candidate heading (coarse, then
   fine) the vegetation's perpendicular coordinates are folded modulo the row spacing within
   the three-row window; the heading and phase with the most vegetation in one band win (a
   Hough transform specialised to a known spacing).
4. Least squares on the three rows nearest the centre line: vegetation within a band of a row,
   a shared heading and one intercept per row, refitted with a shrinking band so weeds between
   the rows do not pull it. The band is ``band_m`` or, for a canopy wider than that, half the
   width of the comb's peak (up to a third of the row spacing).

Conventions (vehicle frame x forward, y left): ``offset_m`` is εδ_img, the distance along the
image border nearest the robot from the camera's centre line (y = camera.y_m) to the nearest
row, POSITIVE when the row lies to the RIGHT; ``heading_rad`` is εθ_img, the row's direction
relative to the camera's forward axis, POSITIVE counter-clockwise (to the left). Both are NaN
when no rows are found.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import cv2
import numpy as np

from rowpilot.sensors.camera import ROW_BAND_M, CameraParams


@dataclass(frozen=True, slots=True)
class RowDetection:
    """The result of one image.

    Attributes:
        rows_found: whether crop rows were seen; when False the offset and heading are NaN.
        offset_m: εδ_img (m), positive when the nearest row lies to the right of the camera's
            centre line at the image border nearest the robot.
        heading_rad: εθ_img (rad), the row direction relative to the camera's forward axis,
            positive counter-clockwise.
        ms: Δt, the processing time of this image (ms, ``time.perf_counter``).
        confidence: 0 (nothing like rows) … 1 (three clear rows).
    """

    rows_found: bool
    offset_m: float
    heading_rad: float
    ms: float
    confidence: float


@dataclass(frozen=True, slots=True)
class DetectorParams:
    """Settings of the row detector.

    Attributes:
        row_spacing_m: distance between rows (0.5 m for sugar beet, §2.2).
        max_heading_rad: largest |εθ_img| searched.
        half_width_m: lateral extent of the bird's-eye grid each side of the centre line.
        max_length_m: longest stretch of ground used beyond the near border.
        cell_across_m, cell_along_m: bird's-eye cell size across and along the rows.
        smooth_px: box filter on the bird's-eye image against sensor noise (1: none).
        exg_offset: k in the normalised excess green (keeps dark pixels from amplifying noise).
        exg_floor: lowest vegetation threshold, and ...
        min_contrast: ... least difference between the two classes' mean excess green, where
            the image's vegetation stands out that much (bare soil stays below them);
        low_exg_floor: where it does not (too little vegetation, too little contrast), the
            lowest threshold the image's own soil allows: its median plus ``soil_sigmas`` of its
            spreads (1.4826 × the median absolute deviation of the image's excess green), not
            below this, not above ``exg_floor``; ...
        low_min_contrast: ... and the contrast at least ``contrast_sigmas`` spreads, not below
            this, not above ``min_contrast``.
        min_vegetation_fraction: least share of the visible ground that is vegetation.
        band_m: half width of a row's band in the least-squares fit (at least; wider for a
            wide canopy).
        min_coverage: share of a row's visible length that must hold vegetation for the row
            to count as seen.
        min_confidence: below it no rows are reported.
    """

    row_spacing_m: float = 0.5
    max_heading_rad: float = 0.35
    half_width_m: float = 1.2
    max_length_m: float = 4.0
    cell_across_m: float = 0.01
    cell_along_m: float = 0.02
    smooth_px: int = 3
    exg_offset: float = 60.0
    exg_floor: float = 0.15
    min_contrast: float = 0.15
    low_exg_floor: float = 0.04
    low_min_contrast: float = 0.05
    soil_sigmas: float = 4.0
    contrast_sigmas: float = 6.0
    min_vegetation_fraction: float = 0.004
    band_m: float = ROW_BAND_M
    min_coverage: float = 0.4
    min_confidence: float = 0.3


@dataclass(frozen=True, slots=True)
class RowFit:
    """How one image was judged: the figures behind a :class:`RowDetection`.

    Attributes:
        vegetation_fraction: share of the visible ground classed as vegetation.
        threshold: the excess-green threshold used (Otsu's, or the floor).
        contrast: difference of the two classes' mean excess green.
        soil_sigma: the soil's spread of excess green (1.4826 × its median absolute deviation;
            NaN when the fixed floor sufficed and it was not needed).
        band_m: the row band's half width used (``band_m``, or wider for a wide canopy).
        heading_rad: the fitted εθ_img (NaN before the fit).
        laterals_m: the three rows' lateral positions at the near border (m, positive left),
            right to left.
        coverage: per row, the share of its visible length holding vegetation.
        share: vegetation within the rows' bands over that within the three-row window.
        peakedness: vegetation in the bands over that in the bands and their flanks.
        confidence: the detection's confidence.
        rows_found, offset_m: the answer (offset NaN unless found).
        reason: why no rows were reported ("" when found).
    """

    vegetation_fraction: float
    threshold: float
    contrast: float
    soil_sigma: float = 0.0
    band_m: float = ROW_BAND_M
    heading_rad: float = math.nan
    laterals_m: tuple[float, ...] = ()
    coverage: tuple[float, ...] = ()
    share: float = 0.0
    peakedness: float = 0.0
    confidence: float = 0.0
    rows_found: bool = False
    offset_m: float = math.nan
    reason: str = ""


#: A canopy's width is read from the comb only where the ground between the rows is bare: its
#: profile's floor under this share of its peak.
_TROUGH_SHARE = 0.1
#: Rows of the comb fitted around the centre line (the nearest row and one each side).
_ROWS = (-1, 0, 1)
#: Vegetation cells the coarse comb search uses at most (more are thinned evenly).
_COARSE_POINTS = 2000
#: Confidence: share, peakedness and coverage each count 0 below the first figure and 1 above
#: the second (from their distributions on rendered crops and on weeds-only ground: docs/vision.md)
_SHARE_RAMP = (0.65, 0.85)
_PEAK_RAMP = (0.60, 0.85)
_COVER_RAMP = (0.35, 0.65)
#: Among big weeds: a lower share counts when the two best rows run unbroken (their coverage).
_WEEDY_SHARE_RAMP = (0.30, 0.45)
_UNBROKEN_RAMP = (0.85, 1.0)


def _ramp(x: float, lo: float, hi: float) -> float:
    """0 below ``lo``, 1 above ``hi``, linear between."""
    return min(max((x - lo) / (hi - lo), 0.0), 1.0)


class RowDetector:
    """Finds the crop rows in images of one camera; the ground geometry is computed once."""

    def __init__(self, camera: CameraParams, params: DetectorParams | None = None) -> None:
        self.camera = camera
        self.params = p = params or DetectorParams()
        if p.row_spacing_m <= 0.0:
            raise ValueError("row_spacing_m must be positive")
        self.x_near_m, self.x_far_m = camera.image_borders()
        # beyond a few metres the rows are too foreshortened to help
        self.length_m = min(self.x_far_m - self.x_near_m, p.max_length_m)
        n_along = math.ceil(self.length_m / p.cell_along_m)
        n_across = math.ceil(2.0 * p.half_width_m / p.cell_across_m)
        self._size = (n_across, n_along)
        # cell centres: row r at distance a beyond the near border, column c at lateral b (left +)
        self._a = (n_along - 1 - np.arange(n_along) + 0.5) * p.cell_along_m
        self._b = p.half_width_m - (np.arange(n_across) + 0.5) * p.cell_across_m
        corners = [(0, 0), (n_across - 1, 0), (n_across - 1, n_along - 1), (0, n_along - 1)]
        dst, src = [], []
        for c, r in corners:
            px = camera.ground_to_pixel(
                self.x_near_m + float(self._a[r]), camera.y_m + float(self._b[c])
            )
            if px is None:
                raise ValueError("the bird's-eye grid reaches behind the camera")
            dst.append((c, r))
            src.append(px)
        self._homography = cv2.getPerspectiveTransform(
            np.array(dst, dtype=np.float32), np.array(src, dtype=np.float32)
        )
        cc, rr = np.meshgrid(np.arange(n_across), np.arange(n_along))
        pts = np.stack([cc.ravel(), rr.ravel(), np.ones(cc.size)]).astype(float)
        uvw = self._homography @ pts
        u, v = uvw[0] / uvw[2], uvw[1] / uvw[2]
        inside = (u >= 0) & (u <= camera.width_px - 1) & (v >= 0) & (v <= camera.height_px - 1)
        self._valid = inside.reshape(n_along, n_across)
        self._n_valid = int(self._valid.sum())
        self._exg_mats = (
            np.array([[-1.0, 2.0, -1.0]], dtype=np.float32),  # 2G − R − B of BGR
            np.array([[1.0, 1.0, 1.0]], dtype=np.float32),
        )

    @property
    def valid_mask(self) -> np.ndarray:
        """The bird's-eye cells that the image covers (rows: far → near)."""
        return self._valid

    def birds_eye(self, image_bgr: np.ndarray) -> np.ndarray:
        """The image warped to the bird's-eye grid (far border at the top, left = +y)."""
        return cv2.warpPerspective(
            image_bgr,
            self._homography,
            self._size,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
        )

    def vegetation(self, image_bgr: np.ndarray) -> tuple[np.ndarray, float, float, float, float]:
        """The bird's-eye vegetation mask, the threshold used, the class contrast, the contrast
        that threshold needs and the soil's spread of excess green.

        The fixed floor first (``exg_floor``, ``min_contrast``): where the vegetation stands
        out that much, fainter green (weeds' blurred edges, noise) stays out of the mask. Only
        where it leaves too little vegetation or too little contrast (seedlings that barely
        stand out from their soil) the image's own soil sets a lower floor."""
        p = self.params
        bev: np.ndarray = self.birds_eye(image_bgr).astype(np.float32)
        if p.smooth_px > 1:
            bev = cv2.blur(bev, (p.smooth_px, p.smooth_px))
        num = cv2.transform(bev, self._exg_mats[0])
        den = cv2.transform(bev, self._exg_mats[1])
        exg = num / (den + np.float32(p.exg_offset))
        vals = exg[self._valid]
        otsu = _otsu(vals, -0.5, 1.5)

        def split(floor: float) -> tuple[float, float, float]:
            thr = max(otsu, floor)
            above = vals > thr
            n = int(above.sum())
            if n == 0 or n == vals.size:
                return thr, 0.0, 0.0
            return thr, float(vals[above].mean() - vals[~above].mean()), n / vals.size

        thr, contrast, fraction = split(p.exg_floor)
        needed, sigma = p.min_contrast, math.nan
        if contrast < needed or fraction < p.min_vegetation_fraction:
            # the soil: most of the ground, its median and spread (robust to the plants)
            soil = float(np.median(vals))
            sigma = 1.4826 * float(np.median(np.abs(vals - soil)))
            low = min(max(p.low_exg_floor, soil + p.soil_sigmas * sigma), p.exg_floor)
            needed = min(max(p.low_min_contrast, p.contrast_sigmas * sigma), p.min_contrast)
            thr, contrast, fraction = split(low)
        if fraction == 0.0:
            return np.zeros_like(self._valid), thr, 0.0, needed, sigma
        return (exg > thr) & self._valid, thr, contrast, needed, sigma

    def __call__(self, image_bgr: np.ndarray) -> RowDetection:
        """Detect the rows in one BGR image of this camera."""
        t0 = time.perf_counter()
        fit = self.fit(image_bgr)
        ms = (time.perf_counter() - t0) * 1e3
        if not fit.rows_found:
            return RowDetection(False, math.nan, math.nan, ms, fit.confidence)
        return RowDetection(True, fit.offset_m, fit.heading_rad, ms, fit.confidence)

    def fit(self, image_bgr: np.ndarray) -> RowFit:
        """The whole fit of one image, with the figures the decision rests on."""
        cam = self.camera
        if image_bgr.shape != (cam.height_px, cam.width_px, 3) or image_bgr.dtype != np.uint8:
            raise ValueError(
                f"expected a {cam.width_px}×{cam.height_px} BGR image of 8 bits, got shape "
                f"{image_bgr.shape} of {image_bgr.dtype}"
            )
        p = self.params
        veg, thr, contrast, needed, sigma = self.vegetation(image_bgr)
        rr, cc = np.nonzero(veg)
        fraction = rr.size / max(self._n_valid, 1)
        fit = RowFit(fraction, thr, contrast, sigma)
        if contrast < needed:
            return replace(fit, reason="no green against the soil (bare soil)")
        if fraction < p.min_vegetation_fraction:
            return replace(fit, reason="too little vegetation")
        a = self._a[rr]
        b = self._b[cc]
        theta, rho0, width = self._comb(a, b)
        # A wide canopy widens the band: to half the comb's peak, as far as the vegetation's
        # share of the ground can fill it (scattered weeds cannot), up to a third of the spacing.
        d = p.row_spacing_m
        band = min(max(p.band_m, min(0.5 * width, fraction * d)), d / 3.0)
        return self._refine(replace(fit, band_m=band), a, b, theta, rho0)

    def _comb(self, a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
        """Heading and perpendicular position of the nearest row from the folded comb, and
        the width of the comb's peak (the canopy's, at half its height above the floor)."""
        p = self.params
        d = p.row_spacing_m
        step = 0.02
        window = 1.5 * d + p.band_m
        coarse = np.arange(-p.max_heading_rad, p.max_heading_rad + 1e-9, step)
        # the coarse search needs no more than a couple of thousand cells: thin evenly
        thin = max(a.size // _COARSE_POINTS, 1)
        th, phase, _ = _comb_search(a[::thin], b[::thin], coarse, d, window)
        th, phase, width = _comb_search(a, b, th + np.linspace(-step, step, 9), d, window)
        return th, phase - d * round(phase / d), width

    def _refine(
        self, fit: RowFit, a: np.ndarray, b: np.ndarray, theta: float, rho0: float
    ) -> RowFit:
        """Least squares of the three rows: a shared heading, one intercept per row, refitted
        with a shrinking band; then the tests that they are rows."""
        p = self.params
        d = p.row_spacing_m
        js = np.array(_ROWS)
        n_rows = len(_ROWS)
        intercepts = np.full(n_rows, np.nan)
        sel = np.zeros(a.shape, dtype=bool)
        j = np.zeros(a.shape, dtype=np.int64)
        resid = np.zeros(a.shape)
        band = fit.band_m
        for band in (fit.band_m, fit.band_m, 0.8 * fit.band_m, 0.8 * fit.band_m):
            c, s = math.cos(theta), math.sin(theta)
            rho = b * c - a * s
            # each point's row from the per-row intercepts where known, else from the comb
            centres = np.where(np.isnan(intercepts), rho0 + js * d, intercepts * c)
            dist = rho[:, None] - centres[None, :]
            j = np.argmin(np.abs(dist), axis=1)
            resid = dist[np.arange(a.size), j]
            sel = np.abs(resid) < band
            if sel.sum() < 10:
                return replace(fit, reason="vegetation is not in rows")
            aj, bj, jj = a[sel], b[sel], j[sel]
            counts = np.bincount(jj, minlength=n_rows).astype(float)
            has = counts >= 5
            a_mean = np.bincount(jj, weights=aj, minlength=n_rows) / np.maximum(counts, 1)
            b_mean = np.bincount(jj, weights=bj, minlength=n_rows) / np.maximum(counts, 1)
            keep = has[jj]
            da = (aj - a_mean[jj])[keep]
            db = (bj - b_mean[jj])[keep]
            sxx = float(np.sum(da * da))
            if sxx <= 1e-9:
                return replace(fit, reason="vegetation is not in rows")
            slope = float(np.sum(da * db) / sxx)
            theta = math.atan(slope)
            ic = b_mean - slope * a_mean  # lateral of each row at the near border (a = 0)
            rho0 = float(np.mean(ic[has] * math.cos(theta) - js[has] * d))
            intercepts = np.where(has, ic, np.nan)
        coverage = self._coverage(a[sel], j[sel], intercepts, theta, rho0)
        # rows are narrow: the vegetation near a row sits in its band, not in the flanks
        near = np.abs(resid)
        inner = float((near < band).sum())
        flank = float(((near >= band) & (near < 2.0 * band)).sum())
        peak = inner / max(inner + flank, 1.0)
        c = math.cos(theta)
        in_window = np.abs((b * c - a * math.sin(theta)) - rho0) < 1.5 * d
        share = inner / max(float(in_window.sum()), 1.0)
        seen = coverage >= p.min_coverage
        n_seen = int(seen.sum())
        best_two = float(np.mean(np.sort(coverage)[-2:]))
        # Rows hold most of the vegetation near them; among big weeds they hold less of it,
        # but run unbroken the whole length of the image, which scattered weeds do not.
        in_rows = max(
            _ramp(share, *_SHARE_RAMP),
            _ramp(share, *_WEEDY_SHARE_RAMP) * _ramp(best_two, *_UNBROKEN_RAMP),
        )
        conf = in_rows * _ramp(peak, *_PEAK_RAMP) * _ramp(best_two, *_COVER_RAMP)
        lateral = np.where(seen & ~np.isnan(intercepts), intercepts, (rho0 + js * d) / c)
        fit = replace(
            fit,
            heading_rad=theta,
            laterals_m=tuple(float(x) for x in lateral),
            coverage=tuple(float(x) for x in coverage),
            share=share,
            peakedness=peak,
            confidence=conf,
        )
        if n_seen < 2:
            return replace(fit, reason="fewer than two rows seen along the image")
        if conf < p.min_confidence:
            return replace(fit, reason="vegetation is not in rows")
        # the nearest row at the near border, from its own intercept when it was seen
        k = int(np.argmin(np.abs(lateral)))
        return replace(fit, rows_found=True, offset_m=float(-lateral[k]))

    def _coverage(
        self, a: np.ndarray, j: np.ndarray, intercepts: np.ndarray, theta: float, rho0: float
    ) -> np.ndarray:
        """Per row: share of its visible length (20 cm bins) holding vegetation in its band."""
        p = self.params
        d = p.row_spacing_m
        bins = np.arange(0.1, self.length_m, 0.2)
        t = math.tan(theta)
        n_a, n_b = len(self._a), len(self._b)
        r = np.clip(np.rint(n_a - 0.5 - bins / p.cell_along_m).astype(np.int64), 0, n_a - 1)
        out = np.zeros(len(_ROWS))
        for i, jr in enumerate(_ROWS):
            b0 = intercepts[i] if not np.isnan(intercepts[i]) else (rho0 + jr * d) / math.cos(theta)
            col = np.rint((p.half_width_m - (b0 + bins * t)) / p.cell_across_m - 0.5)
            ok = (col >= 0) & (col < n_b)
            vis = np.zeros(bins.shape, dtype=bool)
            vis[ok] = self._valid[r[ok], col[ok].astype(np.int64)]
            if not vis.any():
                continue
            occupied = np.zeros(bins.shape, dtype=bool)
            occupied[np.clip((a[j == i] / 0.2).astype(np.int64), 0, bins.size - 1)] = True
            out[i] = float((occupied & vis).sum()) / float(vis.sum())
        return out


def _otsu(vals: np.ndarray, lo: float, hi: float, nbins: int = 256) -> float:
    """Otsu's threshold of ``vals`` over [lo, hi]."""
    width = (hi - lo) / nbins
    idx = np.clip(((vals - lo) / width).astype(np.int64), 0, nbins - 1)
    hist = np.bincount(idx, minlength=nbins).astype(float)
    total = hist.sum()
    if total == 0:
        return hi
    centres = lo + (np.arange(nbins) + 0.5) * width
    omega = np.cumsum(hist) / total
    mu = np.cumsum(hist * centres) / total
    mu_t = mu[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma_b = (mu_t * omega - mu) ** 2 / (omega * (1.0 - omega))
    sigma_b[~np.isfinite(sigma_b)] = -1.0
    return float(centres[int(np.argmax(sigma_b))] + 0.5 * width)


def _comb_search(
    a: np.ndarray, b: np.ndarray, thetas: np.ndarray, spacing: float, window: float
) -> tuple[float, float, float]:
    """The heading and row phase (perpendicular coordinate modulo the spacing) with the most
    vegetation in one band, over candidate headings; and the width of that peak at half its
    height above the folded profile's floor."""
    nb = 50  # 1 cm bins at 0.5 m spacing
    n_t = len(thetas)
    c = np.cos(thetas).astype(np.float32)[:, None]
    s = np.sin(thetas).astype(np.float32)[:, None]
    rho = b.astype(np.float32)[None, :] * c - a.astype(np.float32)[None, :] * s
    # shifted by whole spacings so that truncation is the floor and the phase is unchanged
    shift = np.float32(math.ceil(window / spacing + 1.0) * spacing)
    k = ((rho + shift) * np.float32(nb / spacing)).astype(np.int32) % nb
    k += (np.arange(n_t, dtype=np.int32) * nb)[:, None]
    k[np.abs(rho) >= window] = n_t * nb  # outside the three-row window: a bin dropped below
    hist = np.bincount(k.ravel(), minlength=n_t * nb + 1)[:-1].reshape(n_t, nb).astype(float)
    # circular box of ±2 bins (±2 cm at 0.5 m spacing), then peak above the mean
    smooth = hist.copy()
    for sh in (-2, -1, 1, 2):
        smooth += np.roll(hist, sh, axis=1)
    score = smooth.max(axis=1) - smooth.mean(axis=1)
    i = int(np.argmax(score))
    row = smooth[i]
    m = int(np.argmax(row))
    # sub-bin peak by a parabola through the neighbours
    y0, y1, y2 = row[(m - 1) % nb], row[m], row[(m + 1) % nb]
    den = y0 - 2.0 * y1 + y2
    frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    phase = ((m + 0.5 + frac) * spacing / nb) % spacing
    # the peak's width: the bins around it above a quarter of its height over the profile's
    # floor (a plant's disc folds to a half ellipse, its leaves denser near its centre), less
    # the 4 bins the ±2-bin box added
    floor = float(np.percentile(row, 10))
    half = floor + 0.25 * (float(row[m]) - floor)
    left = right = 0
    while left + right < nb - 1 and row[(m - left - 1) % nb] >= half:
        left += 1
    while left + right < nb - 1 and row[(m + right + 1) % nb] >= half:
        right += 1
    width = max(left + right + 1 - 4, 1) * spacing / nb
    if floor > _TROUGH_SHARE * float(row[m]):
        width = 0.0  # no bare ground between the rows: no canopy width to be had from it
    return float(thetas[i]), float(phase), float(width)


def detect_rows(
    image_bgr: np.ndarray, camera: CameraParams, params: DetectorParams | None = None
) -> RowDetection:
    """Detect the rows in one image (builds the detector each call: keep a ``RowDetector`` for
    a stream of images)."""
    return RowDetector(camera, params)(image_bgr)
