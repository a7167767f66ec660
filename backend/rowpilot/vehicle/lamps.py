"""The signal tower (paper §2.1, §3.6): its five lamps, top to bottom, with their colours. A fact
of the platform, shared by OperateLamp, which switches them, and the devices that show them."""

from __future__ import annotations

#: Lamp names, top to bottom, with the colour each has on the tower.
LAMPS = {
    "headland_path_suppressed": "white",
    "emergency": "red",
    "gps_accurate": "green",
    "manual": "yellow",
    "autonomous": "blue",
}
