"""``camera.toml``: the row camera's intrinsics and mounting (issue 6, paper §2.2).

Flat keys, every one optional (absent keys take the paper's camera, ``CameraParams``'s
defaults)::

    width_px = 659        # image size
    height_px = 494
    fx_px = 380.0         # pinhole intrinsics
    fy_px = 380.0
    cx_px = 329.0
    cy_px = 246.5
    height_m = 0.9        # lens above the ground
    tilt_deg = 37.0       # optical axis from the vertical, looking forward
    x_m = 1.20            # position in the vehicle frame (x forward, y left, robot middle)
    y_m = 0.0
    roll_deg = 0.0        # rolled about the forward axis, right side down (uneven mounting)

Errors name the file, the line and the key, as the field files' do (``FieldError``'s form).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from rowpilot.field.errors import FieldError, Where
from rowpilot.sensors.camera import CameraParams

#: Every key of camera.toml and its type.
CAMERA_KEYS: dict[str, type] = {f.name: type(f.default) for f in fields(CameraParams)}
#: The top border's ray must meet the ground at least this far below the horizon.
HORIZON_MARGIN_DEG = 1.0


class CameraConfigError(FieldError):
    """An invalid camera.toml: ``<file>[:<line>]: <what is wrong>``."""


def _line_of_key(text: str, key: str) -> int | None:
    for lineno, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"\s*{re.escape(key)}\s*=", line):
            return lineno
    return None


def parse_camera(text: str, display: str) -> CameraParams:
    """Parse camera.toml's text; ``display`` names the file in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise CameraConfigError(
            Where(display, int(m.group(1)) if m else None), f"invalid TOML: {exc}"
        ) from None
    values: dict[str, int | float] = {}
    where: dict[str, Where] = {}
    for key, value in data.items():
        here = Where(display, _line_of_key(text, key))
        if key not in CAMERA_KEYS:
            known = ", ".join(CAMERA_KEYS)
            raise CameraConfigError(here, f"unknown key {key!r} (known: {known})")
        if CAMERA_KEYS[key] is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise CameraConfigError(here, f"{key} must be an integer, not {value!r}")
        else:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise CameraConfigError(here, f"{key} must be a number, not {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise CameraConfigError(here, f"{key} must be a finite number, not {value!r}")
        values[key] = value
        where[key] = here
    cam = CameraParams(**values)  # type: ignore[arg-type]
    _check(cam, lambda key: where.get(key, Where(display)))
    return cam


def _check(cam: CameraParams, where_of: Callable[[str], Where]) -> None:
    """Refuse a camera that cannot be (an image smaller than 16 px, a lens under the ground, an
    optical axis at or above the horizontal, a top border that sees the horizon)."""

    def fail(key: str, message: str) -> None:
        raise CameraConfigError(where_of(key), message)

    for key in ("width_px", "height_px"):
        if not 16 <= getattr(cam, key) <= 100_000:
            fail(key, f"{key} must be between 16 and 100000, not {getattr(cam, key)}")
    for key in ("fx_px", "fy_px"):
        if getattr(cam, key) <= 0.0:
            fail(key, f"{key} must be positive, not {getattr(cam, key)!r}")
    if not 0.0 <= cam.cx_px <= cam.width_px:
        fail("cx_px", f"cx_px {cam.cx_px!r} lies outside the image (0 to width_px {cam.width_px})")
    if not 0.0 <= cam.cy_px <= cam.height_px:
        fail(
            "cy_px", f"cy_px {cam.cy_px!r} lies outside the image (0 to height_px {cam.height_px})"
        )
    if not 0.0 < cam.height_m <= 10.0:
        fail("height_m", f"height_m must be above 0 and at most 10 m, not {cam.height_m!r}")
    if not 0.0 <= cam.tilt_deg < 90.0:
        fail("tilt_deg", f"tilt_deg must be at least 0 and below 90, not {cam.tilt_deg!r}")
    half_fov = math.degrees(math.atan2(cam.cy_px, cam.fy_px))
    if cam.tilt_deg + half_fov >= 90.0 - HORIZON_MARGIN_DEG:
        fail(
            "tilt_deg",
            f"the image's top border sees the horizon: tilt_deg {cam.tilt_deg!r} + "
            f"{half_fov:.1f}° above the optical axis must stay below "
            f"{90.0 - HORIZON_MARGIN_DEG:.0f}°",
        )
    if not -20.0 <= cam.roll_deg <= 20.0:
        fail("roll_deg", f"roll_deg must be within ±20°, not {cam.roll_deg!r}")
    for key in ("x_m", "y_m"):
        if abs(getattr(cam, key)) > 10.0:
            fail(key, f"{key} must be within 10 m of the robot middle, not {getattr(cam, key)!r}")


def load_camera(path: Path | str) -> CameraParams:
    """Read a camera.toml file."""
    path = Path(path)
    if not path.is_file():
        raise CameraConfigError(Where(str(path)), "file is missing")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CameraConfigError(Where(str(path)), f"not UTF-8 text ({exc.reason})") from None
    return parse_camera(text, str(path))


def camera_toml(cam: CameraParams, comment: str = "") -> str:
    """A camera.toml holding every key of ``cam`` (``load_camera`` reads it back as ``cam``)."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    for f in fields(CameraParams):
        value = getattr(cam, f.name)
        lines.append(f"{f.name} = {int(value) if f.type in (int, 'int') else float(value)!r}")
    return "\n".join(lines) + "\n"
