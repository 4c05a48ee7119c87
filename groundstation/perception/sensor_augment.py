"""Sensor-effect augmentations, one searchable strength in [0, 1] each (0 = off, the default).

The synthetic tiles are clean daylight imagery; a belly camera at night or in rain is not. Each effect
below is what a camera does to a scene, drawn at random per sample from its own RNG stream
``(seed, epoch, index, effect)``, so changing one strength never changes another effect's draws, and
with every strength 0 the training stream is exactly the one without this module. Each effect is
applied to half of the samples (the rest stay clean), at a random amount up to its strength:

- ``haze``: blend toward a grey-blue airlight, transmittance down to ``1 - 0.85 * haze`` (fog keeps
  ~20% of the contrast at full strength); at night (drawn with ``low_light``) on the dark lit scene,
  the airlight lamp light scattered in the fog;
- ``rain``: a contrast veil, up to ``1200 * rain`` thin streaks lit in proportion to the scene (most
  radial from near the image centre: drops falling past a descending downward camera; the rest along
  one direction) and a few lens drops; drawn with ``low_light``, the rain falls in the dark scene
  before the sensor noise and the tone curve, so the lamp-lit streaks come out bright;
- ``blur``: a Gaussian (sigma up to ``2 * blur`` px) or a linear motion blur (up to ``8 * blur`` px);
- ``low_light``: ambient light down to ``1 - 0.97 * low_light`` of the scene with a few pools of lamp
  light (one often on a pad: lit pads are what night operations use), a few lamp glows (sodium,
  white, green), read and shot noise in the dark, 8-bit quantisation, then the detector's own low-light
  tone curve (:func:`companion.perception.detector.low_light_lift`), as the companion would see it;
- ``noise``: Gaussian pixel noise, sigma up to ``14 * noise`` grey levels;
- ``pad_lights``: at night only (drawn with ``low_light``), the lights a helipad is operated by: on
  each pad, with probability ``pad_lights``, a ring of 3-7 point lights a side around its touchdown
  area (mostly green, the TLOF perimeter colour of ICAO Annex 14 Vol II; else white or yellow, FATO
  lights), sometimes 2-4 white floodlights near its corners, each with a glow. Satellite tiles are
  taken by day and never show them; a night approach sees little else of a pad in rain;
- ``stretch``: at night only, the companion's dark-frame integration as the detector receives it
  (companion/perception/integrate.py): the dark frame contrast-stretched before the tone curve, blended
  in at a random amount (0.5-1 x ``stretch``) with the unstretched one.

All work on the square training image at the network input size (BGR uint8).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields

import cv2
import numpy as np

from companion.perception.detector import low_light_lift
from companion.perception.integrate import INTEGRATE_WHITE, contrast_stretch

APPLY_PROB = 0.5
EFFECTS = (
    "haze",
    "rain",
    "blur",
    "low_light",
    "noise",
    "pad_lights",
    "stretch",
)  # new ones last (RNG streams)
NIGHT_WEATHER = ("haze", "rain")  # drawn with low_light, these fall in the dark scene
NIGHT_ONLY = ("pad_lights", "stretch")  # only drawn into the night scene (nothing without low_light)
PERIMETER_BGR = np.array([[90, 255, 110], [90, 255, 110], [90, 255, 110], [235, 240, 255], [60, 200, 255]],
                         dtype=np.float32)  # fmt: skip
LAMP_BGR = np.array([[60, 160, 255], [235, 240, 255], [90, 255, 110]], dtype=np.float32)


@dataclass(frozen=True)
class SensorAugment:
    """Strengths in [0, 1] of each sensor effect; all 0 (the default) leaves training unchanged."""

    haze: float = 0.0
    rain: float = 0.0
    blur: float = 0.0
    low_light: float = 0.0
    noise: float = 0.0
    pad_lights: float = 0.0
    stretch: float = 0.0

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


def haze_linear(f: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    """Fog at night on the dark linear image: the same transmittance as :func:`haze`, the airlight the
    lamps' light scattered in it (0.5-1.5 times the scene's mean, sodium-warm or neutral), so the
    fog veils the pools of lamp light too instead of being dimmed with the ground."""
    t = np.float32(1.0 - 0.85 * strength * rng.uniform(0.3, 1.0))
    level = 0.5 + (rng.uniform(140, 225) - 140.0) / 85.0
    u = rng.uniform(0, 1)
    tint = np.array([-0.3, -0.1, 0.2] if rng.random() < 0.5 else [0.1, 0.03, 0.0], np.float32) * np.float32(u)
    air = np.float32(f.mean() * level) * (1 + tint)
    return f * t + air * (1 - t)


def rain(img: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    return np.clip(np.rint(rain_linear(img.astype(np.float32), strength, rng)), 0, 255).astype(np.uint8)


def streak_layer(size: int, strength: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-brightness rain streaks (size, size) float32: up to ``1200 * rain`` thin lines, most radial
    from a point near the image centre (drops falling past a descending downward camera grow longer
    away from its focus of expansion), the rest along one direction (wind, forward flight)."""
    n = int(strength * rng.uniform(150, 1200))
    radial = rng.random() < 0.7
    focus = size / 2 + rng.normal(0, 0.08, 2) * size
    ang = rng.uniform(0, np.pi)
    p0 = rng.uniform(0, size, (n, 2))
    d = p0 - focus
    r = np.hypot(d[:, 0], d[:, 1]) + 1e-3
    if radial:
        length = rng.uniform(1.5, 4.0, n) + r * rng.uniform(0.05, 0.25) * rng.uniform(0.5, 1.5, n)
        u = d / r[:, None]
    else:
        length = rng.uniform(3, 16, n)
        a = ang + rng.normal(0, 0.15, n)
        u = np.column_stack([np.cos(a), np.sin(a)])
    p1 = p0 + u * length[:, None]
    bright = rng.uniform(0.3, 1.0, n)
    layer = np.zeros((size, size), np.float32)
    for i in range(n):  # 1/16-px endpoints: sub-pixel thin lines
        q0 = (int(p0[i, 0] * 16), int(p0[i, 1] * 16))
        q1 = (int(p1[i, 0] * 16), int(p1[i, 1] * 16))
        cv2.line(layer, q0, q1, float(bright[i]), 1, cv2.LINE_AA, shift=4)
    return cv2.GaussianBlur(layer, (0, 0), float(rng.uniform(0.4, 0.8)))


