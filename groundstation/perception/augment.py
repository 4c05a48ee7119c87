"""Training augmentations, each drawn from the sample's own RNG (seed, epoch, index).

The two searched knobs follow YOLO's semantics: ``scale`` S draws a resize gain in [1-S, 1+S] (zoom
about the image centre), ``brightness`` B draws an HSV value gain in [1-B, 1+B]. With hue and
saturation held, scaling V scales R, G and B alike, so the value gain is applied in RGB directly
(clipped where V would pass 255): lossless, and exactly the identity at gain 1. Fixed (not searched)
augmentations: translation +-10 %, horizontal and vertical flips (top-down imagery has no "up") and a
saturation gain in [0.6, 1.4]. No mosaic or mixup: the data are single tiles.
"""

from __future__ import annotations

import cv2
import numpy as np

TRANSLATE_FRACTION = 0.1
SATURATION_GAIN = 0.4
BORDER_BGR = (114, 114, 114)
MIN_KEPT_AREA_FRACTION = 0.25
MIN_BOX_SIDE_PX = 2.0


def sample_rng(seed: int, epoch: int, index: int) -> np.random.Generator:
    return np.random.default_rng([seed, epoch, index, 0xA06])


def apply_value_gain(img: np.ndarray, gain: float) -> np.ndarray:
    """Scale HSV value by ``gain`` with hue and saturation held (per pixel: RGB * min(gain, 255/V))."""
    if gain == 1.0:
        return img.copy()
    f = img.astype(np.float32)
    v = f.max(axis=2, keepdims=True)
    eff = np.minimum(np.float32(gain), 255.0 / np.maximum(v, 1.0))
    return np.clip(np.rint(f * eff), 0, 255).astype(np.uint8)


def random_brightness(img: np.ndarray, brightness: float, rng: np.random.Generator) -> np.ndarray:
    """Value gain uniform in [1-B, 1+B]; B = 0 returns an exact copy (and still draws, to keep streams aligned)."""
    g = rng.uniform(1.0 - brightness, 1.0 + brightness)
    return apply_value_gain(img, 1.0 if brightness == 0.0 else float(g))


def random_saturation(
    img: np.ndarray, rng: np.random.Generator, amount: float = SATURATION_GAIN
) -> np.ndarray:
    g = np.float32(rng.uniform(1.0 - amount, 1.0 + amount))
    f = img.astype(np.float32)
    grey = f.mean(axis=2, keepdims=True)
    return np.clip(np.rint(grey + (f - grey) * g), 0, 255).astype(np.uint8)


def affine_boxes(boxes: np.ndarray, m: np.ndarray, size_px: int) -> np.ndarray:
    """Map (N,4) corner boxes through a 2x3 scale+translate matrix, clip, and drop mostly-lost boxes."""
    if boxes.size == 0:
        return boxes.reshape(0, 4)
    s = m[0, 0]
    out = boxes * s + np.concatenate([m[:, 2], m[:, 2]])[None, :]
    area0 = (out[:, 2] - out[:, 0]) * (out[:, 3] - out[:, 1])
    out = out.clip(0, size_px)
    w, h = out[:, 2] - out[:, 0], out[:, 3] - out[:, 1]
    keep = (w >= MIN_BOX_SIDE_PX) & (h >= MIN_BOX_SIDE_PX) & (w * h >= MIN_KEPT_AREA_FRACTION * area0)
    return out[keep]


def random_scale_translate(
    img: np.ndarray,
    boxes: np.ndarray,
    scale: float,
    rng: np.random.Generator,
    translate: float = TRANSLATE_FRACTION,
) -> tuple[np.ndarray, np.ndarray]:
    """Zoom by a gain in [1-S, 1+S] about the centre and shift by up to ``translate`` of the side."""
    size = img.shape[0]
    gain = float(rng.uniform(1.0 - scale, 1.0 + scale))
    t = rng.uniform(-translate, translate, 2) * size
    if scale == 0.0:
        gain = 1.0
    if translate == 0.0:
        t = np.zeros(2)
    c = size / 2.0
    m = np.array([[gain, 0.0, c - gain * c + t[0]], [0.0, gain, c - gain * c + t[1]]])
    if gain == 1.0 and not t.any():
        return img.copy(), boxes.copy()
    warped = cv2.warpAffine(img, m, (size, size), flags=cv2.INTER_LINEAR, borderValue=BORDER_BGR)
    return warped, affine_boxes(boxes, m, size)


def random_flips(
    img: np.ndarray, boxes: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    size = img.shape[1]
    lr, ud = rng.random(2) < 0.5
    b = boxes.copy()
    if lr:
        img = img[:, ::-1]
        b[:, [0, 2]] = size - boxes[:, [2, 0]]
    if ud:
        img = img[::-1]
        b2 = b.copy()
        b[:, [1, 3]] = size - b2[:, [3, 1]]
    return np.ascontiguousarray(img), b


def augment(
    img: np.ndarray, boxes: np.ndarray, scale: float, brightness: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The full training augmentation of one square image and its (N,4) px boxes."""
    if not (0.0 <= scale <= 1.0 and 0.0 <= brightness <= 1.0):
        raise ValueError(
            f"scale and brightness must lie in [0, 1], got scale={scale}, brightness={brightness}"
        )
    img, boxes = random_scale_translate(img, boxes, scale, rng)
    img, boxes = random_flips(img, boxes, rng)
    img = random_saturation(img, rng)
    return random_brightness(img, brightness, rng), boxes
