"""The dual-antenna RTK-DGPS receiver (paper §2.2, §5): its readings as the robot's pose.

The robot carried a Septentrio PolARx2eH receiver with two antennas: antenna 1 gives the
position, the baseline between the two the heading; specified accuracy 1–2 cm in position and
0.3° (1σ) in heading. The antennas sit about 2 m above the soil and the robot position was not
corrected for roll (§5), so tilting the robot moves the measured position; Rowpilot corrects
it with a measured roll and pitch (:class:`GnssPose`, :func:`pose_from_reading`).

Design: real hardware (an NMEA 0183 receiver behind a serial port) and :class:`GnssSim` deliver
the same :class:`GnssReading` through the same :class:`GnssSource` interface, so navigation
never knows which one it has. Readings are in WGS84, like a receiver's output, and
:func:`pose_from_reading` is the one place that turns a reading into a field-frame pose.

Tilt conventions (vehicle frame x forward, y left, z up; right-handed rotations):

* roll about x, positive = left side up. The 2 m-high antennas then move to the RIGHT (−y) by
  about 2 m · sin(roll): 17.4 cm at 5°.
* pitch about y, positive = nose DOWN (downhill). The antennas then move FORWARD (+x) by about
  2 m · sin(pitch).

The antenna position in the field frame is ``pose + Rz(heading) · Ry(pitch) · Rx(roll) · lever``.

The reading type and the interfaces it comes through are in ``sensors/gnss_reading.py``, the
simulated receiver (its sampling and error models) in ``sensors/gnss_sim.py``; this module turns
readings into poses (:func:`pose_from_reading`, :class:`GnssPose`) and re-exports the rest, so
that ``rowpilot.sensors.gnss`` stays the one import.
"""

from __future__ import annotations

import math
from typing import cast

from rowpilot.geometry.angles import normalize_angle
from rowpilot.geometry.frame import FieldFrame, GeoPoint
from rowpilot.geometry.pose import Pose
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss_reading import (
    EpochAttitude,
    EpochSource,
    GnssReading,
    GnssSource,
    is_good,
    tilted,
)
from rowpilot.sensors.gnss_sim import Dropout, GnssSim, GnssSimParams
from rowpilot.sensors.imu import AttitudeSource
from rowpilot.sensors.odometry import Fix
from rowpilot.vehicle.params import VehicleParams


def pose_from_reading(
    reading: GnssReading,
    frame: FieldFrame,
    vehicle: VehicleParams,
    roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
) -> Pose | None:
    """The field-frame pose of the robot middle that a reading implies (navigation's side).

    Antenna 1's position is converted to the field frame and its lever arm, tilted by the
    measured roll and pitch and rotated by the measured heading, is subtracted: the point on
    the ground under the robot middle (roll compensation, the paper's first item of further
    research, §5). With roll and pitch 0 — the paper's robot, which measured neither — only the
    horizontal lever arm (x, y) is subtracted, so a tilted robot's pose is off by about the
    antenna height times the sine of the tilt (17.4 cm at 5°). The vehicle heading is the
    baseline's field heading ``π/2 − radians(heading_deg)`` minus the tilted baseline's
    direction in the vehicle frame (zero for the default antennas, which lie on the x axis),
    normalised to [−π, π).

    No meridian convergence correction is needed: the field frame is a local transverse
    Mercator centred on the field, whose grid north equals true north at the field centre and
    differs by only ≈ 0.01° per km east or west of it.

    Args:
        reading: a receiver or simulator reading.
        frame: the field frame.
        vehicle: where the antennas sit on the robot.
        roll_rad: measured roll (positive = left side up), 0 if unknown.
        pitch_rad: measured pitch (positive = nose down), 0 if unknown.

    Returns:
        The pose, or None when the reading has no position or no heading.
    """
    if not (reading.has_position and reading.has_heading):
        return None
    x, y = frame.point_to_local(GeoPoint(reading.lat_deg, reading.lon_deg))
    a1, a2 = vehicle.antenna1, vehicle.antenna2
    if roll_rad == 0.0 and pitch_rad == 0.0:
        ax, ay = a1[0], a1[1]
        bx, by = a2[0] - a1[0], a2[1] - a1[1]
    else:
        cr, sr = math.cos(roll_rad), math.sin(roll_rad)
        cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
        ax, ay, _ = tilted(a1, cr, sr, cp, sp)
        bx, by, _ = tilted((a2[0] - a1[0], a2[1] - a1[1], a2[2] - a1[2]), cr, sr, cp, sp)
    baseline_rad = math.atan2(by, bx)
    heading = normalize_angle(math.pi / 2.0 - math.radians(reading.heading_deg) - baseline_rad)
    c, s = math.cos(heading), math.sin(heading)
    return Pose(float(x) - (c * ax - s * ay), float(y) - (s * ax + c * ay), heading)