def rain_linear(f: np.ndarray, strength: float, rng: np.random.Generator, night: bool = False) -> np.ndarray:
    """Rain on a float image (grey levels, any exposure): a contrast veil toward the mean (forward
    scatter, up to ``0.5 * rain``; at ``night``, where the lamps' light scatters too, up to
    ``0.7 * rain``), streaks lit in proportion to the scene (drops catch the ambient light: up to
    ``rain`` times the mean above it by day; at night the lamps light them, up to ``2.5 * rain`` times
    the dark scene's mean) and a few water drops on the lens (defocused patches)."""
    size = f.shape[0]
    mean = np.float32(f.mean())
    veil = np.float32(strength * rng.uniform(0.0, 0.7 if night else 0.5))
    f = f * (1 - veil) + mean * veil
    gain = rng.uniform(0.3, 2.5) if night else rng.uniform(0.2, 1.0)
    level = np.float32(strength * gain) * (mean + np.float32(6.0))
    f = f + streak_layer(size, strength, rng)[..., None] * level
    n_drops = int(rng.poisson(6.0 * strength))
    if n_drops:
        mask = np.zeros((size, size), np.float32)
        for _ in range(n_drops):
            c = tuple(int(v) for v in rng.uniform(0, size, 2))
            rad = int(rng.uniform(2, 8))
            axes = (rad, max(int(rad * rng.uniform(0.7, 1.0)), 1))
            cv2.ellipse(mask, c, axes, float(rng.uniform(0, 180)), 0, 360, 1.0, -1, cv2.LINE_AA)
        mask = cv2.GaussianBlur(mask, (0, 0), 0.8)[..., None]
        small = cv2.resize(f, (max(size // 10, 1),) * 2, interpolation=cv2.INTER_AREA)
        soft = cv2.resize(small, (size, size), interpolation=cv2.INTER_LINEAR) * np.float32(1.05)
        f = f + (soft - f) * mask
    return f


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


def pad_light_layer(size: int, strength: float, rng: np.random.Generator, boxes: np.ndarray) -> np.ndarray:
    """Point lights of the lit pads among ``boxes`` (N,4 px), linear BGR (size, size, 3), no glow yet."""
    layer = np.zeros((size, size, 3), np.float32)
    for b in np.asarray(boxes, dtype=np.float64).reshape(-1, 4):
        if rng.random() >= strength:
            continue
        c = (b[:2] + b[2:]) / 2
        half = (b[2:] - b[:2]) / 2 * rng.uniform(0.75, 1.1)  # on the touchdown area's edge, or just outside
        colour = PERIMETER_BGR[rng.integers(len(PERIMETER_BGR))] * np.float32(rng.uniform(0.3, 1.0))
        n = int(rng.integers(3, 8))
        t = np.linspace(-1.0, 1.0, n)
        if rng.random() < 0.7:  # a square: n lights on each side
            pts = np.concatenate([np.stack([t, np.full(n, s)], 1) for s in (-1.0, 1.0)]
                                 + [np.stack([np.full(n, s), t], 1) for s in (-1.0, 1.0)])  # fmt: skip
        else:  # a circle
            a = np.linspace(0.0, 2 * np.pi, 4 * (n - 1), endpoint=False)
            pts = np.stack([np.cos(a), np.sin(a)], 1)
        radius = int(rng.integers(1, 3))
        for p in c + pts * half:
            cv2.circle(layer, (int(round(p[0])), int(round(p[1]))), radius, tuple(float(v) for v in colour), -1,
                       cv2.LINE_AA)  # fmt: skip
        if rng.random() < 0.5:  # floodlights near the corners
            white = LAMP_BGR[1] * np.float32(rng.uniform(0.5, 1.0))
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
            for p in (c + corners * half * rng.uniform(1.1, 1.6))[: int(rng.integers(2, 5))]:
                cv2.circle(layer, (int(round(p[0])), int(round(p[1]))), int(rng.integers(1, 4)),
                           tuple(float(v) for v in white), -1, cv2.LINE_AA)  # fmt: skip
    return layer


def low_light(
    img: np.ndarray,
    strength: float,
    rng: np.random.Generator,
    lift_below: float,
    lift_target: float,
    boxes: np.ndarray | None = None,
    wet: Callable[[np.ndarray], np.ndarray] | None = None,
    pad_lights: tuple[float, np.random.Generator] | None = None,
    stretch: tuple[float, np.random.Generator] | None = None,
) -> np.ndarray:
    """Night: the scene dimmed and lit, ``wet`` (the fog and rain drawn for this sample) on the dark
    linear image, lamp glows (with ``pad_lights``, (strength, rng), the pads' own lights among them),
    then read and shot noise, 8 bits and the tone curve."""
    size = img.shape[0]
    light = illumination(
        size, strength, rng, np.zeros((0, 4)) if boxes is None else np.asarray(boxes).reshape(-1, 4)
    )
    f = img.astype(np.float32) * light[..., None]
    if wet is not None:
        f = wet(f)
    lamps = np.zeros_like(f)
    for _ in range(int(rng.poisson(12.0 * strength))):
        c = tuple(int(v) for v in rng.uniform(0, size, 2))
        colour = LAMP_BGR[rng.integers(len(LAMP_BGR))] * np.float32(rng.uniform(0.3, 1.0))
        cv2.circle(lamps, c, int(rng.integers(1, 4)), tuple(float(v) for v in colour), -1, cv2.LINE_AA)
    if pad_lights is not None and boxes is not None:
        lamps += pad_light_layer(size, *pad_lights, np.asarray(boxes).reshape(-1, 4))
    if lamps.any():
        f += lamps + cv2.GaussianBlur(lamps, (0, 0), float(rng.uniform(2, 6))) * np.float32(0.6)
    read = rng.uniform(0.5, 3.0)
    shot = np.sqrt(np.maximum(f, 0.0) * np.float32(rng.uniform(0.05, 0.4)))
    f += rng.normal(0.0, 1.0, f.shape).astype(np.float32) * (np.float32(read) + shot)
    dark = np.clip(np.rint(f), 0, 255).astype(np.uint8)
    if stretch is not None:
        amount = np.float32(stretch[0] * stretch[1].uniform(0.5, 1.0))
        full = contrast_stretch(dark, INTEGRATE_WHITE).astype(np.float32)
        dark = np.clip(np.rint(dark * (1 - amount) + full * amount), 0, 255).astype(np.uint8)
    return low_light_lift(dark, lift_below, lift_target)


def noise(img: np.ndarray, strength: float, rng: np.random.Generator) -> np.ndarray:
    sigma = np.float32(14.0 * strength * rng.uniform(0.1, 1.0))
    f = img.astype(np.float32) + rng.normal(0.0, 1.0, img.shape).astype(np.float32) * sigma
    return np.clip(np.rint(f), 0, 255).astype(np.uint8)


def _night_weather(drawn: dict[str, tuple[float, np.random.Generator]], f: np.ndarray) -> np.ndarray:
    if "haze" in drawn:
        f = haze_linear(f, *drawn["haze"])
    if "rain" in drawn:
        f = rain_linear(f, *drawn["rain"], night=True)
    return f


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
    (N,4) px: the pads, which night lighting may floodlight. When low light is drawn for a sample, the
    fog and rain drawn with it fall in the night scene (on the dark lit image, before the lamp glows,
    the sensor noise and the tone curve: fog veils the pools of lamp light, lamp-lit streaks come out
    bright) rather than on the daylight picture or the lifted one."""
    drawn = {}
    for name in EFFECTS:
        strength = float(getattr(aug, name))
        if strength <= 0.0:
            continue
        rng = effect_rng(seed, epoch, index, name)
        if rng.random() < APPLY_PROB:
            drawn[name] = (strength, rng)
    night = "low_light" in drawn
    weather = {k: v for k, v in drawn.items() if k in NIGHT_WEATHER} if night else {}
    for name, (strength, rng) in drawn.items():
        if name in weather or name in NIGHT_ONLY:
            continue
        if name == "low_light":
            wet = functools.partial(_night_weather, weather) if weather else None
            img = low_light(img, strength, rng, lift_below, lift_target, boxes, wet, drawn.get("pad_lights"),
                            drawn.get("stretch"))  # fmt: skip
        else:
            img = {"haze": haze, "rain": rain, "blur": blur, "noise": noise}[name](img, strength, rng)
    return img
