"""One control tick of the navigation system: the reactive layer's behaviours, coordinated by
the supervisor (Table 1), on the mission of the deliberate layer.

Order within a tick: the Check behaviours perceive, and FollowRow takes in the camera's new images
(its line m, RowFitted, is a perception of the ``follow-rows`` mission); the supervisor releases
and suppresses by the mission's table; the mission notes passes begun and completed
(``Mission.note_progress``); the released behaviours step; the supervisor arbitrates the wheel
setpoints; the vehicle model maps them to four wheels; WheelAngleControl,
WheelSpeedControl, OperateHitch and OperateLamp act. No behaviour calls another.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from shapely.geometry import Polygon

from rowpilot.behaviours.base import Behaviour, Decided, Mover
from rowpilot.behaviours.check_actuator import CheckActuatorInMidField
from rowpilot.behaviours.check_rows import CheckRowsInViewOfCam
from rowpilot.behaviours.follow_headland_path import FollowHeadlandPath, HeadlandParams
from rowpilot.behaviours.follow_path import FollowPath, FollowPathParams
from rowpilot.behaviours.follow_row import FollowRow, FollowRowParams, RowPoint
from rowpilot.behaviours.listen_remote import Listen2RemoteControl
from rowpilot.behaviours.operate_hitch import OperateHitch
from rowpilot.behaviours.operate_lamp import OperateLamp
from rowpilot.behaviours.stop_on_emergency import EmergencyParams, StopOnEmergency
from rowpilot.behaviours.stop_outside_field import StopOutsideField
from rowpilot.behaviours.tracking import SteerOn
from rowpilot.behaviours.wheel_control import WheelAngleControl, WheelSpeedControl
from rowpilot.events import Event
from rowpilot.field.model import polygon_xy
from rowpilot.geometry.polygon import point_in_ring
from rowpilot.gnss_policy import GnssGate, GnssPolicy
from rowpilot.planning.mission import Mission
from rowpilot.planning.route import grown_region
from rowpilot.robot import Actuation, Motion, Sensed
from rowpilot.sensors.camera import CameraParams, rows_area
from rowpilot.supervisor import (
    MISSIONS,
    WHEEL_SETPOINT_BEHAVIOURS,
    MissionKind,
    MissionSpec,
    Supervisor,
)
from rowpilot.vehicle.hitch import lowering_s
from rowpilot.vehicle.kinematics import STOP, DriveCommand, wheel_setpoints
from rowpilot.vehicle.params import VehicleParams


@dataclass(frozen=True, slots=True)
class NavigatorParams:
    """Settings of the navigation system.

    Attributes:
        speed_mps: speed setpoint of the autonomous run (0.3 m/s in the paper).
        mission: ``gps``, ``map-rows`` or ``follow-rows`` (``supervisor.MISSIONS``).
        follow_path: FollowPath settings.
        headland: FollowHeadlandPath settings.
        follow_row: FollowRow settings.
        emergency: StopOnEmergency timeouts.
        gnss: the graded GNSS policy (``gnss_policy``): with ``hold`` StopOnEmergency does not
            stop the robot for a degraded fix (it stands already), only for a lost position.
        steer_on: what FollowPath and FollowHeadlandPath steer on: ``fused``, the fixes fused
            with the wheels' odometry, or ``gnss``, each fix as it comes (the paper's);
            ``behaviours/tracking.py``.
    """

    speed_mps: float = 0.3
    mission: MissionKind = "gps"
    follow_path: FollowPathParams = field(default_factory=FollowPathParams)
    headland: HeadlandParams = field(default_factory=HeadlandParams)
    follow_row: FollowRowParams = field(default_factory=FollowRowParams)
    emergency: EmergencyParams = field(default_factory=EmergencyParams)
    gnss: GnssPolicy = field(default_factory=GnssPolicy)
    steer_on: SteerOn = "fused"


@dataclass(frozen=True, slots=True)
class MappedRowPoint:
    """A row position FollowRow added to C, with the pass it was mapped on (the mapped rows of
    the ``map-rows`` and ``follow-rows`` missions)."""

    pass_index: int
    point: RowPoint


Ring = list[tuple[float, float]]


def _no_go(mission: Mission | None) -> list[Ring]:
    """The no-go zones' rings, which StopOutsideField treats as outside."""
    if mission is None:
        return []
    return [
        [(float(x), float(y)) for x, y in polygon_xy(z).tolist()]
        for z in getattr(mission.field, "no_go", ())
    ]


