"""The paper's plain-text field folder (§3.1): one WGS84 vertex per line.

    field.txt       main field area ring
    headland1.txt   first headland ring
    headland2.txt   second headland ring
    path.txt        A, B, C, D: begin and end of a first and a second row
    field.toml      optional: name, row_spacing_m, working_width_m, speed_mps, first_turn,
                    boundary_margin_m

Each line holds ``lat lon`` in decimal degrees separated by whitespace or a comma; ``#`` starts a
comment; rings are closed implicitly.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import SETTING_KEYS, FieldDefinition, FieldSettings, Ring, Row
from rowpilot.field.validate import check_lat_lon, check_settings
from rowpilot.geometry import GeoPoint

FIELD_FILE = "field.txt"
HEADLAND_FILES = ("headland1.txt", "headland2.txt")
PATH_FILE = "path.txt"
SETTINGS_FILE = "field.toml"
ROW_LABELS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"

_SETTING_TYPES = {
    "name": str,
    "row_spacing_m": float,
    "working_width_m": float,
    "speed_mps": float,
    "first_turn": str,
    "boundary_margin_m": float,
    "gnss_degraded": str,
    "gnss_slow_mps": float,
    "gnss_fixed_s": float,
}


def _parse_number(text: str, what: str, where: Where) -> float:
    try:
        value = float(text)
    except ValueError:
        raise FieldError(where, f"{what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise FieldError(where, f"{what} {text!r} is not a finite number")
    return value


def parse_vertices(text: str, where: Where) -> list[tuple[GeoPoint, Where]]:
    """Parse ``lat lon`` lines, each point with the place it came from."""
    out = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        here = where.at_line(lineno)
        parts = [p for p in re.split(r"[,\s]+", line) if p]
        if len(parts) != 2:
            raise FieldError(here, f"expected 'lat lon', found {len(parts)} values in {line!r}")
        lat = _parse_number(parts[0], "latitude", here)
        lon = _parse_number(parts[1], "longitude", here)
        check_lat_lon(lat, lon, here)
        out.append((GeoPoint(lat, lon), here))
    return out


def _read(path: Path, display: str) -> str:
    if not path.is_file():
        raise FieldError(Where(display), "file is missing")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FieldError(Where(display), f"not UTF-8 text ({exc.reason})") from None


def parse_ring(text: str, display: str) -> Ring:
    """Parse one ring file's text."""
    where = Where(display)
    pts = parse_vertices(text, where)
    return Ring(tuple(p for p, _ in pts), where, tuple(w for _, w in pts))


def parse_rows(text: str, display: str) -> tuple[Row, ...]:
    """Parse path.txt: pairs of begin and end positions, A B, C D, ..."""
    where = Where(display)
    pts = parse_vertices(text, where)
    if len(pts) < 2:
        raise FieldError(where, f"needs at least 2 positions (A, B), found {len(pts)}")
    if len(pts) % 2:
        raise FieldError(pts[-1][1], f"has {len(pts)} positions: rows need a begin and an end each")
    rows = []
    for k in range(0, len(pts), 2):
        label = ROW_LABELS[k % 26] + "→" + ROW_LABELS[(k + 1) % 26]
        rows.append(Row(pts[k][0], pts[k + 1][0], Where(display, pts[k][1].line, f"row {label}")))
    return tuple(rows)


def _line_of_key(text: str, key: str) -> int | None:
    for lineno, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"\s*{re.escape(key)}\s*=", line):
            return lineno
    return None


