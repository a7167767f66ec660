"""Shared fixtures: example and synthetic fields written the way users write them."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from rowpilot.field import textdir
from rowpilot.field.model import FieldDefinition
from rowpilot.geometry import FieldFrame, GeoPoint

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "fields" / "wageningen-2008"


def write_folder(defn: FieldDefinition, folder: Path) -> Path:
    """Write a definition as a plain-text field folder, without any validation."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in textdir.folder_files(defn).items():
        (folder / name).write_text(text, encoding="utf-8")
    return folder


def shifted(p: GeoPoint, dx_m: float, dy_m: float) -> GeoPoint:
    """A point moved by metres east and north."""
    frame = FieldFrame(p.lat, p.lon)
    return frame.point_to_wgs84(dx_m, dy_m)


def move_ring(defn: FieldDefinition, which: str, dx_m: float, dy_m: float) -> FieldDefinition:
    """Move the main field ('boundary') or a headland ('headland1', 'headland2') by metres."""
    if which == "boundary":
        ring = defn.boundary
        return replace(
            defn, boundary=replace(ring, points=tuple(shifted(p, dx_m, dy_m) for p in ring.points))
        )
    k = int(which[-1]) - 1
    hs = list(defn.headlands)
    hs[k] = replace(hs[k], points=tuple(shifted(p, dx_m, dy_m) for p in hs[k].points))
    return replace(defn, headlands=tuple(hs))


@pytest.fixture
def example_copy(tmp_path: Path) -> Path:
    """A writable copy of the example field folder."""
    dst = tmp_path / "wageningen-2008"
    shutil.copytree(EXAMPLE, dst)
    return dst
