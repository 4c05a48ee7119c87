"""Satellite-like daytime backgrounds (rural fields, suburbs, city blocks) for the synthetic tiles.

Everything is drawn top-down at about zoom 20 (~0.15 m/px, HelipadCat's scale): fields tens of metres
across, houses ~10 m, roads 6-12 m. Simplified: no terrain relief or perspective, shadows are flat
offsets of the object's footprint toward one sun azimuth per tile, and textures are smoothed noise.
Distractors that look a little like pads (white rings of roundabouts and tanks, road letters, zebra
crossings) are drawn here so that the detector has to learn the markings, not "a bright blob".
"""

from __future__ import annotations

import cv2
import numpy as np

TILE_PX = 640
FIELD_BGR = np.array(
    [
        [60, 120, 90],
        [50, 105, 70],
        [70, 140, 120],
        [90, 150, 160],
        [80, 130, 150],
        [40, 90, 60],
        [110, 160, 170],
        [60, 100, 110],
    ],
    dtype=np.float64,
)
ROOF_BGR = np.array(
    [
        [70, 80, 160],
        [150, 150, 150],
        [200, 200, 200],
        [90, 90, 95],
        [60, 70, 110],
        [180, 175, 165],
        [120, 110, 100],
        [50, 60, 70],
    ],
    dtype=np.float64,
)


def smooth_noise(rng: np.random.Generator, size: int, cells: int, channels: int = 1) -> np.ndarray:
    """Value noise in [-1, 1]: a cells x cells random grid bicubically upsampled to size x size."""
    grid = rng.uniform(-1.0, 1.0, (cells, cells, channels)).astype(np.float32)
    up = cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC)
    return up.reshape(size, size, channels)


def _rot_rect(cx: float, cy: float, w: float, h: float, ang_deg: float) -> np.ndarray:
    return cv2.boxPoints(((cx, cy), (w, h), ang_deg)).astype(np.int32)


def _jitter(rng: np.random.Generator, bgr: np.ndarray, amount: float) -> tuple[int, ...]:
    return tuple(int(v) for v in np.clip(bgr + rng.normal(0.0, amount, 3), 0, 255))


def _road(img: np.ndarray, rng: np.random.Generator, width_px: int, colour: tuple[int, ...]) -> None:
    pts = [(int(rng.uniform(-50, TILE_PX + 50)), int(rng.uniform(-50, TILE_PX + 50))) for _ in range(2)]
    cv2.line(img, pts[0], pts[1], colour, width_px, cv2.LINE_AA)
    if rng.random() < 0.5:  # dashed centre line
        p0, p1 = np.array(pts[0], float), np.array(pts[1], float)
        for t in np.arange(0.0, 1.0, 0.06):
            a, b = p0 + (p1 - p0) * t, p0 + (p1 - p0) * (t + 0.025)
            cv2.line(img, tuple(a.astype(int)), tuple(b.astype(int)), (200, 210, 215), 2, cv2.LINE_AA)


def _trees(img: np.ndarray, rng: np.random.Generator, n: int, sun: np.ndarray) -> None:
    for _ in range(n):
        c = rng.uniform(0, TILE_PX, 2)
        r = int(rng.uniform(6, 22))
        shadow = tuple((c + sun * r * 0.8).astype(int))
        cv2.circle(img, shadow, r, (25, 35, 30), -1, cv2.LINE_AA)
        cv2.circle(img, tuple(c.astype(int)), r, _jitter(rng, np.array([40, 85, 45]), 12), -1, cv2.LINE_AA)


def _buildings(
    img: np.ndarray, rng: np.random.Generator, n: int, sun: np.ndarray, size: tuple[float, float]
) -> None:
    ang = rng.uniform(0, 90)
    for _ in range(n):
        cx, cy = rng.uniform(0, TILE_PX, 2)
        w, h = rng.uniform(*size, 2)
        a = ang + rng.normal(0, 3)
        off = sun * rng.uniform(4, 18)
        cv2.fillPoly(img, [_rot_rect(cx + off[0], cy + off[1], w, h, a)], (30, 32, 35), cv2.LINE_AA)
        roof = _jitter(rng, ROOF_BGR[rng.integers(len(ROOF_BGR))], 10)
        cv2.fillPoly(img, [_rot_rect(cx, cy, w, h, a)], roof, cv2.LINE_AA)
        if rng.random() < 0.4:  # ridge line or rooftop unit
            cv2.line(
                img,
                tuple(_rot_rect(cx, cy, w, 1, a)[0]),
                tuple(_rot_rect(cx, cy, w, 1, a)[2]),
                tuple(int(v * 0.8) for v in roof),
                2,
                cv2.LINE_AA,
            )


