"""What the simulated scene is made of, for the renderer (``vision/render.py``): a periodic
soil texture, the cloud-shadow pattern, sensor noise frames and each plant's leaf layout, all
deterministic from the seed (the tiles cached, read only).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from rowpilot.vision.crop import CROP, CropField

#: Leaf slots per plant in the leaf layout.
_LEAVES = 8


def _periodic_noise(rng: np.random.Generator, n: int, scale_px: float) -> np.ndarray:
    """Periodic (n × n) Gaussian-filtered noise of unit standard deviation."""
    white = rng.standard_normal((n, n))
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    filt = np.exp(-2.0 * (math.pi * scale_px) ** 2 * (fx**2 + fy**2))
    out = np.fft.irfft2(np.fft.rfft2(white) * filt, s=(n, n))
    return out / max(float(out.std()), 1e-12)


#: The soil's mean colour (BGR): a brown clay loam.
SOIL_BGR = (68.0, 92.0, 122.0)


@functools.lru_cache(maxsize=4)
def soil_tile(
    seed: int, res_m: float, base_bgr: tuple[float, float, float] = SOIL_BGR
) -> tuple[np.ndarray, int]:
    """A periodic soil texture (BGR, period n px at ``res_m``, mean colour ``base_bgr``) stored
    2n × 2n (read only)."""
    rng = np.random.default_rng([seed, 0x5011])
    n = 1024
    moisture = _periodic_noise(rng, n, 0.25 / res_m)
    clods = _periodic_noise(rng, n, 0.02 / res_m)
    grain = _periodic_noise(rng, n, 0.004 / res_m)
    light = 1.0 + 0.12 * moisture + 0.10 * clods + 0.07 * grain
    # clod tops catch the light, hollows between them are dark
    light += 0.08 * np.clip(clods - 1.2, 0.0, None) - 0.10 * np.clip(-clods - 1.3, 0.0, None)
    base = np.array(base_bgr)
    tint = 0.04 * moisture[..., None] * np.array([1.0, 0.0, -1.0])
    img = base[None, None, :] * (light[..., None] + tint)
    # a few pale stones
    stones = rng.uniform(0.0, 1.0, (n, n)) < 0.0015
    img[stones] = np.array([150.0, 158.0, 165.0]) * rng.uniform(0.8, 1.1, (int(stones.sum()), 1))
    tile = np.clip(img, 0, 255).astype(np.uint8)
    tile = cv2.GaussianBlur(tile, (3, 3), 0.6)
    return np.tile(tile, (2, 2, 1)), n


@functools.lru_cache(maxsize=4)
def cloud_tile(seed: int) -> np.ndarray:
    """Periodic values in [0, 1] on 0.5 m cells (64 m period): ground under a cloud's shadow
    where the value is below the cloud cover (read only)."""
    noise = _periodic_noise(np.random.default_rng([seed, 0xC10D]), 128, 6.0)
    # ranks, so that the share below c is c
    ranks = np.argsort(np.argsort(noise.ravel())).reshape(noise.shape)
    return ranks / float(noise.size)


@functools.lru_cache(maxsize=4)
def noise_bank(
    seed: int, shape: tuple[int, int], sigma: float, count: int = 6
) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Sensor noise frames as (positive part, negative part) uint8, for saturating adds (read
    only)."""
    rng = np.random.default_rng([seed, 0x7015E])
    out = []
    for _ in range(count):
        z = rng.normal(0.0, sigma, (*shape, 3))
        out.append((np.clip(z, 0, 255).astype(np.uint8), np.clip(-z, 0, 255).astype(np.uint8)))
    return tuple(out)


@dataclass(frozen=True, slots=True)
class LeafLayouts:
    """Per plant, ``_LEAVES`` leaf ellipses relative to its centre and size (radius units)."""

    angle: np.ndarray  # (N, L) direction of the leaf from the centre, added to the orientation
    dist: np.ndarray  # centre distance
    length: np.ndarray  # full length (0: no leaf)
    width: np.ndarray  # full width
    color: np.ndarray  # (N, L, 3) BGR


def leaf_layouts(rng: np.random.Generator, crop: CropField) -> LeafLayouts:
    """Sugar beet at four true leaves (cotyledons, two opposite pairs of true leaves) and two
    kinds of weed (grass blades; small round leaves)."""
    n = len(crop.plants)
    shape = (n, _LEAVES)
    angle = np.zeros(shape)
    dist = np.zeros(shape)
    length = np.zeros(shape)
    width = np.zeros(shape)
    color = np.zeros((*shape, 3))
    crop_mask = crop.plants.kind == CROP
    jit = rng.normal(0.0, 0.15, shape)
    # sugar beet: cotyledons (slots 0–1), first pair (2–3), second pair (4–5)
    base_ang = np.array([math.pi / 4, 5 * math.pi / 4, 0.0, math.pi, math.pi / 2, 3 * math.pi / 2])
    ln = np.array([0.55, 0.55, 1.0, 1.0, 0.78, 0.78])
    wd = np.array([0.2, 0.2, 0.6, 0.6, 0.5, 0.5])
    leaf_bgr = np.array(
        [[40, 150, 115], [40, 150, 115], [42, 128, 62], [42, 128, 62], [52, 152, 84], [52, 152, 84]]
    )
    shade = rng.uniform(0.8, 1.12, (n, 1, 1))
    m = crop_mask
    angle[m, :6] = base_ang + jit[m, :6]
    length[m, :6] = ln * rng.uniform(0.85, 1.15, (int(m.sum()), 6))
    width[m, :6] = wd
    dist[m, :6] = 0.5 * length[m, :6] + 0.08
    color[m, :6] = leaf_bgr * shade[m]
    # weeds: half grass (3–5 thin blades), half broadleaf (4–8 small round leaves)
    weeds = np.flatnonzero(~crop_mask)
    grass = rng.uniform(0.0, 1.0, weeds.size) < 0.5
    for i, is_grass in zip(weeds, grass, strict=True):
        if is_grass:
            k = int(rng.integers(3, 6))
            angle[i, :k] = rng.uniform(0.0, 2.0 * math.pi, k)
            length[i, :k] = rng.uniform(1.0, 1.8, k)
            width[i, :k] = 0.14
            dist[i, :k] = 0.5 * length[i, :k]
            color[i, :k] = np.array([60, 160, 120]) * rng.uniform(0.8, 1.1)
        else:
            k = int(rng.integers(4, 9))
            angle[i, :k] = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False)
            length[i, :k] = rng.uniform(0.5, 0.7, k)
            width[i, :k] = length[i, :k] * 0.85
            dist[i, :k] = 0.55
            color[i, :k] = np.array([78, 122, 78]) * rng.uniform(0.85, 1.1)
    return LeafLayouts(angle, dist, length, width, np.clip(color, 0, 255).astype(np.uint8))


def faded(
    layouts: LeafLayouts, soil_bgr: tuple[float, float, float], contrast: float
) -> LeafLayouts:
    """The leaves' colours moved towards the soil's: ``contrast`` 1 keeps them, 0 makes them
    soil (seedlings that barely stand out: pale, small, dusty or in low sun)."""
    if contrast >= 1.0:
        return layouts
    soil = np.array(soil_bgr)
    color = soil + contrast * (layouts.color.astype(float) - soil)
    return replace(layouts, color=np.clip(color, 0, 255).astype(np.uint8))
