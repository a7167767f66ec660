"""The row camera's geometry (paper §2.2): a pinhole camera 0.9 m above the ground, looking
forward and down at 37° from the vertical, covering about 2.4 m of ground along the row.

Camera axes: z along the optical axis, x to the image's right, y to the image's bottom.
Vehicle frame: x forward, y left, z up, origin at the robot middle on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Intrinsics and mounting of the row camera (``camera.toml`` keys).

    Attributes:
        width_px, height_px: image size (Basler 301fc: 659 × 494).
        fx_px, fy_px, cx_px, cy_px: pinhole intrinsics.
        height_m: lens height above the ground (0.9 m).
        tilt_deg: optical axis from the vertical, looking forward (37°).
        x_m, y_m: the camera's position in the vehicle frame.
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

    def ray(self, u_px: float, v_px: float) -> tuple[float, float, float]:
        """Direction of the ray through a pixel, in the vehicle frame (not normalised)."""
        t = math.radians(self.tilt_deg)
        dx = (u_px - self.cx_px) / self.fx_px
        dy = (v_px - self.cy_px) / self.fy_px
        # optical axis (sin t, 0, -cos t); image right (0, -1, 0); image down (-cos t, 0, -sin t)
        return (
            math.sin(t) - dy * math.cos(t),
            -dx,
            -math.cos(t) - dy * math.sin(t),
        )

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