class GnssPose:
    """Navigation's reading of the receiver: the latest pose, fix quality and fix time from
    the readings, corrected for roll and pitch (the one place both robots, simulated and
    hardware, turn readings into ``Sensed``'s pose).

    The attitude of a reading is the receiver's own when its epoch carries it (``$PSSN,HRP``
    roll and pitch), else the attitude source's latest at the reading's time of validity;
    each angle separately, so a two-antenna
    receiver's pitch goes with an IMU's roll. Without either the reading is used as the paper
    did, uncorrected (counted in ``uncompensated``).

    Args:
        frame: the field frame.
        vehicle: where the antennas sit.
        attitude: the IMU, if any.
        roll_compensation: False: never correct (the paper's robot).
    """

    def __init__(
        self,
        frame: FieldFrame,
        vehicle: VehicleParams,
        attitude: AttitudeSource | None = None,
        *,
        roll_compensation: bool = True,
    ) -> None:
        self.frame = frame
        self.vehicle = vehicle
        self.attitude = attitude
        self.roll_compensation = roll_compensation
        self.pose: Pose | None = None
        self.quality = FixQuality.NONE
        self.last_fix_t_s = -math.inf
        self.last_reading: GnssReading | None = None
        #: The roll and pitch the last pose was corrected with (0, 0 when it was not).
        self.roll_rad = 0.0
        self.pitch_rad = 0.0
        self.compensated = 0
        self.uncompensated = 0
        self._epoch_types: dict[type, bool] = {}
        #: The fixes (poses with their time and quality) the last :meth:`update` took.
        self.new_fixes: list[Fix] = []

    def update(self, source: GnssSource, now_s: float) -> list[GnssReading]:
        """Take the readings that have arrived by ``now_s``; returns them."""
        self.new_fixes = []
        kind = type(source)
        epochs = self._epoch_types.get(kind)
        if epochs is None:  # a runtime protocol check costs microseconds: once per type
            epochs = self._epoch_types[kind] = isinstance(source, EpochSource)
        pairs: list[tuple[EpochAttitude | None, GnssReading]] = (
            cast(EpochSource, source).poll_epochs(now_s)
            if epochs
            else [(None, r) for r in source.poll(now_s)]
        )
        for epoch, r in pairs:
            self.take(r, epoch)
        return [r for _, r in pairs]

    def take(self, r: GnssReading, epoch: EpochAttitude | None = None) -> None:
        """Use one reading (with its epoch, if it has one)."""
        self.last_reading = r
        self.quality = r.quality
        roll, pitch = self._tilt_of(epoch, r.t_s) if r.has_position else (0.0, 0.0)
        est = pose_from_reading(r, self.frame, self.vehicle, roll, pitch)
        if est is not None:
            self.pose = est
            self.new_fixes.append(Fix(r.t_s, est, r.quality))
            self.last_fix_t_s = r.t_s
            self.roll_rad, self.pitch_rad = roll, pitch
        elif not r.has_position:
            self.pose = None

    def _tilt_of(self, epoch: EpochAttitude | None, t_s: float) -> tuple[float, float]:
        if not self.roll_compensation:
            return 0.0, 0.0
        roll = math.radians(epoch.roll_deg) if epoch is not None else math.nan
        pitch = math.radians(epoch.pitch_deg) if epoch is not None else math.nan
        if not (math.isfinite(roll) and math.isfinite(pitch)) and self.attitude is not None:
            imu = self.attitude.latest(t_s)
            if imu is not None:
                roll = roll if math.isfinite(roll) else imu.roll_rad
                pitch = pitch if math.isfinite(pitch) else imu.pitch_rad
        if not (math.isfinite(roll) and math.isfinite(pitch)):
            self.uncompensated += 1
            return 0.0, 0.0
        self.compensated += 1
        return roll, pitch


__all__ = [
    "Dropout",
    "EpochAttitude",
    "EpochSource",
    "GnssPose",
    "GnssReading",
    "GnssSim",
    "GnssSimParams",
    "GnssSource",
    "is_good",
    "pose_from_reading",
]
