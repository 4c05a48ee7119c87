"""Helipad markings in HelipadCat's visual categories, drawn top-down and composited onto a tile.

A pad is drawn unrotated on its own canvas with an alpha mask, rotated, then alpha-blended; its box is
the axis-aligned extent of the rotated mask (the touchdown area with its outer marking, as HelipadCat
annotates). Sizes: 12-26 m touchdown areas at ~0.15 m/px give 55-190 px sides in a 640-px tile.
Simplified: markings are flat paint (no wear, no lights, no perspective); categories follow
HelipadCat's marking families, not its exact numbering.
"""

from __future__ import annotations

from enum import StrEnum

import cv2
import numpy as np

PAD_SIZE_RANGE_PX = (55.0, 190.0)


class PadCategory(StrEnum):
    H_CIRCLE = "h_circle"
    H_SQUARE = "h_square"
    H_PLAIN = "h_plain"
    CROSS = "cross"
    NUMBER = "number"
    H_TRIANGLE = "h_triangle"
    RING = "ring"


SURFACE_BGR = np.array([[150, 155, 158], [70, 72, 75], [60, 110, 70], [50, 55, 130], [175, 178, 180]], float)
PAINT_BGR = np.array([[235, 238, 240], [40, 200, 235], [235, 238, 240]], float)


def _h_polygon(c: float, size: float, thick: float) -> np.ndarray:
    """A block letter H centred at (c, c): ``size`` tall, bars ``thick`` wide."""
    h, w, t = size / 2, size * 0.36, thick
    pts = [
        (-w, -h),
        (-w + t, -h),
        (-w + t, -t / 2),
        (w - t, -t / 2),
        (w - t, -h),
        (w, -h),
        (w, h),
        (w - t, h),
        (w - t, t / 2),
        (-w + t, t / 2),
        (-w + t, h),
        (-w, h),
    ]
    return (np.array(pts) + c).astype(np.int32)


def _cross_polygon(c: float, size: float, thick: float) -> np.ndarray:
    a, t = size / 2, thick / 2
    pts = [
        (-t, -a),
        (t, -a),
        (t, -t),
        (a, -t),
        (a, t),
        (t, t),
        (t, a),
        (-t, a),
        (-t, t),
        (-a, t),
        (-a, -t),
        (-t, -t),
    ]
    return (np.array(pts) + c).astype(np.int32)


def _colour(rng: np.random.Generator, table: np.ndarray, sd: float = 8.0) -> tuple[int, ...]:
    return tuple(int(v) for v in np.clip(table[rng.integers(len(table))] + rng.normal(0, sd, 3), 0, 255))


def _dashed_outline(
    img: np.ndarray,
    c: float,
    r: float,
    round_pad: bool,
    thick: int,
    colour: tuple[int, ...],
    dashes_per_side: int,
) -> None:
    if round_pad:
        n = dashes_per_side * 4
        for k in range(n):
            a0 = 360.0 * k / n
            cv2.ellipse(
                img,
                (int(round(c)), int(round(c))),
                (int(r), int(r)),
                0,
                a0,
                a0 + 180.0 / n,
                colour,
                thick,
                cv2.LINE_AA,
            )
        return
    corners = np.array([[c - r, c - r], [c + r, c - r], [c + r, c + r], [c - r, c + r]])
    for k in range(4):
        p0, p1 = corners[k], corners[(k + 1) % 4]
        for t in np.arange(dashes_per_side) / dashes_per_side:
            a, b = p0 + (p1 - p0) * t, p0 + (p1 - p0) * (t + 0.5 / dashes_per_side)
            cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in b), colour, thick, cv2.LINE_AA)


