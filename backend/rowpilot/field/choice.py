"""One field out of a file that may hold several: what a GeoJSON, KML or shapefile holds before
a field is picked from it (every boundary candidate with its holes, the headlands, rows and
obstacles it carries), the choices as a farm register lists them, and the error that asks for
a pick.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from shapely.geometry import Polygon

from rowpilot.field.derive import CLI_OPTIONS, DeriveOptions, OptionNames, complete
from rowpilot.field.derive import count_of as _count
from rowpilot.field.errors import FieldError, Supplies, Where
from rowpilot.field.model import Derivation, FieldDefinition, FieldSettings, Ring, Row
from rowpilot.geometry import FieldFrame


@dataclass(frozen=True, slots=True)
class Boundary:
    """A polygon that may be the main field: one with role field, or one without a role.

    Attributes:
        name: the feature's own name, ``""`` when it has none.
        ring: the outer ring.
        settings: the settings the feature carries.
        holes: its inner rings, no-go zones of the field when it is picked (a pond, a mast).
    """

    name: str
    ring: Ring
    settings: FieldSettings = field(default_factory=FieldSettings)
    holes: tuple[Ring, ...] = ()


@dataclass(frozen=True, slots=True)
class FieldChoice:
    """One field of several in a file: its number (from 1), name, area and how many inner
    rings (no-go zones) its boundary has."""

    index: int
    name: str
    area_ha: float
    inner_rings: int = 0
    #: The boundary's vertices as (longitude, latitude), for a map to pick it on.
    outline: tuple[tuple[float, float], ...] = ()

    def __str__(self) -> str:
        n = self.inner_rings
        note = f"  ({n} no-go zone{'' if n == 1 else 's'})" if n else ""
        name = " ".join(self.name.split()) or "(no name)"  # one line, whatever the file holds
        return f"{self.index:>4}  {self.area_ha:10.2f} ha  {name}{note}"


class FieldChoiceError(FieldError):
    """A file with several fields and none (or an unknown one) picked.

    ``problem`` says which ("3 fields in the file"); ``choices`` lists them, so that a caller
    can show them and say in its own words how to pick one.
    """

    def __init__(self, where: Where, problem: str, choices: tuple[FieldChoice, ...]) -> None:
        self.problem = problem
        self.choices = choices
        super().__init__(where, f"{problem}: pick one by its number or name")

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # Picklable with its three arguments, as FieldError is with its two.
        return (type(self), (self.where, self.problem, self.choices))


def zone_with_holes_refused(count: int) -> str:
    """The message refusing an obstacle polygon with inner rings: a no-go zone is all of it."""
    return (
        f"a no-go zone is one outer ring, this one has {count} inner "
        f"ring{'' if count == 1 else 's'} (the robot keeps out of all of it)"
    )


def _area_ha(ring: Ring) -> float:
    if len(ring.points) < 3:
        return 0.0
    frame = FieldFrame.around(ring.points)
    xs, ys = frame.to_local([p.lat for p in ring.points], [p.lon for p in ring.points])
    return float(Polygon(list(zip(xs.tolist(), ys.tolist(), strict=True))).area) / 10_000.0


@dataclass(frozen=True)
class FieldFile:
    """What a GeoJSON, KML or shapefile holds before one field is picked from it: every
    boundary candidate (a farm register holds hundreds), and the headlands, rows and obstacles
    it carries.
    """

    display: str
    name: str
    boundaries: tuple[Boundary, ...]
    headlands: tuple[Ring, ...]
    rows: tuple[Row, ...]
    supplies: Supplies
    #: The record of a derivation, in a field rowpilot derived and wrote.
    derived: Derivation | None = None
    #: No-go zones the file gives apart from a boundary's holes (role obstacle): the picked
    #: field's, whichever is picked.
    obstacles: tuple[Ring, ...] = ()

    def choices(self) -> tuple[FieldChoice, ...]:
        """Every boundary candidate, numbered from 1, with its area (computed in its own
        field frame)."""
        return tuple(
            FieldChoice(
                k,
                b.name,
                _area_ha(b.ring),
                len(b.holes),
                tuple((p.lon, p.lat) for p in b.ring.points),
            )
            for k, b in enumerate(self.boundaries, start=1)
        )

    def pick(self, feature: int | str | None = None) -> tuple[int, Boundary]:
        """The boundary ``feature`` names: its number (from 1, also as digits) or its name;
        ``None`` for the only one.

        Raises:
            FieldError: no boundary in the file.
            FieldChoiceError: several and none picked, or an unknown one.
        """
        where = Where(self.display)
        n = len(self.boundaries)
        if n == 0:
            raise FieldError(where, f"no field boundary in the file ({self.supplies.boundary})")
        if feature is None:
            if n > 1:
                raise FieldChoiceError(where, f"{n} fields in the file", self.choices())
            k = 1
        elif isinstance(feature, int) or feature.strip().isdigit():
            k = int(feature)
            if not 1 <= k <= n:
                raise FieldChoiceError(
                    where, f"no field {k} in the file (they are numbered 1 to {n})", self.choices()
                )
        else:
            wanted = " ".join(feature.split()).casefold()
            found = [
                i
                for i, b in enumerate(self.boundaries, 1)
                if " ".join(b.name.split()).casefold() == wanted
            ]
            if not found:
                raise FieldChoiceError(
                    where, f"no field named {feature!r} in the file", self.choices()
                )
            if len(found) > 1:
                raise FieldChoiceError(
                    where,
                    f"{len(found)} fields are named {feature!r} "
                    f"(numbers {', '.join(map(str, found))})",
                    self.choices(),
                )
            k = found[0]
        return k, self.boundaries[k - 1]

    def definition(
        self,
        feature: int | str | None = None,
        derive: DeriveOptions | None = None,
        names: OptionNames = CLI_OPTIONS,
    ) -> FieldDefinition:
        """The field ``feature`` picks (see ``pick``), with the file's headlands and rows, or
        with headlands derived from its boundary (``derive``); its no-go zones are its
        boundary's holes, then the file's obstacles.

        Raises:
            FieldError: as ``pick``, or when headlands or rows are missing: one message naming
                everything missing and the option (``names``) or piece that supplies it.
        """
        k, boundary = self.pick(feature)
        defn = FieldDefinition(
            boundary.name or self.name,
            boundary.ring,
            self.headlands,
            self.rows,
            boundary.settings,
            no_go=(*boundary.holes, *self.obstacles),
            derived=self.derived,
        )
        n = len(self.boundaries)
        picked = (
            "1 polygon"
            if n == 1
            else f"field {k} of {n}" + (f" ({boundary.name})" if boundary.name else "")
        )
        zones = len(defn.no_go)
        if zones:
            picked += f" ({_count(zones, 'no-go zone')})"
        found = ", ".join(
            (picked, _count(len(self.headlands), "headland"), _count(len(self.rows), "row"))
        )
        return complete(defn, derive, names, found, self.supplies)
