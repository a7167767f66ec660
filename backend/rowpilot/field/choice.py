"""One field out of a file that may hold several: what a GeoJSON or KML file holds before a
field is picked from it (every boundary candidate, the headlands and rows it carries), the
choices as a farm register lists them, and the error that asks for a pick.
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
        inner_rings: how many inner rings (no-go zones) it has; refused when it is picked.
    """

    name: str
    ring: Ring
    settings: FieldSettings = field(default_factory=FieldSettings)
    inner_rings: int = 0


@dataclass(frozen=True, slots=True)
class FieldChoice:
    """One field of several in a file: its number (from 1), name and area."""

    index: int
    name: str
    area_ha: float
    inner_rings: int = 0
    #: The boundary's vertices as (longitude, latitude), for a map to pick it on.
    outline: tuple[tuple[float, float], ...] = ()

    def __str__(self) -> str:
        note = (
            f"  ({self.inner_rings} inner ring(s): not supported yet)" if self.inner_rings else ""
        )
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


def inner_rings_refused(count: int) -> str:
    """The message refusing a Polygon with inner rings (until no-go zones are supported)."""
    return f"inner rings (no-go zones) are not supported yet: this Polygon has {count}"


def _area_ha(ring: Ring) -> float:
    if len(ring.points) < 3:
        return 0.0
    frame = FieldFrame.around(ring.points)
    xs, ys = frame.to_local([p.lat for p in ring.points], [p.lon for p in ring.points])
    return float(Polygon(list(zip(xs.tolist(), ys.tolist(), strict=True))).area) / 10_000.0


@dataclass(frozen=True)
class FieldFile:
    """What a GeoJSON or KML file holds before one field is picked from it: every boundary
    candidate (a farm register holds hundreds), and the headlands and rows it carries.
    """

    display: str
    name: str
    boundaries: tuple[Boundary, ...]
    headlands: tuple[Ring, ...]
    rows: tuple[Row, ...]
    supplies: Supplies
    #: The record of a derivation, in a field rowpilot derived and wrote.
    derived: Derivation | None = None

    def choices(self) -> tuple[FieldChoice, ...]:
        """Every boundary candidate, numbered from 1, with its area (computed in its own
        field frame)."""
        return tuple(
            FieldChoice(
                k,
                b.name,
                _area_ha(b.ring),
                b.inner_rings,
                tuple((p.lon, p.lat) for p in b.ring.points),
            )
            for k, b in enumerate(self.boundaries, start=1)
        )

    def pick(self, feature: int | str | None = None) -> tuple[int, Boundary]:
        """The boundary ``feature`` names: its number (from 1, also as digits) or its name;
        ``None`` for the only one.

        Raises:
            FieldError: no boundary in the file, or one with inner rings picked.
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
        boundary = self.boundaries[k - 1]
        if boundary.inner_rings:
            raise FieldError(boundary.ring.where, inner_rings_refused(boundary.inner_rings))
        return k, boundary

    def definition(
        self,
        feature: int | str | None = None,
        derive: DeriveOptions | None = None,
        names: OptionNames = CLI_OPTIONS,
    ) -> FieldDefinition:
        """The field ``feature`` picks (see ``pick``), with the file's headlands and rows, or
        with headlands derived from its boundary (``derive``).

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
            derived=self.derived,
        )
        n = len(self.boundaries)
        picked = (
            "1 polygon"
            if n == 1
            else f"field {k} of {n}" + (f" ({boundary.name})" if boundary.name else "")
        )
        found = ", ".join(
            (picked, _count(len(self.headlands), "headland"), _count(len(self.rows), "row"))
        )
        return complete(defn, derive, names, found, self.supplies)
