"""The live control loop: the navigation system on a robot at the control rate, in its own
thread, with a thread-safe command interface for the server.

Requests never wait for the loop and the loop never waits for requests: commands take a short
lock around plain state changes; the tick (a fraction of a millisecond) holds the same lock. The
emergency stop does not wait for the next tick: it engages StopOnEmergency, puts every valve in
neutral and publishes a telemetry frame at once.

A run's mission (``gps``, ``map-rows``, ``follow-rows``) chooses the supervisor's table; with the
camera the embedded simulator gets a row camera on the run's field (the same ``RowCamera``
path as ``rowpilot simulate``), its detections computed on a worker thread so the control tick
stays short. The rows FollowRow maps are stored with the run (``mapped_rows``) and published
as ``mapped_rows`` event frames.

The package, by job: ``loop`` (``ControlLoop``: the robot's set-up, the thread and its tick,
survey capture), ``commands`` (the run's lifecycle and the operator's commands, a mixin of
``ControlLoop``), ``telemetry`` (the telemetry frame and stored dicts, pure), ``recorder`` (the
storage side: the one writer, the run's end statistics) and ``run`` (``LiveRun``).
"""

from rowpilot.live.commands import ControlError
from rowpilot.live.loop import JOYSTICK_TIMEOUT_S, ControlLoop
from rowpilot.live.run import LiveRun

__all__ = ["JOYSTICK_TIMEOUT_S", "ControlError", "ControlLoop", "LiveRun"]
