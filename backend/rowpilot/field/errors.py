"""Field-file errors that name the file and the line or feature at fault."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Where:
    """A place in an input: a file, and a line or a feature in it."""

    file: str
    line: int | None = None
    feature: str | None = None

    def __str__(self) -> str:
        text = f"{self.file}:{self.line}" if self.line is not None else self.file
        if self.feature is not None:
            text += f": {self.feature}"
        return text

    def at_line(self, line: int) -> Where:
        """The same place, narrowed to one line."""
        return Where(self.file, line, self.feature)


class FieldError(ValueError):
    """An invalid or unreadable field definition.

    ``str(error)`` is one line: ``<file>[:<line>][: <feature>]: <what is wrong>``.
    """

    def __init__(self, where: Where, message: str) -> None:
        self.where = where
        self.message = message
        super().__init__(f"{where}: {message}")

    def __reduce__(self) -> tuple[type[FieldError], tuple[Where, str]]:
        # Picklable with its two arguments: it crosses from the server's worker processes.
        return (type(self), (self.where, self.message))


@dataclass(frozen=True, slots=True)
class Supplies:
    """What supplies each piece of a field in one format, for errors that say what to add."""

    boundary: str
    headland: str
    row: str
