"""The row camera's geometry (paper §2.2): a pinhole camera 0.9 m above the ground, looking
forward and down at 37° from the vertical, covering about 2.4 m of ground along the row.

Camera axes: z along the optical axis, x to the image's right, y to the image's bottom.
Vehicle frame: x forward, y left, z up, origin at the robot middle on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Intrinsics and mounting of the row camera (``camera.toml`` keys).

    Attributes:
        width_px, height_px: image size (Basler 301fc: 659 × 494).
        fx_px, fy_px, cx_px, cy_px: pinhole intrinsics.
        height_m: lens height above the ground (0.9 m).
        tilt_deg: optical axis from the vertical, looking forward (37°).
        x_m, y_m: the camera's position in the vehicle frame.
        roll_deg: the camera rolled about the vehicle's forward axis, positive with its right
            side down (a robot leaning on uneven soil; 0 on flat ground).
    """

    width_px: int = 659
    height_px: int = 494
    fx_px: float = 380.0
    fy_px: float = 380.0
    cx_px: float = 329.0
    cy_px: float = 246.5
    height_m: float = 0.9
    tilt_deg: float = 37.0
    x_m: float = 1.20
    y_m: float = 0.0
    roll_deg: float = 0.0

    def scaled_to(self, width_px: int, height_px: int) -> CameraParams:
        """The same camera for images of another size (a resized or binned image of the same
        view): the intrinsics scaled.

        Raises:
            ValueError: the size's aspect differs from this camera's by more than 1 % (a
                cropped image, or another camera), naming both sizes.
        """
        if (width_px, height_px) == (self.width_px, self.height_px):
            return self
        fx, fy = width_px / self.width_px, height_px / self.height_px
        if width_px <= 0 or height_px <= 0 or abs(fx / fy - 1.0) > 0.01:
            raise ValueError(
                f"the image is {width_px}×{height_px} px, the camera's are "
                f"{self.width_px}×{self.height_px}, of another aspect: not the same view "
                "resized (see --camera)"
            )
        return replace(
            self,
            width_px=width_px,
            height_px=height_px,
            fx_px=self.fx_px * fx,
            fy_px=self.fy_px * fy,
            cx_px=(self.cx_px + 0.5) * fx - 0.5,
            cy_px=(self.cy_px + 0.5) * fy - 0.5,
        )

    def ray(self, u_px: float, v_px: float) -> tuple[float, float, float]:
        """Direction of the ray through a pixel, in the vehicle frame (not normalised)."""
        t = math.radians(self.tilt_deg)
        dx = (u_px - self.cx_px) / self.fx_px
        dy = (v_px - self.cy_px) / self.fy_px
        # optical axis (sin t, 0, -cos t); image right (0, -1, 0); image down (-cos t, 0, -sin t)
        rx, ry, rz = math.sin(t) - dy * math.cos(t), -dx, -math.cos(t) - dy * math.sin(t)
        if not self.roll_deg:
            return (rx, ry, rz)
        r = math.radians(self.roll_deg)  # about x: right side down turns y (left) up
        return (rx, ry * math.cos(r) - rz * math.sin(r), ry * math.sin(r) + rz * math.cos(r))

    def pixel_to_ground(self, u_px: float, v_px: float) -> tuple[float, float] | None:
        """Where a pixel's ray meets flat ground, in the vehicle frame; None above the horizon."""
        rx, ry, rz = self.ray(u_px, v_px)
        if rz >= -1e-9:
            return None
        s = self.height_m / -rz
        return (self.x_m + s * rx, self.y_m + s * ry)

    def ground_to_pixel(self, x_m: float, y_m: float) -> tuple[float, float] | None:
        """The pixel that sees a ground point (vehicle frame); None if behind the camera."""
        t = math.radians(self.tilt_deg)
        px, py, pz = x_m - self.x_m, y_m - self.y_m, -self.height_m
        if self.roll_deg:
            r = math.radians(self.roll_deg)
            py, pz = py * math.cos(r) + pz * math.sin(r), -py * math.sin(r) + pz * math.cos(r)
        zc = px * math.sin(t) - pz * math.cos(t)
        if zc <= 1e-9:
            return None
        xc = -py
        yc = -px * math.cos(t) - pz * math.sin(t)
        return (self.cx_px + self.fx_px * xc / zc, self.cy_px + self.fy_px * yc / zc)

    def footprint(self) -> tuple[tuple[float, float], ...]:
        """The ground area the image covers, vehicle frame, counter-clockwise: near right, far
        right, far left, near left."""
        w, h = float(self.width_px), float(self.height_px)
        corners = [(w, h), (w, 0.0), (0.0, 0.0), (0.0, h)]
        out = []
        for u, v in corners:
            g = self.pixel_to_ground(u, v)
            if g is None:
                raise ValueError("the camera sees the horizon: its footprint is unbounded")
            out.append(g)
        return tuple(out)

    def image_borders(self) -> tuple[float, float]:
        """x (vehicle frame) of the image's near and far borders on the ground: the bottom and
        the top pixel rows (an unrolled pinhole sees each pixel row as a line across x; rolled,
        the nearest x its whole bottom row reaches and the farthest its top row does)."""
        fp = self.footprint()
        return max(fp[0][0], fp[3][0]), min(fp[1][0], fp[2][0])

    def footprint_within(self, half_width_m: float) -> tuple[tuple[float, float], ...]:
        """The footprint cut to the strip ``half_width_m`` each side of the camera's centre line
        (y = ``y_m``), vehicle frame, counter-clockwise from the near right corner as
        :meth:`footprint`."""
        ring: list[tuple[float, float]] = list(self.footprint())
        for side in (1.0, -1.0):  # keep side·(y − y_m) ≤ half_width_m
            limit = self.y_m + side * half_width_m
            cut: list[tuple[float, float]] = []
            for i, (x0, y0) in enumerate(ring):
                x1, y1 = ring[(i + 1) % len(ring)]
                in0 = side * (y0 - limit) <= 0.0
                in1 = side * (y1 - limit) <= 0.0
                if in0:
                    cut.append((x0, y0))
                if in0 != in1:
                    t = (limit - y0) / (y1 - y0)
                    cut.append((x0 + t * (x1 - x0), limit))
            ring = cut
        first = min(range(len(ring)), key=lambda i: (round(ring[i][0], 9), ring[i][1]))
        return tuple(ring[first:] + ring[:first])


#: Half width of the band about a row in which the row detector fits it (m): the default of
#: ``vision.detect.DetectorParams.band_m``.
ROW_BAND_M = 0.06


def rows_area(
    camera: CameraParams, row_spacing_m: float, band_m: float = ROW_BAND_M
) -> tuple[tuple[float, float], ...]:
    """The ground, vehicle frame, on which the camera's row recognition works ("the area covered
    by the camera performing row recognition", paper §3.6): the footprint cut to the three rows
    the detector fits (one row spacing each side of the centre line) and their bands."""
    return camera.footprint_within(row_spacing_m + band_m)
