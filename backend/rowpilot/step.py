"""The control step: what the robot does every control period, served or simulated.

One step is sense → the navigation system (the behaviours, and the supervisor that releases and
suppresses them by Table 1) → actuate: the tick's :class:`~rowpilot.robot.Sensed` is taken from
the robot once, the navigator turns it into one :class:`~rowpilot.robot.Actuation`, and the robot
holds those setpoints. Then the world moves on one control period (:func:`advance`: the
simulator's dynamics and sensors; nothing for a real robot, whose world moves by itself). Both
``rowpilot serve`` (``live.ControlLoop.tick``, paced by the wall clock) and ``rowpilot simulate``
(``sim.simulation.Simulation``, as fast as it runs) step through here in this order, on the robot's
own clock (``Robot.now``), so the headless figures measure what the served robot runs. What each
does around the step — telemetry and storage, the report's samples — happens between the step and
the advance, where the robot stands as it was sensed.
"""

from __future__ import annotations

from dataclasses import dataclass

from rowpilot.navigator import Navigator
from rowpilot.robot import Actuation, RemoteControl, Robot, Sensed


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
    act = navigator.tick(sensed, robot.hitch_height_m)
    robot.actuate(act)
    return Step(sensed, act)


def advance(robot: Robot) -> None:
    """The world moves on one control period (the step's setpoints held meanwhile)."""
    robot.advance_period()
