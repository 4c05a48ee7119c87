"""Vector primitives of the world (polygons in metres) and their rasteriser into texture levels.

The town is described once as polygons in local (north, east) metres; every texture level rasterises
the same list at its own texel size, so all levels agree geometrically (a true multi-resolution map,
not an upsampled picture). Circles and ellipses are polygons with enough vertices for their size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import cv2
import numpy as np

SUBPIXEL_BITS = 3  # cv2 fixed-point shift: vertices placed to 1/8 texel
AA_GROWTH_PX = 0.68  # cv2's anti-aliased fill covers this much beyond each edge (measured); undone below


class Layer(IntEnum):
    """Which texture a shape is drawn into."""

    ALBEDO = 0  # surface colour (BGR, 0-255) under white light
    SHADOW = 1  # where the sun is blocked (1-channel coverage, colour[0] = 255 full shadow)
    EMISSIVE = 2  # surfaces that glow when artificial lights are on (1-channel, colour[0] = strength)


@dataclass(frozen=True)
class Shape:
    """A filled polygon ``pts_ne_m`` (N, 2) of (north, east) metres, drawn in ``layer`` with ``color`` (BGR)."""

    pts_ne_m: np.ndarray
    color: tuple[float, float, float]
    layer: Layer = Layer.ALBEDO
    bbox: tuple[float, float, float, float] = field(init=False)  # n_min, e_min, n_max, e_max
    inset_dir: np.ndarray = field(init=False, repr=False)  # see _inset_directions

    def __post_init__(self) -> None:
        p = np.asarray(self.pts_ne_m, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
            raise ValueError(f"shape needs (N>=3, 2) points, got {p.shape}")
        object.__setattr__(self, "pts_ne_m", p)
        lo, hi = p.min(axis=0), p.max(axis=0)
        object.__setattr__(self, "bbox", (lo[0], lo[1], hi[0], hi[1]))
        object.__setattr__(self, "inset_dir", _inset_directions(p))


@dataclass(frozen=True)
class Light:
    """A point light at (north, east, height above ground) metres.

    ``intensity`` scales its ground illumination (irradiance at the foot of the pole is
    ``intensity / height**2``, relative to full sun = 1); ``glare`` is the radiant intensity seen directly
    by the camera (the image adds ``glare / distance**2``, before exposure). ``color`` is BGR in [0, 1].
    """

    north_m: float
    east_m: float
    height_m: float
    color: tuple[float, float, float]
    intensity: float
    glare: float


def rect(
    center_ne: tuple[float, float], length_m: float, width_m: float, angle_rad: float = 0.0
) -> np.ndarray:
    """Rectangle corners; ``length_m`` along the direction ``angle_rad`` (0 = north, pi/2 = east)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    ax = np.array([c, s]) * length_m / 2
    ay = np.array([-s, c]) * width_m / 2
    ctr = np.asarray(center_ne, dtype=np.float64)
    return np.array([ctr + ax + ay, ctr + ax - ay, ctr - ax - ay, ctr - ax + ay])


def box(n0: float, e0: float, n1: float, e1: float) -> np.ndarray:
    """Axis-aligned rectangle from its (north, east) corner ranges."""
    return np.array([[n0, e0], [n0, e1], [n1, e1], [n1, e0]], dtype=np.float64)


def ellipse(center_ne: tuple[float, float], r_n_m: float, r_e_m: float, n_vertices: int = 48) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n_vertices, endpoint=False)
    return np.stack([center_ne[0] + r_n_m * np.cos(a), center_ne[1] + r_e_m * np.sin(a)], axis=1)


def circle(center_ne: tuple[float, float], r_m: float, n_vertices: int = 64) -> np.ndarray:
    return ellipse(center_ne, r_m, r_m, n_vertices)