def parse_settings(text: str, display: str) -> tuple[str | None, FieldSettings]:
    """Parse field.toml; absent keys take the paper's defaults."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        line = int(m.group(1)) if m else None
        raise FieldError(Where(display, line), f"invalid TOML: {exc}") from None
    values: dict[str, object] = {}
    for key, value in data.items():
        here = Where(display, _line_of_key(text, key))
        if key not in _SETTING_TYPES:
            known = ", ".join(_SETTING_TYPES)
            raise FieldError(here, f"unknown setting {key!r} (known: {known})")
        want = _SETTING_TYPES[key]
        if want is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise FieldError(here, f"{key} must be a number, not {value!r}")
            value = float(value)
        elif not isinstance(value, str):
            raise FieldError(here, f"{key} must be a string, not {value!r}")
        values[key] = value
    name = values.pop("name", None)
    settings = FieldSettings(**values)  # type: ignore[arg-type]
    for key in SETTING_KEYS:
        if key in values:
            check_settings(
                FieldSettings(**{key: values[key]}),  # type: ignore[arg-type]
                Where(display, _line_of_key(text, key)),
            )
    assert name is None or isinstance(name, str)
    return name, settings


def definition_from_texts(
    texts: Mapping[str, str], name: str, display: Callable[[str], str] = str
) -> FieldDefinition:
    """A field definition from the folder's files as texts (file name → text).

    Args:
        texts: the files present; field.toml is optional, the others are required.
        name: the field's name unless field.toml gives one.
        display: how to name a file in errors (a path, or the name an upload gave it).
    """
    for fname in (FIELD_FILE, *HEADLAND_FILES, PATH_FILE):
        if fname not in texts:
            raise FieldError(Where(display(fname)), "file is missing")
    boundary = parse_ring(texts[FIELD_FILE], display(FIELD_FILE))
    headlands = tuple(parse_ring(texts[f], display(f)) for f in HEADLAND_FILES)
    rows = parse_rows(texts[PATH_FILE], display(PATH_FILE))
    toml_name: str | None = None
    settings = FieldSettings()
    if SETTINGS_FILE in texts:
        toml_name, settings = parse_settings(texts[SETTINGS_FILE], display(SETTINGS_FILE))
    return FieldDefinition(toml_name or name, boundary, headlands, rows, settings)


def read_folder(folder: Path) -> FieldDefinition:
    """Read a plain-text field folder (syntax checked; geometry is checked by build_field)."""
    if not folder.is_dir():
        raise FieldError(Where(str(folder)), "is not a field folder")
    texts = {
        fname: _read(folder / fname, str(folder / fname))
        for fname in (FIELD_FILE, *HEADLAND_FILES, PATH_FILE, SETTINGS_FILE)
        if (folder / fname).exists() or fname != SETTINGS_FILE
    }
    return definition_from_texts(texts, folder.resolve().name, lambda f: str(folder / f))


def _vertex_lines(points: tuple[GeoPoint, ...]) -> str:
    return "".join(f"{p.lat:.10f} {p.lon:.10f}\n" for p in points)


def folder_files(defn: FieldDefinition) -> dict[str, str]:
    """The folder's files as name → text, ready to be written."""
    files = {
        FIELD_FILE: f"# {defn.name}: main field area (lat lon, WGS84)\n"
        + _vertex_lines(defn.boundary.points),
    }
    for k, (fname, ring) in enumerate(zip(HEADLAND_FILES, defn.headlands, strict=True), 1):
        files[fname] = f"# {defn.name}: headland {k} (lat lon, WGS84)\n" + _vertex_lines(
            ring.points
        )
    path_lines = [f"# {defn.name}: surveyed rows, begin and end of each (lat lon, WGS84)\n"]
    for k, row in enumerate(defn.rows):
        a, b = ROW_LABELS[(2 * k) % 26], ROW_LABELS[(2 * k + 1) % 26]
        path_lines.append(f"{row.start.lat:.10f} {row.start.lon:.10f}  # {a}\n")
        path_lines.append(f"{row.end.lat:.10f} {row.end.lon:.10f}  # {b}\n")
    files[PATH_FILE] = "".join(path_lines)
    s = defn.settings
    toml = [f"name = {json.dumps(defn.name, ensure_ascii=False)}\n"]
    toml.append(f"row_spacing_m = {s.row_spacing_m!r}\n")
    if s.working_width_m is not None:
        toml.append(f"working_width_m = {s.working_width_m!r}\n")
    toml.append(f"speed_mps = {s.speed_mps!r}\n")
    if s.first_turn is not None:
        toml.append(f'first_turn = "{s.first_turn}"\n')
    if s.boundary_margin_m is not None:
        toml.append(f"boundary_margin_m = {s.boundary_margin_m!r}\n")
    if s.gnss_degraded is not None:
        toml.append(f'gnss_degraded = "{s.gnss_degraded}"\n')
    for key in ("gnss_slow_mps", "gnss_fixed_s"):
        if getattr(s, key) is not None:
            toml.append(f"{key} = {getattr(s, key)!r}\n")
    files[SETTINGS_FILE] = "".join(toml)
    return files
