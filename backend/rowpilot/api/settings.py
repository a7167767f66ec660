"""Server settings, in one place."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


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
        seed: the embedded simulator's seed.
        link_timeout_s: no operator heartbeat this long in autonomous mode stops the robot.
        viewer_port: port of the viser 3D view; None: no 3D view.
        console_dir: the built operator console (``npm run build``), served at ``/``.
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
    seed: int = 0
    link_timeout_s: float = 1.0
    viewer_port: int | None = None
    console_dir: Path = Path(__file__).resolve().parents[3] / "frontend" / "dist"

    @property
    def resolved_token_path(self) -> Path:
        """The token file: beside the database unless set."""
        return self.token_path or self.db_path.with_name(self.db_path.name + ".token")