@dataclass(frozen=True)
class LevelFrame:
    """Where a texture level lies: texel (col, row) centre -> (north, east) metres.

    ``east = e0 + col * texel``, ``north = n0 - row * texel``: the raster is north-up, east-right.
    """

    n0_m: float
    e0_m: float
    texel_m: float
    size_px: int

    @property
    def bounds_ne_m(self) -> tuple[float, float, float, float]:
        far = (self.size_px - 1) * self.texel_m
        return self.n0_m - far, self.e0_m, self.n0_m, self.e0_m + far

    def to_px(self, pts_ne_m: np.ndarray) -> np.ndarray:
        """(N, 2) texel (col, row) coordinates of (north, east) points."""
        return (pts_ne_m[:, ::-1] - (self.e0_m, self.n0_m)) * (1.0 / self.texel_m, -1.0 / self.texel_m)

    def ground_from_px(self) -> np.ndarray:
        """3x3 matrix mapping homogeneous texel (col, row, 1) to ground (north, east, 1)."""
        t = self.texel_m
        return np.array([[0.0, -t, self.n0_m], [t, 0.0, self.e0_m], [0.0, 0.0, 1.0]])


def _overlaps(bbox: tuple[float, float, float, float], bounds: tuple[float, float, float, float]) -> bool:
    return not (bbox[2] < bounds[0] or bbox[0] > bounds[2] or bbox[3] < bounds[1] or bbox[1] > bounds[3])


def _inset_directions(p: np.ndarray) -> np.ndarray:
    """Per vertex of a convex polygon, the move that shifts both adjacent edges inward by one unit."""
    nxt = np.concatenate([p[1:], p[:1]])
    edge = nxt - p
    area2 = float(np.sum(p[:, 0] * nxt[:, 1] - nxt[:, 0] * p[:, 1]))
    edge /= np.sqrt(np.sum(edge * edge, axis=1, keepdims=True)) + 1e-12
    inward = np.stack([-edge[:, 1], edge[:, 0]], axis=1) * (1.0 if area2 >= 0 else -1.0)
    prev = np.concatenate([inward[-1:], inward[:-1]])
    denom = np.maximum(1.0 + np.sum(inward * prev, axis=1, keepdims=True), 0.2)
    return (inward + prev) / denom


def rasterize(shapes: list[Shape], frame: LevelFrame, background_bgr: tuple[float, float, float]):
    """Draw ``shapes`` in order into (albedo BGR uint8, shadow uint8, emissive uint8) images of ``frame``."""
    n = frame.size_px
    albedo = np.empty((n, n, 3), np.uint8)
    albedo[:] = np.asarray(background_bgr, dtype=np.uint8)
    shadow = np.zeros((n, n), np.uint8)
    emissive = np.zeros((n, n), np.uint8)
    targets = {Layer.ALBEDO: albedo, Layer.SHADOW: shadow, Layer.EMISSIVE: emissive}
    bounds = frame.bounds_ne_m
    scale = float(1 << SUBPIXEL_BITS)
    inset_m = AA_GROWTH_PX * frame.texel_m
    for sh in shapes:
        if not _overlaps(sh.bbox, bounds):
            continue
        pts = sh.pts_ne_m
        img = targets[sh.layer]
        color = np.asarray(sh.color[:3] if img.ndim == 3 else sh.color[:1], dtype=np.float64)
        w_m, l_m = sorted((sh.bbox[2] - sh.bbox[0], sh.bbox[3] - sh.bbox[1]))
        if w_m >= 4 * inset_m:
            pts = pts + inset_m * sh.inset_dir
        else:  # small next to the texel: AA fill over-covers it, so fade its colour by the true/drawn area
            w, l = w_m / frame.texel_m, l_m / frame.texel_m
            keep = min(1.0, (w * l) / ((w + 2 * AA_GROWTH_PX) * (l + 2 * AA_GROWTH_PX)))
            c = np.clip(frame.to_px(sh.pts_ne_m.mean(axis=0, keepdims=True))[0], 0, n - 1).astype(int)
            color = img[c[1], c[0]] + keep * (color - img[c[1], c[0]])
        pts = np.round(frame.to_px(pts) * scale).astype(np.int32)
        fill = tuple(float(v) for v in color) if img.ndim == 3 else float(color[0])
        cv2.fillPoly(img, [pts], fill, lineType=cv2.LINE_AA, shift=SUBPIXEL_BITS)
    return albedo, shadow, emissive
