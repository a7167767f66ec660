"""What the row camera sees of the simulated crop (issue 6): rendered BGR images and their truth.

A frame is drawn as an orthophoto of the ground under the camera footprint, in the vehicle
frame: the soil (a procedural texture fixed to the field, so it moves with the robot's motion),
then every plant and weed in view as filled leaf ellipses. The orthophoto is warped into the
camera with ``cv2.remap`` through the precomputed ground point of every pixel (flat ground), and
light is applied in the image: exposure, a smooth gradient, vignetting, cloud shadows fixed to the
ground and drifting with the wind, the robot's own shadow from the sun, and sensor noise.

The truth of a pose (:func:`row_truth`) and the poses to render from (:func:`pose_for_view`,
:func:`poses_along_first_pass`) are in ``vision/views.py``, re-exported here; the patterns the
renderer draws from (soil, cloud shadows, sensor noise, leaves) in ``vision/appearance.py``.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from rowpilot.geometry import Pose
from rowpilot.sensors.camera import CameraParams
from rowpilot.vehicle.params import VehicleParams
from rowpilot.vision.appearance import (
    SOIL_BGR,
    cloud_tile,
    faded,
    leaf_layouts,
    noise_bank,
    soil_tile,
)
from rowpilot.vision.crop import CROP, CropField
from rowpilot.vision.views import pose_for_view, poses_along_first_pass, row_truth

#: Fractional bits of the coordinates given to cv2's drawing.
_SHIFT = 4
#: The light's gain is applied as 8 bits: this value is a gain of 1.
_GAIN_ONE = 128.0
#: Spacing (pixels) of the grid the light is computed on.
_LIGHT_STEP_PX = 8
#: Width of a shadow's soft edge on the ground.
_PENUMBRA_M = 0.02
#: Cells of the cloud-shadow pattern.
_CLOUD_CELL_M = 0.5
#: Colour of the skylight in a shadow relative to sunlight (BGR).
_SKY_TINT = (1.15, 1.0, 0.88)


@dataclass(frozen=True, slots=True)
class RenderParams:
    """Look of the rendered images.

    Attributes:
        ortho_res_m: ground resolution of the orthophoto drawn before warping.
        noise_sigma: sensor noise (grey levels, 1σ).
        exposure: range of the overall exposure per image.
        gradient: largest illumination change across the image (uneven light).
        vignetting: darkening at the image corners.
        sun_azimuth_rad: direction the sunlight comes FROM (field frame, CCW from east);
            None: from the seed.
        sun_elevation_deg: sun height; None: from the seed (25–50°).
        shadow_light: share of the light left in a shadow (diffuse skylight).
        robot_height_m, robot_clearance_m: top and bottom of the robot's body that casts the
            shadow (ground clearance 0.5 m, §2.1).
        cloud_cover: share of the ground under cloud shadow (0: none).
        wind_mps: drift of the cloud shadows (east, north).
        soil_bgr: the soil's mean colour (BGR; brown by default).
        plant_contrast: how far the plants' colours stand out from the soil's (1: their own
            greens; 0: soil-coloured).
    """

    ortho_res_m: float = 0.005
    noise_sigma: float = 2.5
    exposure: tuple[float, float] = (0.8, 1.15)
    gradient: float = 0.3
    vignetting: float = 0.18
    sun_azimuth_rad: float | None = None
    sun_elevation_deg: float | None = None
    shadow_light: float = 0.5
    robot_height_m: float = 1.0
    robot_clearance_m: float = 0.5
    cloud_cover: float = 0.3
    wind_mps: tuple[float, float] = (1.5, 0.5)
    soil_bgr: tuple[float, float, float] = SOIL_BGR
    plant_contrast: float = 1.0


@dataclass(frozen=True, slots=True)
class RenderInfo:
    """What one rendered frame contains.

    Attributes:
        crop_plants, weeds: plants and weeds drawn.
        shadow_fraction: share of the image in a shadow (robot or cloud).
    """

    crop_plants: int
    weeds: int
    shadow_fraction: float


class CameraRenderer:
    """Renders the row camera's images of a simulated crop, deterministic from a seed."""

    def __init__(
        self,
        camera: CameraParams,
        crop: CropField,
        seed: int = 0,
        params: RenderParams | None = None,
        vehicle: VehicleParams | None = None,
    ) -> None:
        self.camera = camera
        self.crop = crop
        self.seed = seed
        self.params = p = params or RenderParams()
        self.vehicle = vehicle or VehicleParams()
        rng = np.random.default_rng([seed, 0x5EED])
        w, h = camera.width_px, camera.height_px
        gx, gy = _pixel_ground(camera, np.arange(w), np.arange(h))
        fp = np.array(camera.footprint())
        res = p.ortho_res_m
        margin = 0.02
        self._x1 = float(fp[:, 0].max()) + margin
        self._x0 = float(fp[:, 0].min()) - margin
        self._y1 = float(fp[:, 1].max()) + margin
        self._y0 = float(fp[:, 1].min()) - margin
        self._ortho_size = (
            math.ceil((self._y1 - self._y0) / res) + 1,
            math.ceil((self._x1 - self._x0) / res) + 1,
        )
        # every pixel's ground point in the orthophoto (pixel centres at whole numbers)
        map_x = ((self._y1 - gy) / res).astype(np.float32)
        map_y = ((self._x1 - gx) / res).astype(np.float32)
        self._maps = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
        self._fp = fp
        # the light varies smoothly: computed on a coarse grid of pixels, then upsampled
        cu = np.linspace(0, w - 1, max(w // _LIGHT_STEP_PX, 2))
        cv = np.linspace(0, h - 1, max(h // _LIGHT_STEP_PX, 2))
        self._cgx, self._cgy = _pixel_ground(camera, cu, cv)
        uu, vv = np.meshgrid((cu - camera.cx_px) / w, (cv - camera.cy_px) / h)
        self._cuv = (uu, vv)
        self._vignette = 1.0 - p.vignetting * (uu**2 + vv**2) / 0.5
        self._soil, self._soil_period = soil_tile(seed, res, tuple(p.soil_bgr))
        self._clouds = cloud_tile(seed)
        self._sun_az = (
            p.sun_azimuth_rad
            if p.sun_azimuth_rad is not None
            else float(rng.uniform(0.0, 2.0 * math.pi))
        )
        self._sun_el = math.radians(
            p.sun_elevation_deg
            if p.sun_elevation_deg is not None
            else float(rng.uniform(25.0, 50.0))
        )
        self._noise = noise_bank(seed, (h, w), p.noise_sigma)
        self._leaves = faded(leaf_layouts(rng, crop), p.soil_bgr, p.plant_contrast)

    # -- public -------------------------------------------------------------------------------

    def render(self, pose: Pose, t_s: float = 0.0) -> np.ndarray:
        """The BGR image (height_px × width_px, uint8) seen from a vehicle pose at time t."""
        return self.render_with_info(pose, t_s)[0]

    def render_truth(self, pose: Pose) -> tuple[float, float]:
        """The true (εδ_img, εθ_img) of a pose: see :func:`row_truth`."""
        return row_truth(self.crop, self.camera, pose)

    def render_with_info(self, pose: Pose, t_s: float = 0.0) -> tuple[np.ndarray, RenderInfo]:
        """The image and what it contains."""
        key = zlib.crc32(struct.pack("<4d", pose.x, pose.y, pose.heading, t_s))
        rng = np.random.default_rng([self.seed, key])
        ortho = self._soil_ortho(pose)
        n_crop, n_weed = self._draw_plants(ortho, pose)
        img = cv2.remap(ortho, self._maps[0], self._maps[1], cv2.INTER_LINEAR)
        gain, shadow_frac = self._light(pose, t_s, rng)
        gain8 = cv2.resize(gain, (self.camera.width_px, self.camera.height_px))
        img = cv2.multiply(img, gain8, scale=1.0 / _GAIN_ONE)
        pos, neg = self._noise[int(rng.integers(len(self._noise)))]
        img = cv2.subtract(cv2.add(img, pos), neg)
        return img, RenderInfo(n_crop, n_weed, shadow_frac)

    # -- drawing ------------------------------------------------------------------------------

    def _soil_ortho(self, pose: Pose) -> np.ndarray:
        res, rt, n = self.params.ortho_res_m, self.params.ortho_res_m, self._soil_period
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        x0 = pose.x + c * self._x1 - s * self._y1
        y0 = pose.y + s * self._x1 + c * self._y1
        tc0 = (x0 / rt) % n
        tr0 = (-y0 / rt) % n
        # the texture is periodic with period n and stored 2n wide: the patch never wraps
        m = np.array(
            [[s * res / rt, -c * res / rt, tc0], [c * res / rt, s * res / rt, tr0]],
            dtype=np.float64,
        )
        return cv2.warpAffine(
            self._soil,
            m,
            self._ortho_size,
            # nearest: the tile has the orthophoto's resolution and the camera warp interpolates
            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
        )

    def _draw_plants(self, ortho: np.ndarray, pose: Pose) -> tuple[int, int]:
        crop = self.crop
        corners = np.array(pose.transform_all(tuple(map(tuple, self._fp))))
        pad = 0.1
        idx = crop.indices_in_box(
            float(corners[:, 0].min()) - pad,
            float(corners[:, 1].min()) - pad,
            float(corners[:, 0].max()) + pad,
            float(corners[:, 1].max()) + pad,
        )
        if idx.size == 0:
            return 0, 0
        pl = crop.plants
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        dx, dy = pl.x[idx] - pose.x, pl.y[idx] - pose.y
        xv = c * dx + s * dy
        yv = -s * dx + c * dy
        r = 0.5 * pl.size_m[idx]
        fp = self._fp
        # the footprint's half width grows linearly from the near to the far border
        frac = np.clip((xv - fp[0, 0]) / (fp[1, 0] - fp[0, 0]), 0.0, 1.0)
        half = (fp[3, 1] - fp[0, 1]) * 0.5 * (1 - frac) + (fp[2, 1] - fp[1, 1]) * 0.5 * frac
        mid = self.camera.y_m
        vis = (xv > fp[0, 0] - r) & (xv < fp[1, 0] + r) & (np.abs(yv - mid) < half + r)
        idx, xv, yv = idx[vis], xv[vis], yv[vis]
        res = self.params.ortho_res_m
        pc = (self._y1 - yv) / res
        pr = (self._x1 - xv) / res
        lay = self._leaves
        rad = 0.5 * pl.size_m[idx][:, None] / res
        ang = pl.orientation_rad[idx][:, None] + lay.angle[idx] - pose.heading
        dcol, drow = -np.sin(ang), -np.cos(ang)
        dist = lay.dist[idx] * rad
        lcx = pc[:, None] + dcol * dist
        lcy = pr[:, None] + drow * dist
        ldeg = np.degrees(np.arctan2(drow, dcol))
        la = lay.length[idx] * rad
        lb = lay.width[idx] * rad
        on = la > 0.0
        # cv2 draws at 1/16 px with shift=4; half axes, at least one sub-pixel
        one = 1 << _SHIFT
        cxs = np.rint(lcx[on] * one).astype(np.int64).tolist()
        cys = np.rint(lcy[on] * one).astype(np.int64).tolist()
        axs = np.maximum(np.rint(la[on] * (one / 2)), 1).astype(np.int64).tolist()
        bxs = np.maximum(np.rint(lb[on] * (one / 2)), 1).astype(np.int64).tolist()
        degs = ldeg[on].tolist()
        cols = lay.color[idx][on].tolist()
        ellipse, aa = cv2.ellipse, cv2.LINE_8
        for cx, cy, ax, bx, deg, col in zip(cxs, cys, axs, bxs, degs, cols, strict=True):
            ellipse(ortho, (cx, cy), (ax, bx), deg, 0, 360, col, -1, aa, _SHIFT)
        n_crop = int((pl.kind[idx] == CROP).sum())
        return n_crop, int(idx.size) - n_crop

    def _light(self, pose: Pose, t_s: float, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Gain (BGR, 8 bits, ``_GAIN_ONE`` = 1) on the coarse pixel grid: exposure, gradient,
        vignetting, shadows; and the share of the image in shadow."""
        p = self.params
        uu, vv = self._cuv
        exposure = rng.uniform(*p.exposure)
        g_dir = rng.uniform(0.0, 2.0 * math.pi)
        grad = p.gradient * rng.uniform(0.3, 1.0)
        gain = exposure * (1.0 + grad * (math.cos(g_dir) * uu + math.sin(g_dir) * vv))
        gain = gain * self._vignette
        shade = np.zeros(uu.shape)
        if self._sun_el > 0.0 and p.robot_height_m > 0.0:
            # the robot's body (from its ground clearance to its top) cast away from the sun
            reach = p.robot_height_m / math.tan(self._sun_el)
            rel = self._sun_az - pose.heading
            sx, sy = -math.cos(rel) * reach, -math.sin(rel) * reach
            lo = min(p.robot_clearance_m / p.robot_height_m, 1.0)
            v = self.vehicle
            body = np.array(
                [
                    (v.front_x_m, v.half_width_m),
                    (v.front_x_m, -v.half_width_m),
                    (v.rear_x_m, -v.half_width_m),
                    (v.rear_x_m, v.half_width_m),
                ]
            )
            d = _swept_rect_distance(self._cgx, self._cgy, body, (lo * sx, lo * sy), (sx, sy))
            shade = np.clip(0.5 - d / _PENUMBRA_M, 0.0, 1.0)
        if p.cloud_cover > 0.0:
            c, s = math.cos(pose.heading), math.sin(pose.heading)
            fx = pose.x + c * self._cgx - s * self._cgy - p.wind_mps[0] * t_s
            fy = pose.y + s * self._cgx + c * self._cgy - p.wind_mps[1] * t_s
            value = _bilinear_wrap(self._clouds, fx / _CLOUD_CELL_M, fy / _CLOUD_CELL_M)
            shade = np.maximum(shade, np.clip((p.cloud_cover - value) / 0.004 + 0.5, 0.0, 1.0))
        # in shadow only the bluish skylight is left
        sky = p.shadow_light * np.array(_SKY_TINT)
        light = gain[..., None] * (1.0 - shade[..., None] * (1.0 - sky))
        gain8 = np.clip(light * _GAIN_ONE, 0, 255).astype(np.uint8)
        return gain8, float((shade > 0.5).mean())


def _pixel_ground(
    camera: CameraParams, us: np.ndarray, vs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ground points (vehicle frame) of a grid of pixels: the camera's ray model, vectorised."""
    t = math.radians(camera.tilt_deg)
    uu, vv = np.meshgrid(np.asarray(us, dtype=float), np.asarray(vs, dtype=float))
    dx = (uu - camera.cx_px) / camera.fx_px
    dy = (vv - camera.cy_px) / camera.fy_px
    rx = math.sin(t) - dy * math.cos(t)
    ry = -dx
    rz = -math.cos(t) - dy * math.sin(t)
    if camera.roll_deg:  # as CameraParams.ray
        r = math.radians(camera.roll_deg)
        ry, rz = ry * math.cos(r) - rz * math.sin(r), ry * math.sin(r) + rz * math.cos(r)
    if np.any(rz >= -1e-9):
        raise ValueError("the camera sees the horizon: its footprint is unbounded")
    scale = camera.height_m / -rz
    return camera.x_m + scale * rx, camera.y_m + scale * ry


def _swept_rect_distance(
    x: np.ndarray,
    y: np.ndarray,
    rect: np.ndarray,
    shift0: tuple[float, float],
    shift1: tuple[float, float],
) -> np.ndarray:
    """Signed distance (m, negative inside) from points to the convex hull of a rectangle moved
    by ``shift0`` and by ``shift1`` (exact inside and near the edges, which is what a penumbra
    needs)."""
    pts = np.vstack([rect + shift0, rect + shift1]).astype(np.float32)
    hull = cv2.convexHull(pts).reshape(-1, 2).astype(float)
    n = len(hull)
    area = 0.5 * sum(
        hull[i, 0] * hull[(i + 1) % n, 1] - hull[(i + 1) % n, 0] * hull[i, 1] for i in range(n)
    )
    sign = 1.0 if area > 0 else -1.0  # counter-clockwise: the outward normal is (dy, -dx)
    out = np.full(x.shape, -np.inf)
    for i in range(n):
        ax, ay = hull[i]
        bx, by = hull[(i + 1) % n]
        length = math.hypot(bx - ax, by - ay)
        if length < 1e-9:
            continue
        nx, ny = sign * (by - ay) / length, -sign * (bx - ax) / length
        out = np.maximum(out, nx * (x - ax) + ny * (y - ay))
    return out


def _bilinear_wrap(grid: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Bilinear sample of a periodic grid at cell coordinates (x along columns)."""
    n_r, n_c = grid.shape
    x0, y0 = np.floor(gx), np.floor(gy)
    fx, fy = gx - x0, gy - y0
    i0, j0 = x0.astype(np.int64) % n_c, y0.astype(np.int64) % n_r
    i1, j1 = (i0 + 1) % n_c, (j0 + 1) % n_r
    top = grid[j0, i0] * (1 - fx) + grid[j0, i1] * fx
    bottom = grid[j1, i0] * (1 - fx) + grid[j1, i1] * fx
    return top * (1 - fy) + bottom * fy


__all__ = [
    "CameraRenderer",
    "RenderInfo",
    "RenderParams",
    "pose_for_view",
    "poses_along_first_pass",
    "row_truth",
]
