"""Surveys (paper §3.1, Fig. 2): the robot is driven to each defining position and its GNSS
position captured, averaged over a number of samples.

Corner convention: P1, P2 are the outer corners of headland 1 and P3, P4 its inner corners
(shared with the main field); P5, P6 are the inner corners of headland 2 and P7, P8 its outer
corners; P1, P3, P5, P7 lie along one long side. A, B are the begin and end of a first row and
C, D of a second row one working width away.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import FieldDefinition, FieldSettings, Ring, Row
from rowpilot.field.validate import check_lat_lon, check_settings
from rowpilot.geometry import GeoPoint
from rowpilot.sensors.fix import FixQuality

CORNER_LABELS = ("P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8")
ROW_LABELS = ("A", "B", "C", "D")
LABELS = CORNER_LABELS + ROW_LABELS
#: What each point is, for a wizard that tells the operator where to drive next.
LABEL_MEANING = {
    "P1": "headland 1, outer corner on the first long side",
    "P2": "headland 1, outer corner on the second long side",
    "P3": "headland 1 / main field corner on the first long side",
    "P4": "headland 1 / main field corner on the second long side",
    "P5": "main field / headland 2 corner on the first long side",
    "P6": "main field / headland 2 corner on the second long side",
    "P7": "headland 2, outer corner on the first long side",
    "P8": "headland 2, outer corner on the second long side",
    "A": "begin of the first row (the first pass starts here)",
    "B": "end of the first row",
    "C": "begin of a second row, one working width from the first",
    "D": "end of the second row",
}
#: The longest survey name (a survey's name becomes its file's and its field's name).
MAX_NAME_LENGTH = 100
# \Z, not $: "$" also matches before a trailing newline.
_NAME = re.compile(rf"\A[A-Za-z0-9][A-Za-z0-9_.-]{{0,{MAX_NAME_LENGTH - 1}}}\Z")


class SurveyError(ValueError):
    """A survey operation that cannot be done, with the reason in one line."""


class SurveyNotFound(SurveyError):
    """No stored survey has the name."""


class SurveyBroken(SurveyError):
    """A stored survey's file cannot be read (it can still be deleted)."""


@dataclass(frozen=True, slots=True)
class SurveyPoint:
    """One captured position.

    Attributes:
        lat, lon: WGS84 degrees (the average of the samples).
        fix: the worst fix quality among the samples.
        samples: how many GNSS samples were averaged.
        time: capture time, ISO 8601 UTC.
        std_m: horizontal standard deviation of the samples (0 for one sample).
    """

    lat: float
    lon: float
    fix: FixQuality
    samples: int
    time: str
    std_m: float = 0.0


def average_samples(
    samples: Sequence[tuple[float, float, FixQuality]], time: datetime
) -> SurveyPoint:
    """Average GNSS samples (lat, lon, fix) into one survey point; the fix is the worst one."""
    if not samples:
        raise SurveyError("no GNSS samples to average")
    lat0 = sum(s[0] for s in samples) / len(samples)
    # Average longitude offsets around the first sample so the antimeridian does no harm.
    ref = samples[0][1]
    dlon = [((s[1] - ref + 180.0) % 360.0) - 180.0 for s in samples]
    mean_dlon = sum(dlon) / len(dlon)
    lon0 = ((ref + mean_dlon + 180.0) % 360.0) - 180.0
    m_per_deg_lat = 111_320.0
    m_per_deg_lon = m_per_deg_lat * math.cos(math.radians(lat0))
    var = sum(
        ((s[0] - lat0) * m_per_deg_lat) ** 2 + ((d - mean_dlon) * m_per_deg_lon) ** 2
        for s, d in zip(samples, dlon, strict=True)
    ) / len(samples)
    worst = max((FixQuality(s[2]) for s in samples), key=lambda f: f.rank)
    return SurveyPoint(
        lat0, lon0, worst, len(samples), time.astimezone(UTC).isoformat(), math.sqrt(var)
    )


