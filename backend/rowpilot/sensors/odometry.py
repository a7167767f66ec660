"""The wheels' odometry: where the robot has moved, relative to where it was, from the measured
wheel angles and speeds (the paper's wheel modules report both on the CAN bus, §2.2), with the
odometry's own errors estimated against the GNSS.

Odometry is smooth (no epoch-to-epoch scatter) and, over a few metres, far finer than the GNSS:
in the simulator its sideways error over 3.4 m has a spread of 0.25 cm, against the 1.5 cm
scatter of every RTK fix. What it gets wrong it gets wrong steadily: each wheel angle sensor is
accurate to 1°, so the four wheels' mean angle can be a few tenths of a degree off, and the
odometry then crabs sideways (``crab_bias_rad``) and turns (``curvature_bias_per_m``) where the
robot does not — centimetres over the length of the robot. Both biases are estimated by an
extended Kalman filter over the field pose and the two biases (five states), which the fixes
correct; the biases are learnt only while the robot drives straight on (on the passes, where
their model holds), and kept through the turns.

:attr:`WheelOdometry.pose` is the pose the corrected wheels alone say, in the odometry's own
frame (it starts at the first fix and is never pulled towards a fix afterwards, so the fixes'
scatter does not reach it); :attr:`WheelOdometry.fused` is the filter's estimate of the field
pose. FollowRow in the robot's frame (``behaviours/follow_row.py``) places its
row positions and its hoe by :attr:`pose`, so the GNSS error does not reach the hoe.

Deterministic: the same wheels and fixes give the same poses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rowpilot.geometry import Pose
from rowpilot.geometry.angles import normalize_angle
from rowpilot.sensors.fix import FixQuality
from rowpilot.vehicle.hydraulics import WheelMeasurement
from rowpilot.vehicle.kinematics import BodyFromWheels
from rowpilot.vehicle.params import VehicleParams


@dataclass(frozen=True, slots=True)
class Fix:
    """One receiver fix as navigation reads it: the robot middle's pose at ``t_s``."""

    t_s: float
    pose: Pose
    quality: FixQuality


#: The biases are learnt once this many fixes have measured the receiver's scatter.
_SCATTER_FIRST = 30

_EYE5 = np.eye(5)
_DIAG = np.diag_indices(5)


def _sigmas() -> dict[FixQuality, float]:
    return {
        FixQuality.RTK_FIXED: 0.015,
        FixQuality.RTK_FLOAT: 0.15,
        FixQuality.DGPS: 0.5,
        FixQuality.GPS: 2.0,
    }


@dataclass(frozen=True, slots=True)
class OdometryParams:
    """The filter's figures.

    Attributes:
        position_sigma_m: the receiver's horizontal σ per axis by fix quality (the PolARx2eH's
            1–2 cm with RTK fixed, §2.2; the usual figures for float, DGPS and stand-alone).
        heading_sigma_rad: the two-antenna heading's σ (0.3°, §2.2).
        slip_sigma_m_per_sqrt_m: the odometry's random position error per axis, per √m driven.
            5 mm is more than the wheels' own scatter (about 1.4 mm per √m in the simulator):
            it also stands for what the five states leave out (slip and the hydraulics' lag in
            the turns, biases that differ from pass to pass). Believing the wheels more (1 mm,
            0.3 mrad), the filter's pose wandered from the truth by more than the fixes do:
            path following steered on it left the turns 2.0 cm std from the true path at
            1.0 m/s, against 1.4 cm steering on each fix and 1.2 cm with these figures
            (``docs/navigation.md``, "The pose path following steers on").
        heading_sigma_rad_per_sqrt_m: the same for its heading (2 mrad).
        crab_walk_rad_per_sqrt_m, curvature_walk_per_sqrt_m: how fast the biases may change.
        crab_prior_rad, curvature_prior_per_m: their σ before any fix (a degree of mean wheel
            angle, and its turning equivalent).
        straight_max_curvature_per_m: the biases are learnt only where the path curves less
            than this and the robot drives forward at least ``straight_min_speed_mps``.
        gate_sigmas: a fix further than this (Mahalanobis) from the prediction resets the
            filter's pose to it and begins a new odometry frame.
        scatter_epochs: the receiver's scatter is also measured, from the fixes' innovations
            averaged over about this many epochs: a receiver that scatters more than its fix
            quality says (a float solution reported as fixed, multipath) is believed as much as
            it deserves, never more than ``position_sigma_m`` says.
    """

    position_sigma_m: dict[FixQuality, float] = field(default_factory=_sigmas)
    heading_sigma_rad: float = math.radians(0.3)
    slip_sigma_m_per_sqrt_m: float = 0.005
    heading_sigma_rad_per_sqrt_m: float = 0.002
    crab_walk_rad_per_sqrt_m: float = 5e-6
    curvature_walk_per_sqrt_m: float = 1e-6
    crab_prior_rad: float = math.radians(1.0)
    curvature_prior_per_m: float = 0.01
    straight_max_curvature_per_m: float = 0.02
    straight_min_speed_mps: float = 0.05
    gate_sigmas: float = 12.0
    scatter_epochs: int = 100


