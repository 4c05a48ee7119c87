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

    def __post_init__(self) -> None:
        p = np.asarray(self.pts_ne_m, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
            raise ValueError(f"shape needs (N>=3, 2) points, got {p.shape}")
        object.__setattr__(self, "pts_ne_m", p)
        object.__setattr__(self, "bbox", (p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()))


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
        col = (pts_ne_m[:, 1] - self.e0_m) / self.texel_m
        row = (self.n0_m - pts_ne_m[:, 0]) / self.texel_m
        return np.stack([col, row], axis=1)

    def ground_from_px(self) -> np.ndarray:
        """3x3 matrix mapping homogeneous texel (col, row, 1) to ground (north, east, 1)."""
        t = self.texel_m
        return np.array([[0.0, -t, self.n0_m], [t, 0.0, self.e0_m], [0.0, 0.0, 1.0]])


def _overlaps(bbox: tuple[float, float, float, float], bounds: tuple[float, float, float, float]) -> bool:
    return not (bbox[2] < bounds[0] or bbox[0] > bounds[2] or bbox[3] < bounds[1] or bbox[1] > bounds[3])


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
    for sh in shapes:
        if not _overlaps(sh.bbox, bounds):
            continue
        pts = np.round(frame.to_px(sh.pts_ne_m) * scale).astype(np.int32)
        img = targets[sh.layer]
        color = tuple(float(c) for c in sh.color) if img.ndim == 3 else float(sh.color[0])
        cv2.fillPoly(img, [pts], color, lineType=cv2.LINE_AA, shift=SUBPIXEL_BITS)
    return albedo, shadow, emissive
