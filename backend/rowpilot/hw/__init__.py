"""The protocols of the real robot (paper §2.2): NMEA 0183 from the dual-antenna receiver and
the ISO 11783-style CAN bus of the wheel modules, hitch and lamps.

Pure codecs and the I/O around them are kept apart:

* :mod:`rowpilot.hw.nmea` — NMEA 0183 sentences both ways and the streaming reader (pure);
* :mod:`rowpilot.hw.streams` — byte streams: serial port, TCP client, UDP, file; URLs;
* :mod:`rowpilot.hw.gnss` — :class:`~rowpilot.hw.gnss.NmeaGnssSource`, a
  :class:`~rowpilot.sensors.gnss.GnssSource` over a stream, :func:`~rowpilot.hw.gnss.open_gnss`;
* :mod:`rowpilot.hw.can_bus` — the CAN message set: identifiers and payloads (pure);
* :mod:`rowpilot.hw.can_nodes` — python-can nodes: the navigation computer's adapters
  (:class:`~rowpilot.hw.can_nodes.CanWheelModules`, :class:`~rowpilot.hw.can_nodes.CanImplements`,
  :class:`~rowpilot.hw.can_nodes.CanImu`);
* :mod:`rowpilot.hw.robot` — the robot over them (``HardwareRobot``).

The far side of these protocols, the simulated receiver and controllers, is ``rowpilot.sim``'s
(``sim/nmea_receiver.py``, ``sim/can_nodes.py``, ``sim/protocol_robot.py``): nothing here
imports the simulator.

See docs/hardware.md.
"""
