"""Where the row camera looks and what it truly sees there (``vision/render.py``):
:func:`row_truth`, the true εδ_img and εθ_img of a pose with the detector's definition;
:func:`pose_for_view`, the pose from which a row crosses the image where asked; and
:func:`poses_along_first_pass`, poses along a field's first pass to render from.
"""

from __future__ import annotations

import math

import numpy as np

from rowpilot.field.model import Field
from rowpilot.geometry import Pose
from rowpilot.geometry.polygon import all_inside
from rowpilot.planning import plan_passes
from rowpilot.sensors.camera import CameraParams, rows_area
from rowpilot.vision.crop import CropField


def row_truth(crop: CropField, camera: CameraParams, pose: Pose) -> tuple[float, float]:
    """The true εδ_img and εθ_img of a vehicle pose, as the detector defines them.

    εδ_img: along the image border nearest the robot, from the camera's centre line to where
    the nearest true row crosses that border; positive when the row lies to the right. εθ_img:
    direction (vehicle frame, CCW positive) of the chord from that crossing to the row's
    crossing of the far border — the straight row the image shows. (NaN, NaN) when no row
    crosses the near border (outside the main field).
    """
    x_near, x_far = camera.image_borders()
    h = pose.heading
    fx, fy = math.cos(h), math.sin(h)
    near = _crossings(crop, pose, x_near, fx, fy)
    if not near:
        return math.nan, math.nan
    k, y_n, s_n = min(near, key=lambda c: abs(c[1] - camera.y_m))
    row = crop.rows[k]
    far = [c for c in _crossings(crop, pose, x_far, fx, fy, only=k, clamp=True) if c[0] == k]
    if not far:
        return camera.y_m - y_n, math.nan
    _, y_f, s_f = far[0]
    if abs(s_f - s_n) < 0.2:  # the row ends just past the border: its tangent
        pt = row.points(np.array([s_n, s_n + 0.01]))
        vx = pt[1] - pt[0]
        heading = math.atan2(-fy * vx[0] + fx * vx[1], fx * vx[0] + fy * vx[1])
        heading = (heading + math.pi / 2) % math.pi - math.pi / 2
        return camera.y_m - y_n, heading
    # a point at s_f in vehicle coordinates
    pf = row.points(np.array([s_f]))[0]
    dx, dy = pf[0] - pose.x, pf[1] - pose.y
    xv_f = fx * dx + fy * dy
    return camera.y_m - y_n, math.atan2(y_f - y_n, xv_f - x_near)


def _crossings(
    crop: CropField,
    pose: Pose,
    x_v: float,
    fx: float,
    fy: float,
    only: int | None = None,
    clamp: bool = False,
) -> list[tuple[int, float, float]]:
    """Where true rows cross the vehicle-frame line x = x_v: (row, y_v, arc length)."""
    cx, cy = pose.x + fx * x_v, pose.y + fy * x_v  # on the vehicle x axis
    if only is None:
        k0, _, _ = crop.nearest_row(cx, cy)
        if k0 < 0:
            return []
        ks = range(max(k0 - 2, 0), min(k0 + 3, len(crop.rows)))
    else:
        ks = range(only, only + 1)
    out = []
    for k in ks:
        row = crop.rows[k]
        c, s = math.cos(row.heading_rad), math.sin(row.heading_rad)
        uf = c * fx + s * fy  # row direction · vehicle forward
        nf = -s * fx + c * fy  # row normal · vehicle forward
        if abs(uf) < 0.2:
            continue
        # g(s) = (P(s) − C)·f with P(s) = start + u s + n lateral(s)
        g0 = (row.start[0] - cx) * fx + (row.start[1] - cy) * fy
        sa = -g0 / uf
        for _ in range(4):
            lat = float(row.lateral(sa))
            slope = float(row.wander.slope(row.u_start_m + sa))
            g = g0 + uf * sa + nf * lat
            sa -= g / (uf + nf * slope)
        if not 0.0 <= sa <= row.length_m:
            if not clamp:
                continue
            sa = min(max(sa, 0.0), row.length_m)
        p = row.points(np.array([sa]))[0]
        dx, dy = p[0] - pose.x, p[1] - pose.y
        out.append((k, -fy * dx + fx * dy, sa))
    return out


def poses_along_first_pass(
    fld: Field, camera: CameraParams, count: int, seed: int = 0, speed_mps: float | None = None
) -> list[tuple[float, Pose]]:
    """``count`` robot poses evenly along the first pass with the camera's row-recognition area
    (:func:`rowpilot.sensors.camera.rows_area`: the three rows the detector fits) on the main
    field, as CheckRowsInViewOfCam asks before the robot looks for rows; each a little off the
    pass (up to ±10 cm and ±0.05 rad, from the seed, as far as that area stays on the main
    field), with the time at which the robot drives there at the field's speed. Beside the
    field's edge the rest of the image sees the ground beyond it, without crop.

    Returns:
        (t_s, pose) pairs in driving order; empty when the area fits nowhere on the main field.
    """
    first = plan_passes(fld).passes[0]
    speed = speed_mps or fld.settings.speed_mps
    h = first.heading_rad
    c, s = math.cos(h), math.sin(h)
    fp = rows_area(camera, fld.settings.row_spacing_m)
    ring = [tuple(p) for p in np.asarray(fld.main.exterior.coords)[:-1].tolist()]
    ok = [
        d
        for d in np.arange(0.0, first.length_m, 0.05)
        if all_inside(
            Pose(first.start[0] + c * d, first.start[1] + s * d, h).transform_all(fp), [ring]
        )
    ]
    if not ok or count <= 0:
        return []
    rng = np.random.default_rng([seed, 0xF1E1D])
    out = []
    for d in np.linspace(ok[0], ok[-1], count):
        pose = Pose(first.start[0] + c * d, first.start[1] + s * d, h)
        for k in range(20):  # perturbed, while the footprint stays on the main field
            scale = 1.0 - k / 20.0
            lat = scale * float(rng.uniform(-0.1, 0.1))
            dh = scale * float(rng.uniform(-0.05, 0.05))
            moved = Pose(pose.x - s * lat, pose.y + c * lat, h + dh)
            if all_inside(moved.transform_all(fp), [ring]):
                pose = moved
                break
        out.append((float(d) / speed, pose))
    return out


def pose_for_view(
    crop: CropField,
    camera: CameraParams,
    row: int,
    s_m: float,
    offset_m: float,
    heading_rad: float,
    reverse: bool = False,
) -> Pose:
    """The vehicle pose from which row ``row`` crosses the image border nearest the robot at
    its arc length ``s_m``, ``offset_m`` to the right of the camera's centre line, running
    ``heading_rad`` counter-clockwise from the camera's forward axis (εδ_img and εθ_img up to
    the row's wander); ``reverse`` drives against the row direction."""
    r = crop.rows[row]
    x_near, _ = camera.image_borders()
    q = r.points(np.array([s_m]))[0]
    h = r.heading_rad + (math.pi if reverse else 0.0) - heading_rad
    c, s = math.cos(h), math.sin(h)
    # the centre line's point on the near border lies offset_m to the left of the row point
    px, py = q[0] - s * offset_m, q[1] + c * offset_m
    x = px - c * x_near + s * camera.y_m
    y = py - s * x_near - c * camera.y_m
    return Pose(float(x), float(y), h)
