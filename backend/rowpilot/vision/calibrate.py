"""The row camera's mounting estimated from its images of crop rows and the known row spacing
(issue 16): tilt, roll and height, the intrinsics taken as given (scaled to the images' size).

Each image is looked at through the camera as believed, in the detector's bird's-eye view of
the ground: the three rows nearest the centre line, each with its own intercept at the near
border (``RowFit.laterals_m``). With the right mounting the rows are sharp, straight and
parallel, ``row_spacing_m`` apart on both sides. Each error of the mounting shows in one way:

* height: the ground scales with it, so the rows' mean spacing is the row spacing times the
  believed height over the true one — the height follows from it in one step;
* roll (about the robot's forward axis): the ground tilts across the image, the rows on the
  lower side coming nearer: the spacing on the left differs from that on the right, about
  0.8 cm per degree of roll error at 0.5 m spacing; the roll follows by the secant method;
* tilt: the rows converge or fan out in the bird's-eye view, and the comb's bands hold less of
  them: the tilt is the one where the rows are sharpest (share × peakedness over the images,
  the height and roll refitted at each), by golden-section search.

Needs images with rows found (a few, from several places along the rows: ten is plenty);
deterministic; a few hundred detector runs, about a second on one core.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.detect import DetectorParams, RowDetector

#: The tilt is searched this far each side of the believed one (degrees) ...
TILT_SPAN_DEG = 8.0
#: ... to this precision.
TILT_TOL_DEG = 0.05
#: With the focal length unknown, it is searched from the believed one divided by this to
#: the believed one times this ...
FOCAL_SPAN = 1.5
#: ... to this relative precision.
FOCAL_TOL = 0.002
#: Refits of height and roll at each tilt tried, at most ...
_REFITS = 8
#: ... until the spacing's asymmetry is within this.
_ASYM_TOL_M = 0.0005


class CalibrationError(ValueError):
    """The images cannot calibrate the camera, with the reason."""


@dataclass(frozen=True, slots=True)
class Calibration:
    """The estimated mounting and how well the images agree with it.

    Attributes:
        camera: the camera with the estimated ``tilt_deg``, ``roll_deg`` and ``height_m``.
        images, used: images given, and those with three rows found at the estimate.
        spacing_m: the rows' median spacing at the estimate (the row spacing, if it fits).
        asymmetry_m: the median difference of the left and the right spacing (0 if it fits;
            positive when the believed roll is too far to the right side down).
        sharpness: share × peakedness of the rows, mean over the images used (1: ideal).
    """

    camera: CameraParams
    images: int
    used: int
    spacing_m: float
    asymmetry_m: float
    sharpness: float


@dataclass(frozen=True, slots=True)
class _Look:
    used: int
    spacing_m: float
    asymmetry_m: float
    sharpness: float


def _look(images: Sequence[np.ndarray], camera: CameraParams, spacing: float) -> _Look:
    """The rows of the images as the camera sees them: how many have three rows, their median
    spacing and asymmetry, and their mean sharpness."""
    try:
        detector = RowDetector(camera, DetectorParams(row_spacing_m=spacing, min_confidence=0.0))
    except ValueError:  # a mounting tried that sees the horizon: no ground view to judge
        return _Look(0, math.nan, math.nan, 0.0)
    spacings, asym, sharp = [], [], []
    for image in images:
        fit = detector.fit(image)
        sharp.append(fit.share * fit.peakedness)
        lat = fit.laterals_m
        if len(lat) == 3 and all(math.isfinite(x) for x in lat) and fit.share > 0.0:
            # laterals right to left (positive left): the right spacing, then the left
            right, left = lat[1] - lat[0], lat[2] - lat[1]
            spacings.append(0.5 * (right + left))
            asym.append(left - right)
    if not spacings:
        return _Look(0, math.nan, math.nan, float(np.mean(sharp)) if sharp else 0.0)
    return _Look(
        len(spacings),
        float(np.median(spacings)),
        float(np.median(asym)),
        float(np.mean(sharp)),
    )


def _roll_step(camera: CameraParams, look: _Look, prev: tuple[float, float] | None) -> float:
    """The roll's next step from the spacing's asymmetry (secant once two are known)."""
    roll, asym = camera.roll_deg, look.asymmetry_m
    if prev is None or abs(asym - prev[1]) < 1e-6:
        step = -asym / 0.008  # about 0.8 cm of asymmetry per degree at 0.5 m spacing
    else:
        step = -asym * (roll - prev[0]) / (asym - prev[1])
    return max(-15.0, min(15.0, roll + max(-5.0, min(5.0, step))))


def _fit_with_roll(
    images: Sequence[np.ndarray],
    camera: CameraParams,
    spacing: float,
    scale: Callable[[CameraParams, _Look], CameraParams],
    refits: int,
) -> tuple[CameraParams, _Look]:
    """The mounting fitted in turns: what scales the ground (``scale``: the height, or the
    tilt) from the mean spacing, then the roll from the spacing's asymmetry (secant), until both
    fit or ``refits`` rounds are done."""
    look = _look(images, camera, spacing)
    prev: tuple[float, float] | None = None
    for _ in range(refits):
        if look.used == 0:
            break
        camera = scale(camera, look)
        look = _look(images, camera, spacing)
        if look.used == 0:
            break
        if abs(look.asymmetry_m) < _ASYM_TOL_M and abs(look.spacing_m - spacing) < 0.001:
            break
        roll = _roll_step(camera, look, prev)
        prev = (camera.roll_deg, look.asymmetry_m)
        camera = replace(camera, roll_deg=roll)
        look = _look(images, camera, spacing)
    return camera, look


def _fit_height_and_roll(
    images: Sequence[np.ndarray], camera: CameraParams, spacing: float
) -> tuple[CameraParams, _Look]:
    """Height from the mean spacing (the ground scales with it: one step), roll from the
    spacing's asymmetry, at this tilt."""

    def height(cam: CameraParams, look: _Look) -> CameraParams:
        h = cam.height_m * spacing / look.spacing_m
        return replace(cam, height_m=min(max(h, 0.2), 5.0))

    return _fit_with_roll(images, camera, spacing, height, _REFITS)


