"""GNSS fix quality, shared by surveys, navigation and the receivers."""

from __future__ import annotations

from enum import StrEnum


class FixQuality(StrEnum):
    """GNSS fix quality, best first."""

    RTK_FIXED = "rtk_fixed"
    RTK_FLOAT = "rtk_float"
    DGPS = "dgps"
    GPS = "gps"
    NONE = "none"

    @property
    def rank(self) -> int:
        """0 for the best fix, larger for worse."""
        return _RANK[self]


_RANK = {q: i for i, q in enumerate(FixQuality)}
