"""Lighting of the ground texture for one condition, precomputed once per (world, condition).

Radiance (relative to a white surface in full sun = 1) of every texel:

    L = albedo * wet * (sky * sky_bgr + sun * sun_bgr * (1 - shadow) + artificial * E_lamps) + glow

where ``E_lamps`` sums each point light's ground irradiance ``I h / (h^2 + r^2)^1.5`` (inverse square
with the cosine of incidence) and ``glow`` is emissive surfaces (skylights) when lamps are on.
Simplified: lamps are isotropic point sources, no specular reflection (wet ground only darkens),
sun shadows have the world's fixed geometry and only their strength follows the condition.

Stored as uint8 ``255 * sqrt(L * scale)`` (gamma 2): night scenes keep ~7-bit precision in the dark
while the floodlit pad still fits. The renderer decodes with one multiply: ``L = (v / 255)^2 / scale``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sitl.world.pyramid import Level, World

_POOL_CUTOFF = 3.6  # lamp pools are cut at 3.6 heights: irradiance there is 2% of the peak
_TALL_LAMP_M = 2.0  # lamps at least this high light smooth pools, computed on a coarse grid
_COARSE = 8
_WARM_GLOW_BGR = np.array([0.55, 0.8, 1.0], np.float32)


@dataclass(frozen=True)
class Illumination:
    """Scene lighting of one condition, relative to full sun on a white surface."""

    sun: float
    sun_bgr: tuple[float, float, float]
    sky: float
    sky_bgr: tuple[float, float, float]
    artificial: float  # scale on every lamp's intensity (0 = lamps off)
    glow: float  # radiance of emissive surfaces (skylights) at full strength
    wet_albedo: float  # albedo factor of wet ground (1 = dry)


@dataclass(frozen=True)
class LitPyramid:
    """Gamma-2 encoded radiance per level (uint8 BGR) and the ``scale`` used to encode it."""

    levels: list[np.ndarray]
    scale: float


def _pools(out: np.ndarray, px: np.ndarray, texel_m: float, lights, idx: np.ndarray, scale: float) -> None:
    """Add the ground irradiance of lights ``idx`` (positions ``px`` in texels of ``out``) into ``out``."""
    n_r, n_c = out.shape[:2]
    for i in idx:
        h = float(-lights.pos_ned_m[i, 2])
        r_px = int(np.ceil(_POOL_CUTOFF * max(h, 0.3) / texel_m))
        c, r = int(round(px[i, 0])), int(round(px[i, 1]))
        c0, c1, r0, r1 = max(c - r_px, 0), min(c + r_px + 1, n_c), max(r - r_px, 0), min(r + r_px + 1, n_r)
        if c0 >= c1 or r0 >= r1:
            continue
        dc = (np.arange(c0, c1, dtype=np.float32) - px[i, 0]) * texel_m
        dr = (np.arange(r0, r1, dtype=np.float32) - px[i, 1]) * texel_m
        d2 = dr[:, None] ** 2 + dc[None, :] ** 2 + h * h
        e = (lights.intensity[i] * scale * h) / (d2 * np.sqrt(d2))
        out[r0:r1, c0:c1] += e[..., None] * lights.color[i]


def _lamp_irradiance(world: World, level: Level, artificial: float) -> np.ndarray | None:
    """Lamp irradiance on the level: tall lamps (smooth pools) on a grid 8x coarser, low ones at full res."""
    if artificial <= 0.0 or len(world.lights.intensity) == 0:
        return None
    fr = level.frame
    lights = world.lights
    px = fr.to_px(lights.pos_ned_m[:, :2])
    on = lights.intensity > 0
    tall = -lights.pos_ned_m[:, 2] >= _TALL_LAMP_M
    f = _COARSE
    coarse = np.zeros((fr.size_px // f, fr.size_px // f, 3), np.float32)
    _pools(coarse, (px + 0.5) / f - 0.5, fr.texel_m * f, lights, np.flatnonzero(on & tall), artificial)
    out = cv2.resize(coarse, (fr.size_px, fr.size_px), interpolation=cv2.INTER_LINEAR)
    _pools(out, px, fr.texel_m, lights, np.flatnonzero(on & ~tall), artificial)
    return out


def _radiance(world: World, level: Level, il: Illumination) -> np.ndarray:
    shadow = level.shadow.astype(np.float32)
    chans = []
    for ch in range(3):
        sun = il.sun * il.sun_bgr[ch]
        chans.append(shadow * np.float32(-sun / 255.0) + np.float32(il.sky * il.sky_bgr[ch] + sun))
    irr = cv2.merge(chans)
    lamps = _lamp_irradiance(world, level, il.artificial)
    if lamps is not None:
        cv2.add(irr, lamps, dst=irr)
    rad = cv2.multiply(level.albedo.astype(np.float32), irr, scale=il.wet_albedo / 255.0)
    if il.glow > 0.0:
        rows, cols = np.nonzero(level.emissive)
        glow = level.emissive[rows, cols].astype(np.float32) * np.float32(il.glow / 255.0)
        rad[rows, cols] += glow[:, None] * _WARM_GLOW_BGR
    return rad


def light_world(world: World, il: Illumination) -> LitPyramid:
    """Every level of ``world`` lit by ``il``, encoded with one scale chosen so that 99.9% of texels fit."""
    rads = [_radiance(world, lv, il) for lv in world.levels]
    sample = np.concatenate([r[::7, ::7].ravel() for r in rads])
    scale = 1.0 / max(float(np.quantile(sample, 0.999)), 1e-9)
    levels = []
    for r in rads:
        cv2.sqrt(r, dst=r)
        r *= np.float32(np.sqrt(scale))
        levels.append(cv2.convertScaleAbs(r, alpha=255.0))
    return LitPyramid(levels, scale)