class WheelOdometry:
    """The odometry and its biases (see the module's docstring).

    Args:
        vehicle: where the wheels sit.
        params: the filter's figures.
    """

    def __init__(self, vehicle: VehicleParams, params: OdometryParams | None = None) -> None:
        self.params = p = params or OdometryParams()
        self._body = BodyFromWheels(vehicle)
        #: The pose the corrected wheels say, in the odometry's frame (None before a fix).
        self.pose: Pose | None = None
        #: The filter's field pose (x, y, heading) and biases (crab, curvature), and their
        #: covariance.
        self._x = np.zeros(5)
        self._p = np.diag([0.0, 0.0, 0.0, p.crab_prior_rad**2, p.curvature_prior_per_m**2])
        self._started = False
        self._f = np.eye(5)
        self._q_per_m = np.array(
            [
                p.slip_sigma_m_per_sqrt_m**2,
                p.slip_sigma_m_per_sqrt_m**2,
                p.heading_sigma_rad_per_sqrt_m**2,
                p.crab_walk_rad_per_sqrt_m**2,
                p.curvature_walk_per_sqrt_m**2,
            ]
        )
        self._t: float | None = None
        self._v = (0.0, 0.0, 0.0)  # the last body velocity, corrected (vx, vy, yaw rate)
        self._straight = False
        # The innovations' mean squares (position per axis, heading), less what the prediction
        # explains: the receiver's scatter as measured.
        self._scatter_pos = 0.0
        self._scatter_head = 0.0
        self._scatter_n = 0
        #: Fixes taken, and those that reset the pose.
        self.fixes = 0
        self.resets = 0

    @property
    def crab_bias_rad(self) -> float:
        """The odometry's sideways error per metre driven (rad)."""
        return float(self._x[3])

    @property
    def curvature_bias_per_m(self) -> float:
        """The odometry's turn per metre driven that the robot does not make (1/m)."""
        return float(self._x[4])

    @property
    def fused(self) -> Pose | None:
        """The filter's estimate of the field pose now."""
        if not self._started:
            return None
        return Pose(float(self._x[0]), float(self._x[1]), float(self._x[2]))

    def clear(self) -> None:
        """Lose the pose (no fix to go on); the biases are kept."""
        self._started = False
        self.pose = None
        self._t = None

    def step(
        self, t_s: float, wheels: Sequence[WheelMeasurement | None], fixes: Sequence[Fix]
    ) -> Pose | None:
        """The odometry pose at ``t_s``: moved on by the wheels since the last tick, the filter
        then corrected by the fixes that arrived since (oldest first)."""
        if self._started and self._t is not None and t_s > self._t:
            self._predict(t_s - self._t, wheels)
        self._t = t_s
        for fix in fixes:
            self._correct(t_s, fix)
        return self.pose

    def _predict(self, dt: float, wheels: Sequence[WheelMeasurement | None]) -> None:
        heard = [w for w in wheels if w is not None]
        if len(heard) != len(wheels):
            self._v, self._straight = (0.0, 0.0, 0.0), False
            return
        p, x = self.params, self._x
        b = self._body([w.angle_rad for w in heard], [w.speed_mps for w in heard])
        vx = b.vx_mps
        vy = b.vy_mps - vx * x[3]
        w = b.yaw_rate_rad_s - vx * x[4]
        self._v = (vx, vy, w)
        self._straight = (
            vx >= p.straight_min_speed_mps
            and abs(w) <= p.straight_max_curvature_per_m * vx
            and abs(vy) <= 0.05 * vx
        )
        ds = math.hypot(vx, vy) * dt
        # The odometry's own pose.
        assert self.pose is not None
        o = self.pose
        mid = o.heading + 0.5 * w * dt
        c, s = math.cos(mid), math.sin(mid)
        self.pose = Pose(
            o.x + (c * vx - s * vy) * dt,
            o.y + (s * vx + c * vy) * dt,
            normalize_angle(o.heading + w * dt),
        )
        # The filter: the same motion from its field pose, and its Jacobian.
        th = float(x[2]) + 0.5 * w * dt
        c, s = math.cos(th), math.sin(th)
        x[0] += (c * vx - s * vy) * dt
        x[1] += (s * vx + c * vy) * dt
        x[2] = normalize_angle(float(x[2]) + w * dt)
        f = self._f
        f[0, 2] = (-s * vx - c * vy) * dt
        f[1, 2] = (c * vx - s * vy) * dt
        f[0, 3] = s * vx * dt
        f[1, 3] = -c * vx * dt
        f[2, 4] = -vx * dt
        self._p = f @ self._p @ f.T
        self._p[_DIAG] += self._q_per_m * ds

    def _correct(self, t_s: float, fix: Fix) -> None:
        p = self.params
        self.fixes += 1
        # The fix carried from its time of validity to now by the motion of the last tick.
        late = max(0.0, t_s - fix.t_s)
        vx, vy, w = self._v
        c, s = math.cos(fix.pose.heading), math.sin(fix.pose.heading)
        z = np.array(
            [
                fix.pose.x + (c * vx - s * vy) * late,
                fix.pose.y + (s * vx + c * vy) * late,
                normalize_angle(fix.pose.heading + w * late),
            ]
        )
        sigma = p.position_sigma_m.get(fix.quality, p.position_sigma_m[FixQuality.GPS])
        r_pos = max(sigma**2, self._scatter_pos)
        r = np.diag([r_pos, r_pos, max(p.heading_sigma_rad**2, self._scatter_head)])
        if not self._started:
            self._start(z, r)
            return
        x = self._x
        y = z - x[:3]
        y[2] = normalize_angle(float(y[2]))
        s_inv = np.linalg.inv(self._p[:3, :3] + r)
        if float(y @ s_inv @ y) > p.gate_sigmas**2:
            self.resets += 1
            self._start(z, r)
            return
        self._scatter_n += 1
        a = max(1.0 / p.scatter_epochs, 1.0 / self._scatter_n)  # a plain mean to begin with
        pos2 = 0.5 * float(y[0] ** 2 + y[1] ** 2) - 0.5 * float(self._p[0, 0] + self._p[1, 1])
        head2 = float(y[2] ** 2) - float(self._p[2, 2])
        self._scatter_pos += a * (max(pos2, 0.0) - self._scatter_pos)
        self._scatter_head += a * (max(head2, 0.0) - self._scatter_head)
        k = self._p[:, :3] @ s_inv
        if not self._straight or self._scatter_n < _SCATTER_FIRST:
            # The biases' model holds on the passes: nothing learnt in a turn, nor before the
            # receiver's scatter is known (a poor receiver believed at first would teach them
            # its scatter).
            k[3:] = 0.0
        x += k @ y
        x[2] = normalize_angle(float(x[2]))
        # Joseph's form (H = [I 0]): (I − KH) P (I − KH)ᵀ + K R Kᵀ, symmetric and positive.
        ikh = _EYE5.copy()
        ikh[:, :3] -= k
        self._p = ikh @ self._p @ ikh.T + k @ r @ k.T

    def _start(self, z: np.ndarray, r: np.ndarray) -> None:
        """A new start at a fix: the filter's pose there, a new odometry frame on it."""
        self._x[:3] = z
        self._p[:3, :] = 0.0
        self._p[:, :3] = 0.0
        self._p[:3, :3] = r
        self.pose = Pose(float(z[0]), float(z[1]), float(z[2]))
        self._started = True


__all__ = ["Fix", "OdometryParams", "WheelOdometry"]
