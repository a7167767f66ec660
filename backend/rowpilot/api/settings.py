"""Server settings, in one place."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rowpilot.behaviours.tracking import SteerOn
from rowpilot.compose import is_embedded


@dataclass(frozen=True)
class ServerSettings:
    """How ``rowpilot serve`` runs.

    Attributes:
        host, port: where uvicorn listens.
        field: the field (a folder under ``fields_dir``, or a path) the robot starts on.
        db_path: the SQLite run store.
        token: the operator token; None: read from, or generated into, ``token_path``.
        token_path: where the generated token is kept (mode 0600).
        fields_dir, surveys_dir: the field folders and the survey files.
        allowed_origins: browser origins allowed on the WebSocket besides the server's own.
        allowed_hosts: ``Host`` names the server answers to besides the listen address,
            ``localhost`` and (listening on all addresses) this machine's addresses; ``*``: any.
        seed: the embedded simulator's seed.
        link_timeout_s: no operator heartbeat this long in autonomous mode stops the robot.
        viewer_port: port of the viser 3D view; None: no 3D view.
        console_dir: the built operator console (``npm run build``), served at ``/``.
        gnss_url: the GNSS receiver's NMEA (``tcp://HOST:PORT``, ``serial://…``, ``udp://…``,
            ``file://…``); None: the embedded simulator's receiver.
        gnss_sim_port: the embedded simulator also serves its receiver's NMEA on this loopback
            TCP port (0: a free one); None: not served.
        can: the CAN bus: ``sim`` (the embedded simulator's controllers on a private virtual
            bus), ``virtual:NAME`` (the same on a named channel), ``direct`` (the embedded
            simulator called directly, no bus), or ``INTERFACE:CHANNEL`` of a real bus
            (``socketcan:can0``: the real robot, which needs ``gnss_url``).
        camera_device: the row camera: a V4L2 device (``/dev/video0``) or a video file; None:
            the embedded simulator's rendered camera (camera missions only).
        camera_file: the row camera's ``camera.toml`` (intrinsics, height, tilt, position);
            None: the paper's camera.
        gnss_timeout_s: in autonomous mode a fix below RTK fixed this long stops the robot.
        gnss_position_timeout_s: in autonomous mode no GNSS position this long stops it.
        roll_compensation: correct the antenna positions for roll and pitch (IMU, or the
            receiver's ``$PSSN,HRP``).
        steer_on: what path following steers on: ``fused`` (the fixes fused with the wheels'
            odometry) or ``gnss`` (each fix as it comes, the paper's); ``behaviours/tracking.py``.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    field: str = "wageningen-2008"
    db_path: Path = Path("rowpilot.sqlite")
    token: str | None = None
    token_path: Path | None = None
    fields_dir: Path = Path("fields")
    surveys_dir: Path = Path("surveys")
    allowed_origins: tuple[str, ...] = ()
    allowed_hosts: tuple[str, ...] = ()
    seed: int = 0
    link_timeout_s: float = 1.0
    viewer_port: int | None = None
    console_dir: Path = Path(__file__).resolve().parents[3] / "frontend" / "dist"
    gnss_url: str | None = None
    gnss_sim_port: int | None = None
    can: str = "sim"
    camera_device: str | None = None
    camera_file: Path | None = None
    gnss_timeout_s: float = 5.0
    gnss_position_timeout_s: float = 1.0
    roll_compensation: bool = True
    steer_on: SteerOn = "fused"

    @property
    def embedded_simulator(self) -> bool:
        """Whether the robot is the embedded simulator (the bus is not a real one)."""
        return is_embedded(self.can)

    @property
    def resolved_token_path(self) -> Path:
        """The token file: beside the database unless set."""
        return self.token_path or self.db_path.with_name(self.db_path.name + ".token")