def draw_pad(
    category: PadCategory, size_px: float, rng: np.random.Generator, variety: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Pad canvas (S,S,3) BGR and alpha (S,S) float in [0,1], unrotated, centred; S ~ 1.5 x size.

    ``variety``: markings that fill 55-100 % of the surface (not always ~85 %), round markings often on
    a square surface, and often a dashed perimeter line (as FAA touchdown areas are marked), so that
    the box is learnt as the surface, whatever the marking inside it."""
    s = int(np.ceil(size_px * 1.5)) | 1
    c = s / 2.0
    img = np.zeros((s, s, 3), np.uint8)
    mask = np.zeros((s, s), np.uint8)
    surf, paint = _colour(rng, SURFACE_BGR), _colour(rng, PAINT_BGR, 5)
    r = size_px / 2
    round_pad = category in (PadCategory.H_CIRCLE, PadCategory.RING) or (
        category == PadCategory.CROSS and rng.random() < 0.5
    )
    mscale = rng.uniform(0.55, 1.0) if variety else 1.0
    if variety and round_pad and rng.random() < 0.5:
        round_pad = False  # a round marking on a square touchdown area
    ci = (int(round(c)), int(round(c)))
    if round_pad:
        cv2.circle(img, ci, int(r), surf, -1, cv2.LINE_AA)
        cv2.circle(mask, ci, int(r), 255, -1, cv2.LINE_AA)
    else:
        corners = np.array([[c - r, c - r], [c + r, c - r], [c + r, c + r], [c - r, c + r]], np.int32)
        cv2.fillPoly(img, [corners], surf, cv2.LINE_AA)
        cv2.fillPoly(mask, [corners], 255, cv2.LINE_AA)
    edge = max(2, int(size_px * rng.uniform(0.03, 0.06)))
    bar = size_px * rng.uniform(0.09, 0.13) * mscale
    rs, ss = r * mscale, size_px * mscale  # the marking's radius and size
    if category == PadCategory.H_CIRCLE:
        cv2.circle(img, ci, int(rs * 0.8), paint, edge, cv2.LINE_AA)
        cv2.fillPoly(img, [_h_polygon(c, ss * 0.45, bar)], paint, cv2.LINE_AA)
    elif category == PadCategory.H_SQUARE:
        inner = np.array(
            [
                [c - rs * 0.85, c - rs * 0.85],
                [c + rs * 0.85, c - rs * 0.85],
                [c + rs * 0.85, c + rs * 0.85],
                [c - rs * 0.85, c + rs * 0.85],
            ],
            np.int32,
        )
        cv2.polylines(img, [inner], True, paint, edge, cv2.LINE_AA)
        cv2.fillPoly(img, [_h_polygon(c, ss * 0.55, bar)], paint, cv2.LINE_AA)
    elif category == PadCategory.H_PLAIN:
        cv2.fillPoly(img, [_h_polygon(c, ss * 0.6, bar * 1.2)], paint, cv2.LINE_AA)
    elif category == PadCategory.CROSS:
        cv2.circle(img, ci, int(rs * 0.7), (235, 238, 240), -1, cv2.LINE_AA)
        cv2.fillPoly(img, [_cross_polygon(c, ss * 0.55, ss * 0.18)], (40, 40, 200), cv2.LINE_AA)
    elif category == PadCategory.NUMBER:
        cv2.circle(img, ci, int(rs * 0.82), paint, edge, cv2.LINE_AA)
        text = str(rng.integers(1, 10))
        scale = ss / 45.0
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, max(2, int(bar * 0.6)))
        cv2.putText(
            img,
            text,
            (int(c - tw / 2), int(c + th / 2)),
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            paint,
            max(2, int(bar * 0.6)),
            cv2.LINE_AA,
        )
    elif category == PadCategory.H_TRIANGLE:
        tri = np.array(
            [[c, c - rs * 0.85], [c + rs * 0.8, c + rs * 0.6], [c - rs * 0.8, c + rs * 0.6]], np.int32
        )
        cv2.polylines(img, [tri], True, paint, edge, cv2.LINE_AA)
        cv2.fillPoly(img, [_h_polygon(c + rs * 0.1, ss * 0.32, bar * 0.8)], paint, cv2.LINE_AA)
    else:  # RING: two concentric rings, no letter
        cv2.circle(img, ci, int(rs * 0.85), paint, edge, cv2.LINE_AA)
        cv2.circle(img, ci, int(rs * 0.45), paint, edge, cv2.LINE_AA)
    if rng.random() < 0.6:  # outer perimeter line, often yellow
        outline = (40, 200, 235) if rng.random() < 0.5 else (230, 230, 230)
        if round_pad:
            cv2.circle(img, ci, int(r) - 1, outline, max(1, edge // 2), cv2.LINE_AA)
        else:
            cv2.rectangle(
                img,
                (int(c - r) + 1, int(c - r) + 1),
                (int(c + r) - 1, int(c + r) - 1),
                outline,
                max(1, edge // 2),
                cv2.LINE_AA,
            )
    if variety and rng.random() < 0.5:  # dashed perimeter line just inside the edge
        _dashed_outline(
            img, c, r * 0.94, round_pad, max(1, edge // 2), (235, 238, 240), int(rng.integers(6, 12))
        )
    return img, mask.astype(np.float32) / 255.0


def composite_pad(
    tile: np.ndarray,
    category: PadCategory,
    size_px: float,
    centre_px: tuple[float, float],
    angle_deg: float,
    rng: np.random.Generator,
    variety: bool = False,
) -> tuple[float, float, float, float] | None:
    """Blend a rotated pad into ``tile`` in place; returns its box (x0, y0, x1, y1) or None if off-tile."""
    pad, alpha = draw_pad(category, size_px, rng, variety)
    s = pad.shape[0]
    m = cv2.getRotationMatrix2D((s / 2.0, s / 2.0), angle_deg, 1.0)
    m[:, 2] += np.asarray(centre_px) - s / 2.0
    h, w = tile.shape[:2]
    warped = cv2.warpAffine(pad, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
    a = cv2.warpAffine(alpha, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0.0)
    if rng.random() < 0.5:  # raised rooftop pad: a drop shadow toward the sun side
        off = np.float32([[1, 0, rng.uniform(-12, 12)], [0, 1, rng.uniform(-12, 12)]])
        shade = cv2.warpAffine(a, off, (w, h))[..., None] * 0.45
        tile[:] = (tile * (1 - shade)).astype(np.uint8)
    ys, xs = np.nonzero(a > 0.5)
    if xs.size == 0:
        return None
    tile[:] = (tile * (1 - a[..., None]) + warped * a[..., None]).astype(np.uint8)
    return float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)
