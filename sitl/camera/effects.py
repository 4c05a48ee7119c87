"""Sensor and weather effects on a float32 image in pixel units (1.0 = full scale), in render order.

Everything random comes from banks drawn once per (condition, seed) and a per-frame Generator seeded
by (seed, frame time), so a frame depends only on the pose, the time, the condition and the seed.
Simplifications, each to keep a frame at a few milliseconds on one core: fog uses one extinction
coefficient and one airlight colour; rain streaks are radial (drops falling away from a downward
camera) in a fixed bank shifted per frame; lens drops blur what is behind them rather than refract it;
glare is an energy-conserving Gaussian of everything above the saturation threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sitl.camera.config import ConditionConfig, SensorConfig

BANK_SIZE = 4
BANK_MARGIN_PX = 24  # banks are larger than the image so that each frame can use a shifted crop
FOG_EPS = 0.03  # skip fog when the farthest visible ground loses less than this fraction (haze)


@dataclass(frozen=True)
class Banks:
    """Per-(condition, seed) random layers: sensor noise (n, H+2m, W+2m, 3), rain streaks and lens drops."""

    noise: np.ndarray
    streaks: np.ndarray | None
    drops: np.ndarray | None


def _streak_layer(rng: np.random.Generator, h: int, w: int, count: int) -> np.ndarray:
    layer = np.zeros((h, w), np.float32)
    cx, cy = w / 2, h / 2
    x = rng.uniform(0, w, count)
    y = rng.uniform(0, h, count)
    r = np.hypot(x - cx, y - cy) + 1e-3
    length = 4.0 + 0.12 * r * rng.uniform(0.5, 1.5, count)
    dx, dy = (x - cx) / r * length, (y - cy) / r * length
    bright = rng.uniform(0.3, 1.0, count)
    for i in range(count):
        p0 = (int(x[i] * 16), int(y[i] * 16))
        p1 = (int((x[i] + dx[i]) * 16), int((y[i] + dy[i]) * 16))
        cv2.line(layer, p0, p1, float(bright[i]), 1, cv2.LINE_AA, shift=4)
    return np.repeat(cv2.GaussianBlur(layer, (0, 0), 0.7)[..., None], 3, axis=2)


def _drop_layer(rng: np.random.Generator, h: int, w: int, count: int) -> np.ndarray:
    mask = np.zeros((h, w), np.float32)
    scale = w / 448.0
    for _ in range(count):
        c = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
        r = int(rng.uniform(4, 18) * scale)
        axes = (r, int(r * rng.uniform(0.7, 1.0)))
        cv2.ellipse(mask, c, axes, rng.uniform(0, 180), 0, 360, 1.0, -1, cv2.LINE_AA)
    mask = cv2.GaussianBlur(mask, (0, 0), 1.5 * scale)
    return np.repeat(np.clip(mask, 0, 1)[..., None], 3, axis=2)


def make_banks(cond: ConditionConfig, h: int, w: int, seed: int) -> Banks:
    rng = np.random.default_rng([seed, 11])
    hm, wm = h + 2 * BANK_MARGIN_PX, w + 2 * BANK_MARGIN_PX
    noise = rng.standard_normal((BANK_SIZE, hm, wm, 3), dtype=np.float32)
    wx = cond.weather
    streaks = None
    if wx.rain_streaks > 0:
        streaks = np.stack([_streak_layer(rng, hm, wm, wx.rain_streaks) for _ in range(BANK_SIZE)])
    drops = None
    if wx.lens_drops > 0:
        drops = np.stack([_drop_layer(rng, h, w, wx.lens_drops) for _ in range(BANK_SIZE)])
    return Banks(noise, streaks, drops)


def vignette_map(h: int, w: int, strength: float) -> np.ndarray:
    """Relative illumination, 1 at the centre, ``1 - strength`` in the corners (3 channels)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((x + 0.5 - w / 2) ** 2 + (y + 0.5 - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    v = 1.0 - strength * r2**1.25
    return np.repeat(v[..., None], 3, axis=2).astype(np.float32)


@dataclass(frozen=True)
class Exposure:
    time_s: float
    gain: float

    def factor(self, s: SensorConfig) -> float:
        """Pixel value per unit radiance."""
        return self.time_s / s.exposure_ref_s * self.gain


def auto_exposure(mean_radiance: float, s: SensorConfig) -> Exposure:
    """Exposure time first (up to its limit), then gain, to bring the mean to the target."""
    need = s.ae_target / max(mean_radiance, 1e-9) * s.exposure_ref_s  # seconds at gain 1
    t = float(np.clip(need, s.exposure_min_s, s.exposure_max_s))
    g = float(np.clip(need / t, 1.0, s.gain_max))
    return Exposure(t, g)


def apply_fog(img: np.ndarray, trans_small: np.ndarray, airlight: np.ndarray, veil: float) -> None:
    """In place: ``img = img * T + airlight * (1 - T)`` (T per pixel from a coarse grid), then the veil
    ``img = (1 - veil) * img + veil * mean``: contrast lost to forward scattering in rain."""
    h, w = img.shape[:2]
    mean_before = np.array(cv2.mean(img)[:3], np.float32)
    t3 = np.repeat(trans_small[..., None], 3, axis=2)
    b3 = (1.0 - t3) * airlight
    mean_after = mean_before * t3.mean(axis=(0, 1)) + b3.mean(axis=(0, 1))
    t3 *= 1.0 - veil
    b3 *= 1.0 - veil
    b3 += veil * mean_after
    t_full = cv2.resize(t3, (w, h), interpolation=cv2.INTER_LINEAR)
    b_full = cv2.resize(b3, (w, h), interpolation=cv2.INTER_LINEAR)
    cv2.multiply(img, t_full, dst=img)
    cv2.add(img, b_full, dst=img)


def splat_lights(img: np.ndarray, uv: np.ndarray, values: np.ndarray) -> None:
    """Add point lights (already in pixel units) at their nearest pixel."""
    h, w = img.shape[:2]
    cols = np.floor(uv[:, 0]).astype(np.int64)
    rows = np.floor(uv[:, 1]).astype(np.int64)
    ok = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    np.add.at(img, (rows[ok], cols[ok]), values[ok])


def motion_blur(img: np.ndarray, shift_px: np.ndarray, max_px: int) -> np.ndarray:
    """Blur along the image motion during the exposure (a line kernel of that length and direction)."""
    length = float(np.hypot(*shift_px))
    if length < 1.0:
        return img
    if length > max_px:
        shift_px = shift_px * (max_px / length)
        length = float(max_px)
    k = int(np.ceil(length)) | 1
    kernel = np.zeros((k, k), np.float32)
    c = (k - 1) / 2
    p0 = (int((c - shift_px[0] / 2) * 16), int((c - shift_px[1] / 2) * 16))
    p1 = (int((c + shift_px[0] / 2) * 16), int((c + shift_px[1] / 2) * 16))
    cv2.line(kernel, p0, p1, 1.0, 1, cv2.LINE_AA, shift=4)
    kernel /= max(float(kernel.sum()), 1e-6)
    return cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REFLECT)


def lens_drops(img: np.ndarray, mask3: np.ndarray) -> None:
    """In place: inside the drops, a defocused and slightly brightened view."""
    h, w = img.shape[:2]
    small = cv2.resize(img, (max(w // 10, 1), max(h // 10, 1)), interpolation=cv2.INTER_AREA)
    blurred = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    blurred *= 1.08
    blurred -= img
    blurred *= mask3
    img += blurred


def bloom(img: np.ndarray, threshold: float, strength: float, sigma_px: float) -> None:
    """In place: spread the energy above ``threshold`` with a Gaussian of ``sigma_px`` (glare, halos).

    Thresholded at quarter resolution (area-averaged first): a point light keeps its energy.
    """
    h, w = img.shape[:2]
    f = 4
    small = cv2.resize(img, (w // f, h // f), interpolation=cv2.INTER_AREA)
    small -= threshold
    np.maximum(small, 0.0, out=small)
    small = cv2.GaussianBlur(small, (0, 0), max(sigma_px / f, 0.5))
    up = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    cv2.scaleAdd(up, float(strength), img, dst=img)


def sensor_noise(img: np.ndarray, exp: Exposure, s: SensorConfig, normal: np.ndarray) -> None:
    """In place: shot noise (grows with signal and gain) and read noise (grows with gain)."""
    var = np.maximum(img, 0.0)
    var *= exp.gain / s.full_well
    var += (exp.gain * s.read_noise) ** 2
    cv2.sqrt(var, dst=var)
    var *= normal
    img += var


def to_uint8(img: np.ndarray) -> np.ndarray:
    cv2.max(img, 0.0, dst=img)
    return cv2.convertScaleAbs(img, alpha=255.0)