@dataclass(frozen=True)
class Survey:
    """A named set of captured points, P1..P8 and A..D."""

    name: str
    points: dict[str, SurveyPoint] = field(default_factory=dict)
    settings: FieldSettings = field(default_factory=FieldSettings)
    created: str = ""

    def missing(self) -> list[str]:
        """Labels not yet captured, in survey order."""
        return [label for label in LABELS if label not in self.points]

    def next_label(self) -> str | None:
        """The next point to capture, or ``None`` when complete."""
        missing = self.missing()
        return missing[0] if missing else None

    def capture(self, label: str, point: SurveyPoint, *, force: bool = False) -> Survey:
        """A copy with ``label`` captured (or re-captured, to fix a wrong point).

        Raises:
            SurveyError: for an unknown label, a bad position, or a fix worse than RTK fixed
                unless ``force``.
        """
        if label not in LABELS:
            raise SurveyError(f"unknown survey point {label!r} (use {', '.join(LABELS)})")
        try:
            check_lat_lon(point.lat, point.lon, Where(self.name, feature=label))
        except ValueError as exc:
            raise SurveyError(str(exc)) from None
        if point.samples < 1:
            raise SurveyError(f"{label}: a capture needs at least one sample")
        if point.fix != FixQuality.RTK_FIXED and not force:
            raise SurveyError(
                f"{label}: GNSS fix is {point.fix.value}, not rtk_fixed; capture refused "
                "(force it to accept a lesser fix)"
            )
        return replace(self, points={**self.points, label: point})

    def remove(self, label: str) -> Survey:
        """A copy without ``label``."""
        if label not in self.points:
            raise SurveyError(f"survey {self.name!r} has no point {label!r}")
        return replace(self, points={k: v for k, v in self.points.items() if k != label})

    def to_definition(self, name: str | None = None) -> FieldDefinition:
        """The field this survey defines (not yet checked: use ``build_field``).

        Raises:
            SurveyError: naming the points still missing.
        """
        missing = self.missing()
        if missing:
            raise SurveyError(f"survey {self.name!r} is incomplete: missing {', '.join(missing)}")
        g = {k: GeoPoint(p.lat, p.lon) for k, p in self.points.items()}
        src = f"survey {self.name}"
        return FieldDefinition(
            name=name or self.name,
            boundary=Ring(
                (g["P3"], g["P4"], g["P6"], g["P5"]), Where(src, feature="main field P3-P4-P6-P5")
            ),
            headlands=(
                Ring(
                    (g["P1"], g["P2"], g["P4"], g["P3"]),
                    Where(src, feature="headland 1 P1-P2-P4-P3"),
                ),
                Ring(
                    (g["P5"], g["P6"], g["P8"], g["P7"]),
                    Where(src, feature="headland 2 P5-P6-P8-P7"),
                ),
            ),
            rows=(
                Row(g["A"], g["B"], Where(src, feature="row A→B")),
                Row(g["C"], g["D"], Where(src, feature="row C→D")),
            ),
            settings=self.settings,
        )

    def to_json(self) -> str:
        """The survey file's text."""
        doc = {
            "name": self.name,
            "created": self.created,
            "settings": {k: v for k, v in asdict(self.settings).items() if v is not None},
            "points": {
                label: {**asdict(p), "fix": p.fix.value}
                for label, p in sorted(self.points.items(), key=lambda kv: LABELS.index(kv[0]))
            },
        }
        return json.dumps(doc, indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, text: str, display: str) -> Survey:
        """Parse a survey file.

        Raises:
            SurveyError: naming the file and the point at fault.
        """
        try:
            doc = json.loads(text, parse_constant=_not_json)
            name = doc["name"]
            settings = FieldSettings(**doc.get("settings", {}))
            check_settings(settings, Where(display, feature="settings"))
            points = {}
            for label, p in doc.get("points", {}).items():
                if label not in LABELS:
                    raise SurveyError(f"{display}: unknown survey point {label!r}")
                pt = SurveyPoint(
                    float(p["lat"]),
                    float(p["lon"]),
                    FixQuality(p["fix"]),
                    int(p["samples"]),
                    str(p["time"]),
                    float(p.get("std_m", 0.0)),
                )
                check_lat_lon(pt.lat, pt.lon, Where(display, feature=label))
                if pt.samples < 1 or not (math.isfinite(pt.std_m) and pt.std_m >= 0.0):
                    raise SurveyError(f"{display}: {label}: invalid samples or std_m")
                points[label] = pt
        except SurveyError:
            raise
        except FieldError as exc:  # it names the file and the point already
            raise SurveyError(str(exc)) from None
        except json.JSONDecodeError as exc:
            raise SurveyError(f"{display}:{exc.lineno}: invalid JSON: {exc.msg}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise SurveyError(f"{display}: invalid survey file: {exc}") from None
        return cls(str(name), points, settings, str(doc.get("created", "")))


def _not_json(constant: str) -> float:
    raise ValueError(f"{constant} is not JSON (JSON has no infinities or NaN)")


def check_name(name: str) -> str:
    """The name without surrounding spaces, if it is a safe file name (no control character,
    a trailing newline included).

    Raises:
        SurveyError: naming the rule broken.
    """
    trimmed = name.strip(" ")
    if not _NAME.match(trimmed):
        shown = repr(trimmed if len(trimmed) <= 40 else trimmed[:40] + "…")
        raise SurveyError(
            f"invalid survey name {shown}: use letters, digits, '-', '_' or '.', starting with "
            f"a letter or digit, 1 to {MAX_NAME_LENGTH} characters"
        )
    return trimmed


class SurveyStore:
    """Survey files ``<root>/<name>.json``, each written atomically."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def path(self, name: str) -> Path:
        """The file of a survey."""
        return self.root / f"{check_name(name)}.json"

    def _files(self) -> dict[str, Path]:
        """The stored survey files by name, valid names or not."""
        if not self.root.is_dir():
            return {}
        return {p.stem: p for p in self.root.glob("*.json") if p.is_file()}

    def names(self) -> list[str]:
        """Stored survey names."""
        return sorted(self._files())

    def listing(self) -> list[tuple[str, str | None]]:
        """Every stored survey's name and why its file cannot be read (None: it can)."""
        out: list[tuple[str, str | None]] = []
        for name in self.names():
            try:
                self.load(name)
            except SurveyError as exc:
                out.append((name, str(exc)))
            else:
                out.append((name, None))
        return out

    def create(
        self, name: str, settings: FieldSettings | None = None, now: datetime | None = None
    ) -> Survey:
        """Start a new, empty survey (the name trimmed).

        Raises:
            SurveyError: the name is invalid or taken, or a setting is invalid.
        """
        name = check_name(name)
        settings = settings or FieldSettings()
        try:
            check_settings(settings, Where(f"survey {name}", feature="settings"))
        except FieldError as exc:
            raise SurveyError(str(exc)) from None
        if self.path(name).exists():
            raise SurveyError(f"survey {name!r} already exists")
        survey = Survey(name, {}, settings, (now or datetime.now(UTC)).isoformat())
        self.save(survey)
        return survey

    def load(self, name: str) -> Survey:
        """Read a stored survey.

        Raises:
            SurveyNotFound: there is none of that name.
            SurveyBroken: its file cannot be read; the message names the file relative to
                the surveys folder (answers carry no server paths).
        """
        path = self.path(name)
        if not path.is_file():
            raise SurveyNotFound(f"no survey {name!r}")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise SurveyBroken(f"{path.name}: not UTF-8 text ({exc.reason})") from None
        except OSError as exc:
            raise SurveyBroken(f"{path.name}: cannot be read ({exc.strerror})") from None
        try:
            return Survey.from_json(text, path.name)
        except SurveyError as exc:
            raise SurveyBroken(str(exc)) from None

    def save(self, survey: Survey) -> None:
        """Write a survey atomically."""
        path = self.path(survey.name)
        self.root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=self.root)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(survey.to_json())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def delete(self, name: str) -> None:
        """Remove a stored survey, readable or broken (even one stored under a name that is no
        longer valid).

        Raises:
            SurveyNotFound: there is none of that name.
        """
        # Only a file found in the folder is removed: no name can reach outside it.
        files = self._files()
        path = files.get(name) or files.get(name.strip())
        if path is None:
            raise SurveyNotFound(f"no survey {name!r}")
        path.unlink()