def _distractors(img: np.ndarray, rng: np.random.Generator) -> None:
    for _ in range(rng.integers(0, 4)):
        kind = rng.integers(4)
        c = tuple(int(v) for v in rng.uniform(40, TILE_PX - 40, 2))
        if kind == 0:  # roundabout / tank: light ring
            r = int(rng.uniform(20, 70))
            cv2.circle(
                img, c, r, _jitter(rng, np.array([190, 195, 200]), 20), int(rng.uniform(2, 10)), cv2.LINE_AA
            )
        elif kind == 1:  # painted road letter
            cv2.putText(
                img,
                str(rng.choice(list("PSTAXO"))),
                c,
                cv2.FONT_HERSHEY_SIMPLEX,
                rng.uniform(1.0, 2.5),
                (215, 220, 225),
                int(rng.uniform(2, 6)),
                cv2.LINE_AA,
            )
        elif kind == 2:  # zebra crossing
            ang = rng.uniform(0, 180)
            for k in range(6):
                d = np.array([np.cos(np.radians(ang)), np.sin(np.radians(ang))]) * (k * 9)
                cv2.fillPoly(
                    img, [_rot_rect(c[0] + d[0], c[1] + d[1], 5, 30, ang)], (220, 225, 230), cv2.LINE_AA
                )
        else:  # sports court or plain concrete slab
            w, h = rng.uniform(40, 110, 2)
            box = _rot_rect(c[0], c[1], w, h, rng.uniform(0, 90))
            cv2.fillPoly(img, [box], _jitter(rng, np.array([120, 140, 90]), 30), cv2.LINE_AA)
            cv2.polylines(img, [box], True, (230, 230, 230), 2, cv2.LINE_AA)


def draw_background(rng: np.random.Generator) -> np.ndarray:
    """One 640x640 BGR daytime tile: rural, suburban or urban, with roads, trees and distractors."""
    kind = rng.choice(["rural", "suburban", "urban"], p=[0.35, 0.35, 0.30])
    sun = np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
    if kind == "urban":
        base = _jitter(rng, np.array([105, 108, 110]), 12)
    else:
        base = _jitter(rng, FIELD_BGR[rng.integers(len(FIELD_BGR))], 8)
    img = np.empty((TILE_PX, TILE_PX, 3), np.uint8)
    img[:] = base
    if kind == "rural":
        for _ in range(rng.integers(3, 9)):
            poly = _rot_rect(*rng.uniform(0, TILE_PX, 2), *rng.uniform(120, 420, 2), rng.uniform(0, 90))
            cv2.fillPoly(img, [poly], _jitter(rng, FIELD_BGR[rng.integers(len(FIELD_BGR))], 10), cv2.LINE_AA)
        _road(img, rng, int(rng.uniform(8, 20)), _jitter(rng, np.array([120, 140, 150]), 15))
        _trees(img, rng, int(rng.integers(5, 60)), sun)
        _buildings(img, rng, int(rng.integers(0, 4)), sun, (40, 110))
    else:
        for _ in range(rng.integers(1, 4)):
            _road(img, rng, int(rng.uniform(30, 70)), _jitter(rng, np.array([80, 82, 85]), 8))
        urban = kind == "urban"
        _buildings(
            img,
            rng,
            int(rng.integers(20, 45) if urban else rng.integers(8, 25)),
            sun,
            (60, 200) if urban else (45, 90),
        )
        _trees(img, rng, int(rng.integers(0, 15) if urban else rng.integers(15, 50)), sun)
    _distractors(img, rng)
    return img


def draw_background_at(rng: np.random.Generator, zoom: float) -> np.ndarray:
    """A 640x640 tile whose ground sample distance is ``zoom`` times the native one (~0.15 m/px).

    ``zoom`` > 1 (a higher viewpoint): a mosaic of ceil(zoom)^2 native backgrounds shrunk by ``zoom``
    and cropped at random; ``zoom`` < 1 (lower): a random ``640 * zoom`` crop of one native background
    enlarged. The neighbouring backgrounds of a mosaic are independent (rural next to urban), which a
    real town's districts also are, roughly.
    """
    if zoom >= 1.0:
        n = int(np.ceil(zoom - 1e-9))
        canvas = np.vstack([np.hstack([draw_background(rng) for _ in range(n)]) for _ in range(n)])
        side = int(round(TILE_PX * n / zoom))
        small = cv2.resize(canvas, (side, side), interpolation=cv2.INTER_AREA)
        x0, y0 = (int(v) for v in rng.integers(0, side - TILE_PX + 1, 2))
        return np.ascontiguousarray(small[y0 : y0 + TILE_PX, x0 : x0 + TILE_PX])
    img = draw_background(rng)
    side = max(int(round(TILE_PX * zoom)), 16)
    x0, y0 = (int(v) for v in rng.integers(0, TILE_PX - side + 1, 2))
    crop = img[y0 : y0 + side, x0 : x0 + side]
    return cv2.resize(crop, (TILE_PX, TILE_PX), interpolation=cv2.INTER_LINEAR)


def finish_tile(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Texture, colour cast, haze and sensor blur/noise, as a satellite mosaic shows them."""
    f = img.astype(np.float32)
    f *= 1.0 + 0.12 * smooth_noise(rng, TILE_PX, int(rng.integers(4, 12)))
    f += 10.0 * smooth_noise(rng, TILE_PX, 80, 3)
    f = f * rng.uniform(0.85, 1.15, 3).astype(np.float32) + rng.uniform(-15, 15)
    haze = rng.uniform(0.0, 0.2)
    f = f * (1 - haze) + 190.0 * haze
    f = cv2.GaussianBlur(f, (0, 0), rng.uniform(0.5, 1.3))
    f += rng.normal(0.0, rng.uniform(1.0, 4.0), f.shape).astype(np.float32)
    return np.clip(f, 0, 255).astype(np.uint8)
