"""The world as a texture pyramid: level k has texel ``base * 2**k`` and is centred on the pad.

Each level rasterises the same vector town (see ``shapes``), then gets the same world-fixed colour
variation (low-frequency patches sampled from one noise field in metres) plus texel-scale grain, so
switching level while descending changes sharpness, never the picture. Built once per world config
and cached in the process (several seconds of work, ~35 MB per level).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from sitl.world.config import WorldConfig
from sitl.world.layout import Scene, build_scene
from sitl.world.shapes import LevelFrame, rasterize

log = logging.getLogger(__name__)

_NOISE_TEXEL_M = 1.6  # world-fixed colour variation: patch scale, m
_PATCH_AMPLITUDE = 0.10  # relative albedo variation of the patches
_GRAIN_AMPLITUDE = 0.05  # relative albedo grain at the finest level


@dataclass(frozen=True)
class Level:
    """One pyramid level: where it lies, albedo (BGR uint8), sun shadow and emissive masks (uint8)."""

    frame: LevelFrame
    albedo: np.ndarray
    shadow: np.ndarray
    emissive: np.ndarray


@dataclass(frozen=True)
class LightArrays:
    """All point lights as arrays: ``pos_ned_m`` (L, 3), ``color`` (L, 3) BGR, ``intensity``, ``glare`` (L,)."""

    pos_ned_m: np.ndarray
    color: np.ndarray
    intensity: np.ndarray
    glare: np.ndarray


class World:
    """The ground plane (down = 0 m) around the pad as a texture pyramid plus point lights."""

    def __init__(self, cfg: WorldConfig):
        self.cfg = cfg
        self.scene: Scene = build_scene(cfg)
        self.levels: list[Level] = [self._build_level(k) for k in range(cfg.texture.levels)]
        log.info(
            "world seed %d: %d shapes, %d lights, %d levels",
            cfg.seed,
            len(self.scene.shapes),
            len(self.scene.lights),
            len(self.levels),
        )

    @property
    def pad_ned_m(self) -> np.ndarray:
        return np.array([self.cfg.pad.north_m, self.cfg.pad.east_m, 0.0])

    @property
    def pad_corners_ned_m(self) -> np.ndarray:
        """The TLOF square's four corners (4, 3), NED metres: what the truth box encloses."""
        p = self.cfg.pad
        h = p.tlof_size_m / 2
        c, s = np.cos(np.deg2rad(p.heading_deg)), np.sin(np.deg2rad(p.heading_deg))
        local = np.array([[h, h], [h, -h], [-h, -h], [-h, h]])
        ne = local @ np.array([[c, -s], [s, c]]).T + [p.north_m, p.east_m]
        return np.column_stack([ne, np.zeros(4)])

    @cached_property
    def lights(self) -> LightArrays:
        ls = self.scene.lights
        return LightArrays(
            pos_ned_m=np.array(
                [[li.north_m, li.east_m, -li.height_m] for li in ls], dtype=np.float64
            ).reshape(-1, 3),
            color=np.array([li.color for li in ls], dtype=np.float32).reshape(-1, 3),
            intensity=np.array([li.intensity for li in ls], dtype=np.float32),
            glare=np.array([li.glare for li in ls], dtype=np.float32),
        )

    def level_frame(self, k: int) -> LevelFrame:
        t = self.cfg.texture
        texel = t.base_texel_m * 2**k
        half = (t.level_size_px - 1) / 2 * texel
        return LevelFrame(self.cfg.pad.north_m + half, self.cfg.pad.east_m - half, texel, t.level_size_px)

    def _noise_field(self) -> tuple[np.ndarray, float]:
        """World-fixed relative colour variation (float32, ~unit variance) and its half extent in m."""
        half = self.cfg.extent_m + 60.0
        n = int(2 * half / _NOISE_TEXEL_M)
        rng = np.random.default_rng([self.cfg.seed, 1])
        field = np.zeros((n, n), np.float32)
        for octave in (3, 10, 30):
            white = rng.standard_normal((n, n)).astype(np.float32)
            field += cv2.GaussianBlur(white, (0, 0), octave, borderType=cv2.BORDER_REFLECT) * octave
        return field / max(float(field.std()), 1e-6), half

    def _build_level(self, k: int) -> Level:
        frame = self.level_frame(k)
        albedo, shadow, emissive = rasterize(self.scene.shapes, frame, self.scene.background_bgr)
        field, half = self._noise_cache
        # texel (col, row) -> noise pixel: e = e0 + col*t, n = n0 - row*t; noise col = (e + half)/nt, row = (half - n)/nt
        nt = 2 * half / field.shape[0]
        t = frame.texel_m
        m = np.array([[t / nt, 0.0, (frame.e0_m + half) / nt], [0.0, t / nt, (half - frame.n0_m) / nt]])
        size = (frame.size_px, frame.size_px)
        patches = cv2.warpAffine(field, m, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                 borderMode=cv2.BORDER_REFLECT)
        rng = np.random.default_rng([self.cfg.seed, 2, k])
        grain = rng.standard_normal((frame.size_px, frame.size_px), dtype=np.float32)
        gain = 1.0 + _PATCH_AMPLITUDE * patches + (_GRAIN_AMPLITUDE / (1 + k)) * grain
        varied = cv2.multiply(albedo.astype(np.float32), cv2.merge([gain, gain, gain]))
        return Level(frame, cv2.convertScaleAbs(varied), shadow, emissive)

    @cached_property
    def _noise_cache(self) -> tuple[np.ndarray, float]:
        return self._noise_field()


_CACHE: dict[str, World] = {}
_CACHE_LOCK = threading.Lock()


def get_world(cfg: WorldConfig) -> World:
    """The world for ``cfg``, built once per process (worlds are large and deterministic)."""
    key = cfg.model_dump_json()
    with _CACHE_LOCK:
        if key not in _CACHE:
            if len(_CACHE) >= 2:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = World(cfg)
        return _CACHE[key]
