"""Shared inputs of the vision tests: the example field, its simulated crop, the paper's camera
and a renderer, built once."""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import pytest

from rowpilot.field.io import load_field
from rowpilot.field.model import Field
from rowpilot.sensors.camera import CameraParams
from rowpilot.vision.crop import CropField
from rowpilot.vision.detect import RowDetector
from rowpilot.vision.render import CameraRenderer

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "fields" / "wageningen-2008"
CAMERA = CameraParams()

# one core, as the acceptance figure asks; also keeps timings steady beside other tests
cv2.setNumThreads(1)


@functools.cache
def example_field() -> Field:
    return load_field(EXAMPLE)


@functools.cache
def example_crop(seed: int = 0) -> CropField:
    return CropField.for_field(example_field(), seed=seed)


@functools.cache
def example_renderer(seed: int = 0) -> CameraRenderer:
    return CameraRenderer(CAMERA, example_crop(seed), seed=seed)


@functools.cache
def detector() -> RowDetector:
    return RowDetector(CAMERA)


@pytest.fixture
def crop() -> CropField:
    return example_crop()


@pytest.fixture
def renderer() -> CameraRenderer:
    return example_renderer()
