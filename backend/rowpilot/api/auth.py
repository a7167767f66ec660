"""The operator token: every control call needs ``Authorization: Bearer <token>``.

The token is generated at first start and kept in a file only its owner can read (0600), or
given with ``--token``. A token file others can read is made private again, with a warning.
Telemetry, replay and the emergency stop need no token (safety beats auth; every e-stop is
logged with its source).
"""

from __future__ import annotations

import hmac
import logging
import os
import secrets
import stat
from pathlib import Path

log = logging.getLogger("rowpilot")


def load_or_create_token(path: Path) -> str:
    """The token in ``path``, or a new one written there with mode 0600.

    A token file that group or others may read or write is set to 0600 (one warning): whoever
    read it may hold the token, which the warning says.
    """
    if path.is_file():
        with path.open(encoding="utf-8") as fh:
            mode = stat.S_IMODE(os.fstat(fh.fileno()).st_mode)
            if mode & 0o077:
                os.fchmod(fh.fileno(), 0o600)
                log.warning(
                    "token file %s was open to others (mode %04o): now 0600; delete it for a "
                    "new token if it may have been read",
                    path,
                    mode,
                )
            token = fh.read().strip()
        if token:
            return token
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(24)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        os.fchmod(fh.fileno(), 0o600)
        fh.write(token + "\n")
    return token


def token_matches(header: str | None, token: str) -> bool:
    """Whether an Authorization header carries the token (the scheme's case does not matter,
    RFC 7235 §2.1; constant-time comparison)."""
    scheme, _, credentials = (header or "").strip().partition(" ")
    if scheme.lower() != "bearer":
        return False
    return hmac.compare_digest(credentials.strip().encode(), token.encode())
