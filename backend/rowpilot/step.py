"""The control step: what the robot does every control period, served or simulated.

One step is sense → the navigation system (the behaviours, and the supervisor that releases and
suppresses them by Table 1) → actuate: the tick's :class:`~rowpilot.robot.Sensed` is taken from
the robot once, the navigator turns it into one :class:`~rowpilot.robot.Actuation`, and the robot
holds those setpoints. Then the world moves on one control period (:func:`advance`: the
simulator's dynamics and sensors; nothing for a real robot, whose world moves by itself). Both
``rowpilot serve`` (``live.ControlLoop.tick``, paced by the wall clock) and ``rowpilot simulate``
(``headless.simulation.Simulation``, as fast as it runs) step through here in this order, on the
robot's own clock (``Robot.now``), so the headless figures measure what the served robot runs.
What each does around the step — telemetry and storage; the run's samples (:func:`record`) —
happens between the step and the advance, where the robot stands as it was sensed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rowpilot.behaviours.tracking import steering_pose
from rowpilot.geometry import Pose
from rowpilot.navigator import Navigator
from rowpilot.robot import Actuation, RemoteControl, Robot, Sensed
from rowpilot.runs.stats import Samples


@dataclass(frozen=True, slots=True)
class Step:
    """One control step's input and output.

    Attributes:
        sensed: what the robot sensed.
        actuation: the setpoints the navigation system gave for it, which the robot now holds.
    """

    sensed: Sensed
    actuation: Actuation


def control_step(
    robot: Robot,
    navigator: Navigator,
    remote: RemoteControl,
    link_age_s: float = 0.0,
    console_estop: bool = False,
) -> Step:
    """Sense, run the navigation system on it, and actuate.

    Args:
        robot: the robot, simulated or real (``robot.Robot``).
        navigator: the navigation system.
        remote: the operator's remote control as it stands this tick.
        link_age_s: how long since the operator's console was last heard from (0 headless).
        console_estop: the console's emergency stop is engaged.
    """
    sensed = robot.sense(remote, link_age_s, console_estop)
    act = navigator.tick(sensed)
    robot.actuate(act)
    return Step(sensed, act)


def advance(robot: Robot) -> None:
    """The world moves on one control period (the step's setpoints held meanwhile)."""
    robot.advance_period()


def record(
    samples: Samples,
    done: Step,
    navigator: Navigator,
    truth: Pose,
    speed_mps: float,
    true_errors: tuple[float, float] = (math.nan, math.nan),
    true_row_errors: tuple[float, float] = (math.nan, math.nan),
) -> None:
    """Append what a step did to the samples: the pose as the robot sensed it (the one path
    following steers on: ``behaviours/tracking.py``) and as it
    was (``truth``: the simulator's; the estimate where none is known), the behaviour that
    drove, the errors to its path (and the true ones, where the simulator knows them)."""
    sensed, act, s = done.sensed, done.actuation, samples
    est = steering_pose(sensed, navigator.params.steer_on)
    m = act.motion
    mission = navigator.mission
    s.t.append(sensed.t_s)
    s.x.append(truth.x)
    s.y.append(truth.y)
    s.heading.append(truth.heading)
    s.est_x.append(est.x if est else math.nan)
    s.est_y.append(est.y if est else math.nan)
    s.est_heading.append(est.heading if est else math.nan)
    s.speed.append(speed_mps)
    s.behaviour.append(act.transmitted or "")
    s.pass_index.append(mission.current if mission else -1)
    s.act_in_mid_field.append(navigator.check_actuator.act_in_mid_field)
    s.rows_in_view.append(navigator.check_rows.rows_in_view)
    s.lateral_error.append(m.lateral_error_m if m else math.nan)
    s.heading_error.append(m.heading_error_rad if m else math.nan)
    s.true_lateral_error.append(true_errors[0])
    s.true_heading_error.append(true_errors[1])
    s.gnss_quality.append(sensed.gnss_quality.value)
    s.turning.append(navigator.follow_headland.path is not None)
    line = navigator.follow_row.line
    s.row_lateral_error.append(line.lateral_error_m if line else math.nan)
    s.row_heading_error.append(line.heading_error_rad if line else math.nan)
    s.row_fitted.append(line is not None)
    s.true_row_lateral_error.append(true_row_errors[0])
    s.true_row_heading_error.append(true_row_errors[1])
    s.hitch_height.append(sensed.hitch_height_m)
