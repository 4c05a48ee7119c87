"""Sensor-effect augmentations, one searchable strength in [0, 1] each (0 = off, the default).

The synthetic tiles are clean daylight imagery; a belly camera at night or in rain is not. Each effect
below is what a camera does to a scene, drawn at random per sample from its own RNG stream
``(seed, epoch, index, effect)``, so changing one strength never changes another effect's draws, and
with every strength 0 the training stream is exactly the one without this module. Each effect is
applied to half of the samples (the rest stay clean), at a random amount up to its strength:

- ``haze``: blend toward a grey-blue airlight, transmittance down to ``1 - 0.85 * haze`` (fog keeps
  ~20% of the contrast at full strength);
- ``rain``: duller contrast and up to ``400 * rain`` thin bright streaks, along one direction or
  radial from one point (drops falling toward a downward camera);
- ``blur``: a Gaussian (sigma up to ``2 * blur`` px) or a linear motion blur (up to ``8 * blur`` px);
- ``low_light``: ambient light down to ``1 - 0.97 * low_light`` of the scene with a few pools of lamp
  light (one often on a pad: lit pads are what night operations use), a few lamp glows (sodium,
  white, green), read and shot noise in the dark, 8-bit quantisation, then the detector's own low-light
  tone curve (:func:`companion.perception.detector.low_light_lift`), as the companion would see it;
- ``noise``: Gaussian pixel noise, sigma up to ``14 * noise`` grey levels.

All work on the square training image at the network input size (BGR uint8).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import cv2
import numpy as np

from companion.perception.detector import low_light_lift

APPLY_PROB = 0.5
EFFECTS = ("haze", "rain", "blur", "low_light", "noise")
LAMP_BGR = np.array([[60, 160, 255], [235, 240, 255], [90, 255, 110]], dtype=np.float32)


@dataclass(frozen=True)
class SensorAugment:
    """Strengths in [0, 1] of each sensor effect; all 0 (the default) leaves training unchanged."""

    haze: float = 0.0
    rain: float = 0.0
    blur: float = 0.0
    low_light: float = 0.0
    noise: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not 0.0 <= float(v) <= 1.0:
                raise ValueError(f"sensor augmentation {f.name} must lie in [0, 1], got {v}")

    @property
    def active(self) -> bool:
        return any(getattr(self, e) > 0.0 for e in EFFECTS)

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def effect_rng(seed: int, epoch: int, index: int, effect: str) -> np.random.Generator:
    return np.random.default_rng([seed, epoch, index, 0x5E5, EFFECTS.index(effect)])


def haze(img: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    t = np.float32(1.0 - 0.85 * strength * rng.uniform(0.3, 1.0))
    air = np.float32(rng.uniform(140, 225)) + np.array([8, 3, 0], np.float32) * np.float32(rng.uniform(0, 1))
    return np.clip(img.astype(np.float32) * t + air * (1 - t), 0, 255).astype(np.uint8)


def rain(img: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    f = img.astype(np.float32)
    dull = np.float32(strength * rng.uniform(0.0, 0.5))
    f = f * (1 - dull) + f.mean() * dull
    size = img.shape[0]
    n = int(strength * rng.uniform(50, 400))
    ang = rng.uniform(0, np.pi)
    radial = rng.random() < 0.5  # drops falling toward a downward camera streak away from one point
    focus = rng.uniform(0.3, 0.7, 2) * size
    overlay = np.zeros(img.shape[:2], np.float32)
    for _ in range(n):
        length = rng.uniform(3, 16)
        p0 = rng.uniform(0, size, 2)
        a = (np.arctan2(*(p0 - focus)[::-1]) if radial else ang) + rng.normal(0, 0.15)
        p1 = p0 + length * np.array([np.cos(a), np.sin(a)])
        cv2.line(
            overlay,
            tuple(int(v) for v in p0),
            tuple(int(v) for v in p1),
            float(rng.uniform(20, 90)),
            1,
            cv2.LINE_AA,
        )
    f += cv2.GaussianBlur(overlay, (0, 0), 0.6)[..., None] * np.float32(strength)
    return np.clip(f, 0, 255).astype(np.uint8)


def blur(img: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    if rng.random() < 0.5:
        return cv2.GaussianBlur(img, (0, 0), max(2.0 * strength * rng.uniform(0.2, 1.0), 0.3))
    length = max(int(round(8.0 * strength * rng.uniform(0.2, 1.0))), 2)
    k = np.zeros((2 * length + 1, 2 * length + 1), np.float32)
    a = rng.uniform(0, np.pi)
    c = np.array([length, length], float)
    d = length * np.array([np.cos(a), np.sin(a)])
    cv2.line(k, tuple(int(v) for v in c - d / 2), tuple(int(v) for v in c + d / 2), 1.0, 1, cv2.LINE_AA)
    return cv2.filter2D(img, -1, k / max(float(k.sum()), 1e-6), borderType=cv2.BORDER_REFLECT)


def illumination(size: int, strength: float, rng: np.random.Generator, boxes: np.ndarray) -> np.ndarray:
    """Night light on the ground: a dim ambient level and a few pools of lamp light; a pad is often
    floodlit (lit helipads are what night operations use), so one pool sits on a pad at random."""
    ambient = float(np.exp(rng.uniform(np.log(max(1.0 - 0.97 * strength, 0.03)), 0.0)))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    light = np.full((size, size), ambient, np.float32)
    n_pools = 1 + int(rng.poisson(3.0 * strength))
    for k in range(n_pools):
        if k == 0 and len(boxes) and rng.random() < 0.6:
            b = boxes[int(rng.integers(len(boxes)))]
            c = (b[:2] + b[2:]) / 2 + rng.normal(0, 0.1, 2) * (b[2:] - b[:2])
            sigma = float(np.mean(b[2:] - b[:2])) * rng.uniform(0.5, 1.3)
        else:
            c, sigma = rng.uniform(0, size, 2), rng.uniform(4, 30)
        amp = rng.uniform(0.2, 1.0)
        light += np.float32(amp) * np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / np.float32(2 * sigma**2))
    return np.minimum(light, 1.0)


def low_light(
    img: np.ndarray,
    strength: float,
    rng: np.random.Generator,
    lift_below: float,
    lift_target: float,
    boxes: np.ndarray | None = None,
) -> np.ndarray:
    size = img.shape[0]
    light = illumination(
        size, strength, rng, np.zeros((0, 4)) if boxes is None else np.asarray(boxes).reshape(-1, 4)
    )
    f = img.astype(np.float32) * light[..., None]
    lamps = np.zeros_like(f)
    for _ in range(int(rng.poisson(12.0 * strength))):
        c = tuple(int(v) for v in rng.uniform(0, size, 2))
        colour = LAMP_BGR[rng.integers(len(LAMP_BGR))] * np.float32(rng.uniform(0.3, 1.0))
        cv2.circle(lamps, c, int(rng.integers(1, 4)), tuple(float(v) for v in colour), -1, cv2.LINE_AA)
    if lamps.any():
        f += lamps + cv2.GaussianBlur(lamps, (0, 0), float(rng.uniform(2, 6))) * np.float32(0.6)
    read = rng.uniform(0.5, 3.0)
    shot = np.sqrt(np.maximum(f, 0.0) * np.float32(rng.uniform(0.05, 0.4)))
    f += rng.normal(0.0, 1.0, f.shape).astype(np.float32) * (np.float32(read) + shot)
    dark = np.clip(np.rint(f), 0, 255).astype(np.uint8)
    return low_light_lift(dark, lift_below, lift_target)


def noise(img: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    sigma = np.float32(14.0 * strength * rng.uniform(0.1, 1.0))
    f = img.astype(np.float32) + rng.normal(0.0, 1.0, img.shape).astype(np.float32) * sigma
    return np.clip(np.rint(f), 0, 255).astype(np.uint8)


def apply_sensor(
    img: np.ndarray,
    aug: SensorAugment,
    seed: int,
    epoch: int,
    index: int,
    lift_below: float,
    lift_target: float,
    boxes: np.ndarray | None = None,
) -> np.ndarray:
    """The sensor effects of ``aug`` on one training image (each on half of the samples); ``boxes``
    (N,4) px: the pads, which night lighting may floodlight."""
    for name in EFFECTS:
        strength = float(getattr(aug, name))
        if strength <= 0.0:
            continue
        rng = effect_rng(seed, epoch, index, name)
        if rng.random() >= APPLY_PROB:
            continue
        if name == "low_light":
            img = low_light(img, strength, rng, lift_below, lift_target, boxes)
        else:
            img = {"haze": haze, "rain": rain, "blur": blur, "noise": noise}[name](img, strength, rng)
    return img