def _fit_tilt_and_roll(
    images: Sequence[np.ndarray], camera: CameraParams, spacing: float
) -> tuple[CameraParams, _Look]:
    """With the height known: the tilt from the mean spacing (the rows' spacing at the near
    border grows with the believed tilt, about 2 % per degree about 37°; secant), roll from
    the asymmetry, at this focal length."""
    prev: tuple[float, float] | None = None

    def tilt(cam: CameraParams, look: _Look) -> CameraParams:
        nonlocal prev
        t, miss = cam.tilt_deg, look.spacing_m - spacing
        if prev is None or abs(miss - prev[1]) < 1e-7:
            step = -miss / (0.021 * spacing)
        else:
            step = -miss * (t - prev[0]) / (miss - prev[1])
        prev = (t, miss)
        return replace(cam, tilt_deg=min(max(t + max(-5.0, min(5.0, step)), 1.0), 75.0))

    return _fit_with_roll(images, camera, spacing, tilt, 2 * _REFITS)


def _sharpest(f: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """Golden-section search for the argument in [lo, hi] where ``f`` is largest."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = f(a), f(b)
    while hi - lo > tol:
        if fa >= fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = f(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = f(b)
    return 0.5 * (lo + hi)


def _with_focal(camera: CameraParams, scale: float) -> CameraParams:
    return replace(camera, fx_px=camera.fx_px * scale, fy_px=camera.fy_px * scale)


def calibrate(
    images: Sequence[np.ndarray],
    camera: CameraParams,
    row_spacing_m: float = 0.5,
    *,
    focal_unknown: bool = False,
    tilt_span_deg: float = TILT_SPAN_DEG,
) -> Calibration:
    """The camera's tilt, roll and height from its images of rows ``row_spacing_m`` apart,
    starting from ``camera`` as believed (its intrinsics and position kept).

    With ``focal_unknown`` the camera's height is taken as measured and its focal length (fx
    and fy in proportion, the principal point kept) is estimated with the tilt and roll: rows
    on the ground fix the focal length times the tilt's cotangent (where the rows meet, the
    vanishing point) and the tilt's sine over the height (how fast they spread), so of focal
    length and height one must be known. ``tilt_span_deg``: how far either side of the believed
    tilt it is searched (with the focal length known).

    Raises:
        CalibrationError: no images, images of different sizes, or rows in too few of them.
    """
    if not images:
        raise CalibrationError("no images")
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise CalibrationError("the images are not all of one size")
    start = camera.scaled_to(w, h)
    fit: Callable[[float], tuple[CameraParams, _Look]]
    if focal_unknown:

        def fit(scale: float) -> tuple[CameraParams, _Look]:
            return _fit_tilt_and_roll(images, _with_focal(start, scale), row_spacing_m)

        lo, hi, tol, digits = 1.0 / FOCAL_SPAN, FOCAL_SPAN, FOCAL_TOL, 4
    else:

        def fit(tilt: float) -> tuple[CameraParams, _Look]:
            return _fit_height_and_roll(images, replace(start, tilt_deg=tilt), row_spacing_m)

        lo = max(start.tilt_deg - tilt_span_deg, 1.0)
        hi = min(start.tilt_deg + tilt_span_deg, 75.0)
        tol, digits = TILT_TOL_DEG, 2
    best, look = fit(round(_sharpest(lambda v: fit(v)[1].sharpness, lo, hi, tol), digits))
    if look.used < max(2, len(images) // 2):
        raise CalibrationError(
            f"rows found in {look.used} of {len(images)} images: too few to calibrate from "
            "(images of crop rows, the camera looking along them, from several places)"
        )
    return Calibration(
        replace(
            best,
            tilt_deg=round(best.tilt_deg, 2),
            roll_deg=round(best.roll_deg, 2),
            height_m=round(best.height_m, 4),
            fx_px=round(best.fx_px, 1) if focal_unknown else best.fx_px,
            fy_px=round(best.fy_px, 1) if focal_unknown else best.fy_px,
        ),
        len(images),
        look.used,
        look.spacing_m,
        look.asymmetry_m,
        look.sharpness,
    )


__all__ = ["Calibration", "CalibrationError", "calibrate"]