def _rings(mission: Mission | None) -> tuple[Ring, list[Ring]]:
    """The main field's ring and the rings StopOutsideField tests (empty without a mission)."""
    if mission is None:
        return [], []
    field_ = mission.field
    main_ring: Ring = [(float(x), float(y)) for x, y in polygon_xy(field_.main).tolist()]
    # field ∪ headlands: one merged ring when they form one polygon (the usual case: a third of
    # the point-in-polygon work), else the three rings.
    # The paper's remedy where no fence or ditch bounds the field (§5): StopOutsideField works
    # on the field and headlands grown by the boundary margin.
    region = grown_region(field_)
    margin = field_.settings.margin_m
    if isinstance(region, Polygon) and not region.interiors:
        return main_ring, [[(float(x), float(y)) for x, y in polygon_xy(region).tolist()]]
    if margin > 0.0:
        parts = [g for g in getattr(region, "geoms", [region]) if isinstance(g, Polygon)]
        return main_ring, [[(float(x), float(y)) for x, y in polygon_xy(g).tolist()] for g in parts]
    heads = [[(float(x), float(y)) for x, y in polygon_xy(h).tolist()] for h in field_.headlands]
    return main_ring, [main_ring, *heads]


class Navigator:
    """The reactive and supervisory layers over a mission."""

    def __init__(
        self,
        mission: Mission | None,
        vehicle: VehicleParams,
        camera: CameraParams,
        dt_s: float,
        params: NavigatorParams | None = None,
    ) -> None:
        self.params = p = params or NavigatorParams()
        self.mission = mission
        self.vehicle = vehicle
        self.dt_s = dt_s
        main_ring, rings = _rings(mission)
        self.check_actuator = CheckActuatorInMidField(main_ring, vehicle)
        spacing = mission.field.settings.row_spacing_m if mission is not None else 0.5
        self.check_rows = CheckRowsInViewOfCam(main_ring, rows_area(camera, spacing))
        self.follow_path = FollowPath(
            mission, vehicle, dt_s, p.speed_mps, p.follow_path, p.steer_on
        )
        self.follow_headland = FollowHeadlandPath(
            mission, vehicle, dt_s, p.speed_mps, p.headland, p.steer_on
        )
        self.mission_spec: MissionSpec = MISSIONS[p.mission]
        self.follow_row = FollowRow(
            vehicle, camera, dt_s, p.speed_mps, p.follow_row, self.mission_spec.row_frame
        )
        self.remote = Listen2RemoteControl()
        self.stop_outside = StopOutsideField(rings, vehicle, exclusions=_no_go(mission))
        emergency = p.emergency
        if p.gnss.degraded == "hold":
            emergency = replace(emergency, gnss_degraded_stop_s=None)
        self.stop_emergency = StopOnEmergency(emergency)
        self.gnss = GnssGate(p.gnss)
        self.hitch = OperateHitch(vehicle)
        self.lamp = OperateLamp()
        self.wheel_speed = WheelSpeedControl(vehicle, dt_s)
        self.wheel_angle = WheelAngleControl(vehicle, dt_s)
        behaviours: list[Behaviour] = [
            self.check_actuator,
            self.check_rows,
            self.follow_path,
            self.follow_headland,
            self.follow_row,
            self.remote,
            self.stop_outside,
            self.stop_emergency,
            self.hitch,
            self.lamp,
            self.wheel_speed,
            self.wheel_angle,
        ]
        by_name = {b.name: b for b in behaviours}
        self.supervisor = Supervisor(by_name, self.mission_spec)
        self._behaviours = behaviours
        # The behaviours that move the wheels, stepped in their declared order of precedence.
        self._movers = [m for n in WHEEL_SETPOINT_BEHAVIOURS if isinstance(m := by_name[n], Mover)]
        assert len(self._movers) == len(WHEEL_SETPOINT_BEHAVIOURS), "every mover is a Mover"
        self.events: list[Event] = []
        self._prev_angles = (0.0, 0.0, 0.0, 0.0)
        self.paused = False
        #: Hold the robot until the hitch is down (set when a run begins or resumes): the hoe
        #: works from the field's edge, or from where the run stopped, not a lowering time on.
        self.hold_for_hoe = False
        self._mapped: list[MappedRowPoint] = []
        #: Row positions FollowRow added that lay beyond the main field, left out of the map.
        self.mapped_beyond_field = 0

    def take_mapped_rows(self) -> list[MappedRowPoint]:
        """The row positions mapped since the last call (empty unless the mission maps rows)."""
        out, self._mapped = self._mapped, []
        return out

    def set_mission(self, mission: Mission | None) -> None:
        """Take on a new mission (or none): the field-dependent behaviours follow it."""
        self.mission = mission
        main_ring, rings = _rings(mission)
        self.check_actuator.ring = main_ring
        self.check_rows.ring = main_ring
        self.stop_outside.rings = rings
        self.stop_outside.exclusions = _no_go(mission)
        self.follow_path.mission = mission
        self.follow_headland.mission = mission
        if mission is not None:
            mission.reset_progress()
        self.paused = False

    def _hoe_entering(self, sensed: Sensed, cmd: DriveCommand) -> bool:
        """Whether the hoe reaches the next pass's start within the hitch's full lowering time
        at the commanded speed (and one control period more)."""
        pose, mission, v = sensed.pose, self.mission, self.vehicle
        if pose is None or mission is None or self.paused or cmd.speed_mps <= 0.0:
            return False
        hoe = pose.transform(v.hoe_x_m, v.hoe_y_m)
        lead_m = cmd.speed_mps * (lowering_s(v) + self.dt_s)
        return mission.entry_ahead(hoe, pose.heading, lead_m)

    def tick(self, sensed: Sensed) -> Actuation:
        """One control tick."""
        autonomous = sensed.remote.autonomous
        sup = self.supervisor
        prev_auto, prev_act, prev_rows = sup.perception
        self.stop_emergency.autonomous = autonomous
        if autonomous != prev_auto:
            # A mode change first releases the perception behaviours of the new mode (Table 1).
            self.events.extend(
                sup.update(sensed.t_s, autonomous, prev_act, prev_rows, sup.row_fitted)
            )
        if self.mission is not None and self.mission.plan.in_cells:
            # A field in cells: the hoe is in mid-field in the part the current pass works.
            ring = self.mission.cell_ring(self.mission.current)
            if ring is not None and ring != self.check_actuator.ring:
                self.check_actuator.ring = ring
                self.check_rows.ring = ring
        act = self.check_actuator.step(sensed) if self.check_actuator.released else False
        rows = self.check_rows.step(sensed) if self.check_rows.released else False
        fitted = False
        if self.mission_spec.camera and self.follow_row.released:
            fitted = self.follow_row.perceive(sensed, rows)
            new = self.follow_row.take_new_points()
            if new and self.mission_spec.map_rows and self.mission is not None:
                k = self.mission.current
                # The row map holds the crop rows of the main field: a position seen beyond its
                # edge (the near border as the run begins before the edge) is no crop row.
                ring = self.check_actuator.ring
                kept = [q for q in new if not ring or point_in_ring(q.x, q.y, ring)]
                self.mapped_beyond_field += len(new) - len(kept)
                self._mapped.extend(MappedRowPoint(k, q) for q in kept)
        self.events.extend(sup.update(sensed.t_s, autonomous, act, rows, fitted))
        if autonomous and self.mission is not None:
            pose = sensed.pose
            hoe = pose.transform(self.vehicle.hoe_x_m, self.vehicle.hoe_y_m) if pose else None
            self.events.extend(
                self.mission.note_progress(sensed.t_s, pose, hoe, act, prev_act and prev_auto)
            )
        limit = self.gnss.step(sensed.t_s, sensed.gnss_quality, sensed.pose is not None)
        self.events.extend(self.gnss.take_events())
        # Held by the GNSS policy, the robot stands: a degraded position (a float fix scatters
        # by decimetres) cannot tell StopOutsideField whether its contour is out, and the robot
        # cannot leave.
        self.stop_outside.standing_blind = autonomous and limit == 0.0
        # Driving to where a resumed run's work stopped, the hoe stays up (the robot waits
        # while it rises: a hoe in the soil is not dragged along, nor backwards) and the hold
        # for the hoe waits: it holds once the hoe is back there.
        joining = self.follow_path.join_at_m is not None
        raising = joining and not self.hitch.is_up(sensed)
        self.follow_path.holding = (
            self.paused
            or (self.hold_for_hoe and not joining)
            or raising
            or self.stop_outside.standing_blind
        )
        outputs: dict[str, Motion | None] = {}
        for mover in self._movers:
            if mover.released:
                outputs[mover.name] = mover.step(sensed)
        winner, motion, events = sup.arbitrate(sensed.t_s, outputs)
        self.events.extend(events)
        for b in self._behaviours:
            self.events.extend(b.take_events())
        cmd = motion.command if motion is not None else STOP
        entering = self._hoe_entering(sensed, cmd) if autonomous else False
        # Held until the hoe is down; a robot whose hoe is neither in the main field nor about
        # to enter it (in a turn) has nothing to wait for. Without a position yet it waits.
        joining = self.follow_path.join_at_m is not None  # (FollowPath may have got there)
        if (
            self.hold_for_hoe
            and not joining
            and autonomous
            and sensed.pose is not None
            and (not (act or entering) or self.hitch.is_down(sensed))
        ):
            self.hold_for_hoe = False
        stopping = winner in ("StopOnEmergency", "StopOutsideField")
        if (self.paused or (self.hold_for_hoe and not joining) or raising) and not stopping:
            cmd = DriveCommand(0.0, cmd.front_angle_rad, cmd.rear_angle_rad)
        elif autonomous and limit is not None and abs(cmd.speed_mps) > limit and not stopping:
            # The GNSS policy: a degraded fix holds the robot (or slows it) until RTK is back.
            speed = math.copysign(limit, cmd.speed_mps)
            cmd = DriveCommand(speed, cmd.front_angle_rad, cmd.rear_angle_rad)
        # Keep each wheel near its measured angle (or the last setpoint of a silent wheel).
        prev = self._prev_angles
        w = sensed.wheels
        measured = (
            w[0].angle_rad if w[0] is not None else prev[0],
            w[1].angle_rad if w[1] is not None else prev[1],
            w[2].angle_rad if w[2] is not None else prev[2],
            w[3].angle_rad if w[3] is not None else prev[3],
        )
        setpoints = wheel_setpoints(cmd, self.vehicle, measured)
        self._prev_angles = setpoints.angles_rad
        decided = Decided(
            setpoints,
            act_in_mid_field=act,
            hoe_entering=entering,
            headland_path_suppressed=self.follow_headland.suppressed,
            # The paper's red lamp shows the remote's emergency button; it shows every active
            # emergency source here, so people at the robot see any emergency stop.
            emergency=sensed.remote.emergency or self.stop_emergency.engaged,
            gnss_working=self.gnss.working,
            hoe_held_up=joining,
        )
        steer = self.wheel_angle.step(sensed, decided)
        drive = self.wheel_speed.step(sensed, decided)
        hitch = self.hitch.step(sensed, decided)
        lamps = self.lamp.step(sensed, decided)
        return Actuation(steer, drive, hitch, lamps, setpoints, winner, motion, cmd)
